"""Reproduction of the paper's GPC model, eqs. (43)-(45), and the evidence for its typos.

References: the printed equations of Chikh et al., section IV-A (../shared/paper/); the
resolutions are argued in docs/paper-notes.md.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.synthesis import cascade
from tests.conftest import CONFIGS

# paper eq. (43), numerator exponent read as +4 (printed -4: typo)
K1, K2, K3 = 263.8, 9.15e4, 339.8
# paper eq. (44), last term read as -4.3e-8 z^-3 (printed "-4.3 10^-3", no power of z: typo)
B_PRINTED = [(4.63e-7, 3), (1.3e-6, 2), (-2e-10, 1), (-4.3e-8, 2)]   # (value, significant digits)
# paper eq. (45) as printed
A_PRINTED = [1.0, -2.44, 2.0, -0.54, 0.05]


def _round_sig(x: float, digits: int) -> float:
    return float(f"{x:.{digits - 1}e}")


def _published_model(overrides: tuple[str, ...] = ()) -> cascade.CascadeModel:
    cfg = load_config(CONFIGS / "paper_published.toml", list(overrides))
    h = cfg.controller.hinf
    inner = SimpleNamespace(num=np.array(h.published_num), den=np.array(h.published_den), source=h.source)
    return cascade.position_model(cfg, inner)


def test_published_config_is_the_paper_design():
    cfg = load_config(CONFIGS / "paper_published.toml")
    assert cfg.name == "paper_published"
    assert cfg.controller.hinf.source == "published"
    assert cfg.controller.sample_time_s == 0.005          # paper: Ts = 5 ms
    g = cfg.controller.gpc
    assert (g.lambda_, g.delta, g.N2, g.Nu) == (5e-6, 1.0, 50, 50)   # paper section IV-A
    assert tuple(cfg.controller.hinf.published_num) == (-K1, -K2)
    assert tuple(cfg.controller.hinf.published_den) == (1.0, K3)


def test_B_reproduces_eq_44_to_printed_precision():
    m = _published_model()
    assert m.d == 0 and len(m.B) == 4
    for b, (printed, digits) in zip(m.B, B_PRINTED):
        # paper eq. (44), corrected as above
        assert _round_sig(b, digits) == pytest.approx(printed, rel=1e-12), (b, printed)


def test_A_reproduces_eq_45_and_the_printed_a2_is_a_typo():
    m = _published_model()
    # paper eq. (45): a1, a3, a4 to the two decimals printed
    for i in (1, 3, 4):
        assert round(m.A[i], 2) == A_PRINTED[i]
    # a2 = 1.93 at two decimals; the printed "2" is 1.93 to one significant figure only
    assert round(m.A[2], 2) == 1.93
    assert _round_sig(m.A[2], 1) == 2.0
    # the model has the double integrator of eq. (42): A(1) = 0, two roots at z = 1
    assert abs(np.sum(m.A)) < 1e-12
    # ... which the printed polynomial lacks: A(1) = 0.07 and a root pair outside the unit circle
    assert np.sum(A_PRINTED) == pytest.approx(0.07, abs=1e-12)
    assert np.max(np.abs(np.roots(A_PRINTED))) > 1.07
    a_fixed = list(A_PRINTED)
    a_fixed[2] = 1.93
    assert abs(np.sum(a_fixed)) < 1e-12


def test_A_has_the_mapped_continuous_poles():
    # independent: the inner closed-loop poles of eq. (41), s^2 + (K1+K3) s + K2, mapped by z = exp(s Ts)
    m = _published_model()
    p = np.roots([1.0, K1 + K3, K2])
    expected = np.convolve([1.0, -2.0, 1.0], np.real(np.poly(np.exp(p * 0.005))))
    np.testing.assert_allclose(m.A, expected, rtol=0, atol=1e-14)


def test_printed_K2_exponent_cannot_give_eq_45():
    # with K2 = 9.15e-4 as printed in eq. (43) the inner loop has a pole near 0 and a1 = -3.05
    A, _ = cascade.zoh_carima([K1, 9.15e-4], np.polymul([1, 0, 0], [1, K1 + K3, 9.15e-4]), 0.005)
    assert round(A[1], 2) != A_PRINTED[1]
    assert A[1] == pytest.approx(-3.05, abs=0.01)


def test_implied_equivalent_mass_interval():
    # The paper's B (eq. 44) is the unit-mass ZOH B divided by M; each printed coefficient
    # bounds M, and the intersection contains the config's 8.844 kg.
    unit = _published_model(("controller.gpc.equivalent_mass_kg=1.0",)).B
    lo, hi = 0.0, math.inf
    for b, (printed, digits) in zip(unit, B_PRINTED):
        half = 0.5 * 10.0 ** (math.floor(math.log10(abs(printed))) - digits + 1)
        m1, m2 = b / (printed + half), b / (printed - half)
        lo, hi = max(lo, min(m1, m2)), min(hi, max(m1, m2))
    assert 8.83 < lo < 8.844 < hi < 8.86


def test_units_reading_with_the_paper_lambda():
    # lambda = 5e-6 gives a sensible loop only with force in N and position in m: the same
    # numbers read as Pa -> rad (our SI interface units, gain A/r = 8.0e-3) give a poorly damped loop
    from dataclasses import replace

    from pneucascade.synthesis import gpc
    from pneucascade.synthesis.linear_sim import pulse_response

    cfg = load_config(CONFIGS / "paper_published.toml")
    m = _published_model()
    area, r = cfg.cylinder.area_1_m2, cfg.arm.pulley_radius_m
    res = {}
    for name, c in (("N->m", 1.0), ("Pa->rad", area / r), ("Pa->m", area)):
        e = pulse_response(gpc.design_gpc(replace(m, B=c * m.B), cfg.controller.gpc)).edges[0]
        res[name] = e
    def sensible(e) -> bool:  # a well-damped step that settles within the 1 s hold
        return 0.05 < e.rise_time_s < 0.2 and e.overshoot_pct < 20 and math.isfinite(e.settling_time_s)

    assert sensible(res["N->m"])
    # measured (deterministic linear model): 104.5 ms rise, 8.878 % overshoot; margins one 5 ms
    # sample and 0.1 %
    assert res["N->m"].rise_time_s == pytest.approx(0.105, abs=0.0051)
    assert res["N->m"].overshoot_pct == pytest.approx(8.878, abs=0.1)
    assert not sensible(res["Pa->rad"])   # with r = 0.2 m: never reaches 90 % in the hold
    assert not sensible(res["Pa->m"])     # never reaches 90 % in 1 s


def test_pipeline_with_the_real_published_inner_loop_reproduces_eq_44_45():
    # same check through synthesis.hinf (source = "published") and the pipeline
    from pneucascade.synthesis.pipeline import synthesize

    res = synthesize(load_config(CONFIGS / "paper_published.toml"))
    assert res.cascade.inner_source == "published"
    for b, (printed, digits) in zip(res.cascade.B, B_PRINTED):
        assert _round_sig(b, digits) == pytest.approx(printed, rel=1e-12)       # paper eq. (44)
    assert [round(a, 2) for a in res.cascade.A] == [1.0, -2.44, 1.93, -0.54, 0.05]  # paper eq. (45), a2 corrected


def test_published_config_is_paper_rodless_but_for_the_published_design():
    # paper_published.toml must stay a copy of paper_rodless.toml except for these keys: the
    # published design, and the paper's own tuning (both loops at 200 Hz, lambda = 5e-6) where
    # the shipped default is re-tuned (docs/cosim.md)
    from pneucascade.config import config_to_dict

    pub = config_to_dict(load_config(CONFIGS / "paper_published.toml"))
    rod = config_to_dict(load_config(CONFIGS / "paper_rodless.toml"))
    for d in (pub, rod):
        d.pop("name"), d.pop("description")
        # and the smooth-control re-tuning (docs/design-notes.md, section 9): the inner disk with
        # its weights, and the GPC's observer polynomial
        for k in ("source", "published_num", "published_den", "region", "weight_control", "weight_disturbance"):
            d["controller"]["hinf"].pop(k)
        d["controller"]["gpc"].pop("equivalent_mass_kg")
        d["controller"]["gpc"].pop("observer_poles")
        d["controller"]["gpc"].pop("preview_smoothing_s")
        # and the two-degree-of-freedom GPC (docs/design-notes.md, section 9, rungs 13 and 18)
        for k in ("robust_payload_kg", "preview_design", "preview_payload_kg", "preview_chirp_weight"):
            d["controller"]["gpc"].pop(k)
        # and the plausibility thresholds, chosen per design from its measured residual (issue 16)
        for k in ("plausibility_dy_threshold", "plausibility_position_threshold"):
            d["codegen"].pop(k)
        d["controller"]["gpc"].pop("lambda")
        d["controller"].pop("inner_sample_time_s")
        d["controller"].pop("friction_feedforward_N")
    assert pub == rod
