"""H-infinity synthesis with pole regions: every design re-checked here by a second route.

References: closed loops are rebuilt with python-control (``feedback``, ``StateSpace.lft``),
norms are recomputed with ``control.norm`` (slycot AB13DD), the Riccati optimum with
``control.hinfsyn`` (slycot SB10AD), and region membership with plain geometry.
"""

from __future__ import annotations

import json
import math
import warnings

import control
import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.errors import InfeasibleError
from pneucascade.synthesis import hinf
from pneucascade.synthesis import regions as reg
from pneucascade.synthesis.verify import VerificationError

from conftest import CONFIGS

RODLESS = CONFIGS / "paper_rodless.toml"
LITERAL_39 = ["controller.hinf.weight_performance=1.0", "controller.hinf.weight_control=1.0",
              "controller.hinf.weight_disturbance=1.0", "controller.hinf.weight_noise=1.0",
              "controller.hinf.weight_direct=1.0"]


def spec(*overrides: str, rate: int = 1):
    cfg = load_config(RODLESS, [*overrides, f"controller.inner_sample_time_s={0.005 / rate!r}"])
    return cfg.controller.hinf, cfg.controller.inner_sample_time_s


# The paper's disk (section IV-A) with the weights that put the unconstrained optimum at its
# centre (docs/design-notes.md, section 2); the shipped configs use a -150 disk (section 9).
PAPER_DISK = ('controller.hinf.region=[{kind="disk",center=-300.0,radius=15.0}]',
              "controller.hinf.weight_control=4.714045e-3", "controller.hinf.weight_disturbance=212.132034")


def region_set(text: str) -> str:
    return f"controller.hinf.region={text}"


def ss_plant(p) -> control.StateSpace:
    ny, nu = p.C2.shape[0], p.B2.shape[1]
    return control.ss(p.A, np.hstack([p.B1, p.B2]), np.vstack([p.C1, p.C2]),
                      np.block([[p.D11, p.D12], [p.D21, np.zeros((ny, nu))]]))


def independent_checks(d: hinf.HinfDesign, inside) -> None:
    """Poles, unit DC gain and ||T_we||inf of ``d`` recomputed with python-control."""
    K = control.tf(d.num, d.den)
    P = control.tf([1.0], [1.0, 0.0])                  # the integrator dy/dt = u_aux
    G_cl = control.feedback(-P * K, 1)                 # u_aux = K (y - y_ref)
    poles = np.sort_complex(control.poles(G_cl))
    np.testing.assert_allclose(poles, np.sort_complex(d.poles), rtol=1e-6)
    assert all(inside(z) for z in poles), poles
    assert math.isclose(float(np.real(control.dcgain(G_cl))), 1.0, rel_tol=1e-9)
    # T_we through python-control's own LFT (u = K y), norm by AB13DD
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        T = ss_plant(d.plant).lft(control.ss(d.AK, d.BK, d.CK, d.DK), 1, 1)
        norm = control.norm(T, p="inf")
    assert math.isclose(norm, d.hinf_norm, rel_tol=1e-6)
    assert d.hinf_norm <= d.gamma * (1 + 1e-4)                     # the LMI bound holds
    assert d.gamma_optimal <= d.gamma <= 1.01 * d.gamma_optimal * (1 + 1e-9)
    assert d.riccati_gamma <= d.gamma_optimal * (1 + 1e-3)         # Riccati: lower bound


def disk(c: float, r: float):
    return lambda z: abs(z - c) < r


PAPER_REGIONS = [
    # paper section IV-A: disk centre -300, radius 15 (shipped configs)
    ('[{kind="disk",center=-300.0,radius=15.0}]', 1, disk(-300.0, 15.0)),
    # paper section IV-A: disk centre -350, radius 25
    ('[{kind="disk",center=-350.0,radius=25.0}]', 1, disk(-350.0, 25.0)),
    # paper's "high gain" design, poles at -450: a small disk and a box, with a 4x faster inner
    # loop (at Ts = 5 ms the discretised loop is unstable, see test_high_gain_needs_faster_inner_loop)
    ('[{kind="disk",center=-450.0,radius=10.0}]', 4, disk(-450.0, 10.0)),
    ('[{kind="vstrip",left=-460.0,right=-440.0},{kind="hstrip",half_width=10.0}]', 4,
     lambda z: -460.0 < z.real < -440.0 and abs(z.imag) < 10.0),
]


@pytest.mark.parametrize("region, rate, inside", PAPER_REGIONS, ids=["disk300", "disk350", "disk450", "box450"])
def test_paper_regions_verified(region, rate, inside):
    d = hinf.design_inner(*spec(region_set(region), rate=rate))
    independent_checks(d, inside)
    assert np.all(np.abs(d.discrete_poles) < 1.0)
    # K(s) is the paper's form (40): first order, negative gain (sign convention of eq. 43)
    assert len(d.num) == 2 and len(d.den) == 2 and d.num[0] < 0 and d.num[1] < 0


def test_default_design_costs_nothing_over_riccati():
    # With the paper-disk weights the unconstrained optimum (control.hinfsyn, SB10AD) has its
    # closed-loop pole at -300 rad/s; the disk then costs < 0.1 % of gamma.
    h, ts = spec(*PAPER_DISK)
    d = hinf.design_inner(h, ts)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, cl, gam, _ = control.hinfsyn(ss_plant(d.plant), 1, 1)
    assert math.isclose(d.riccati_gamma, gam, rel_tol=1e-9)
    assert math.isclose(gam, math.sqrt(2.0), rel_tol=1e-4)  # balanced weights: sqrt(2), design-notes
    slow = min(control.poles(cl), key=abs)
    assert math.isclose(abs(slow), 300.0, rel_tol=1e-3)
    assert d.gamma_optimal <= gam * (1 + 1e-3)


@pytest.mark.parametrize("center, radius", [(-300.0, 15.0), (-350.0, 25.0)])
def test_literal_eq39_region_alone_decides(center, radius):
    # ../shared/NOTES.md: with (39) as printed, gamma* = q - r for a disk centred at -q with
    # radius r (the minimal gain that reaches the disk). The LMI region is shrunk by
    # REGION_SHRINK * frequency scale, which moves the bound by the same amount.
    h, ts = spec(*LITERAL_39, region_set(f'[{{kind="disk",center={center},radius={radius}}}]'))
    d = hinf.design_inner(h, ts)
    shrink = hinf.REGION_SHRINK * (abs(center) + radius)
    assert math.isclose(d.gamma_optimal, -center - radius + shrink, rel_tol=1e-5)
    independent_checks(d, disk(center, radius))
    # the slow pole sits on the disk's near edge: the region, not the weights, set it
    assert math.isclose(max(d.poles.real), center + radius, abs_tol=0.1)


def test_weights_change_the_design():
    base = hinf.design_inner(*spec())
    fast = hinf.design_inner(*spec("controller.hinf.weight_control=1e-3", "controller.hinf.weight_disturbance=1000.0"))
    # same region, different weights: a different controller (DC gain K(0) differs by > 1 %)
    k0 = base.num[-1] / base.den[-1]
    k1 = fast.num[-1] / fast.den[-1]
    assert abs(k1 - k0) > 0.01 * abs(k0)
    assert fast.gamma_optimal > 2.0 * base.gamma_optimal


def test_conditioning_fix_needed():
    # ../shared/NOTES.md: recovery at the raw optimum is ill conditioned (I - RS ~ 0). With SCS
    # the raw recovery puts a pole outside the disk; the conditioning re-solve fixes it.
    h, _ = spec(*LITERAL_39)
    p = hinf.inner_plant(h)
    region = reg.Disk(center=-300.0, radius=15.0)
    with pytest.raises(VerificationError, match="outside the disk"):
        hinf.synthesize(p, region, "scs", condition=False)
    good = hinf.synthesize(p, region, "scs", condition=True)
    assert all(abs(z + 300.0) < 15.0 for z in good.verification.poles)
    assert good.min_sv_I_minus_RS > 1e-2        # I - RS well away from singular
    raw = hinf.synthesize(p, region, "clarabel", condition=False)  # passes, but only just:
    assert raw.min_sv_I_minus_RS < 1e-4
    # In the plant's own units (no time scaling / state balancing) Clarabel's raw recovery fails
    # too (NOTES: a pole at about -167 rad/s); the re-solve alone rescues it.
    with pytest.raises(VerificationError, match="outside the disk"):
        hinf.synthesize(p, region, "clarabel", condition=False, scale=False)
    fixed = hinf.synthesize(p, region, "clarabel", condition=True, scale=False)
    assert all(abs(z + 300.0) < 15.0 for z in fixed.verification.poles)


def test_scs_alternative_agrees_with_clarabel():
    h, ts = spec(*PAPER_DISK)
    a = hinf.design_inner(h, ts)
    b = hinf.design_inner(*spec(*PAPER_DISK, 'controller.hinf.solver="scs"'))
    assert b.solver == "scs"
    assert math.isclose(a.gamma_optimal, b.gamma_optimal, rel_tol=1e-4)
    independent_checks(b, disk(-300.0, 15.0))


def test_general_plant_two_states():
    # A general plant (not the integrator): a lightly damped second-order plant, sector region.
    wn, zeta = 50.0, 0.05
    p = hinf.GeneralizedPlant(
        A=np.array([[0.0, 1.0], [-wn**2, -2 * zeta * wn]]), B1=np.array([[0.0, 0.0], [1.0, 0.0]]),
        B2=np.array([[0.0], [1.0]]), C1=np.array([[1.0, 0.0], [0.0, 0.0]]), C2=np.array([[1.0, 0.0]]),
        D11=np.zeros((2, 2)), D12=np.array([[0.0], [0.1]]), D21=np.array([[0.0, 0.1]]))
    region = reg.Intersection(parts=(reg.Sector(min_damping=0.5), reg.HalfPlane(alpha_=10.0)))
    s = hinf.synthesize(p, region, "clarabel")
    poles = s.verification.poles
    assert len(poles) == 4
    assert all(z.real < -10.0 and -z.real / abs(z) > 0.5 for z in poles)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        T = ss_plant(p).lft(control.ss(s.controller.AK, s.controller.BK, s.controller.CK, s.controller.DK), 1, 1)
        assert control.norm(T, p="inf") <= s.gamma * (1 + 1e-4)


def test_gamma_bound_too_small():
    with pytest.raises(InfeasibleError, match="gamma_max") as err:
        hinf.design_inner(*spec("controller.hinf.gamma_max=1.2"))
    assert "\n" not in str(err.value) and "relax" in str(err.value)
    ok = hinf.design_inner(*spec("controller.hinf.gamma_max=1.5"))
    assert ok.gamma <= 1.5


@pytest.mark.parametrize("region, words", [
    ('[{kind="disk",center=300.0,radius=15.0}]', "right half-plane"),
    ('[{kind="disk",center=-300.0,radius=15.0},{kind="vstrip",left=-100.0,right=-50.0}]', "empty"),
])
def test_unreachable_region(region, words):
    with pytest.raises(InfeasibleError, match=words):
        hinf.design_inner(*spec(region_set(region)))


def test_published_controller_verified():
    # paper eq. (43) with the exponent read as +4 (configs/paper_published.toml):
    # K(s) = -(263.8 s + 9.15e4)/(s + 339.8); eq. (41): s^2 + (K1 + K3) s + K2 = 0
    num, den = (-263.8, -9.15e4), (1.0, 339.8)
    h, ts = spec('controller.hinf.source="published"', f"controller.hinf.published_num={list(num)}",
                 f"controller.hinf.published_den={list(den)}", region_set('[{kind="disk",center=-300.0,radius=25.0}]'))
    d = hinf.design_inner(h, ts)
    expected = np.sort_complex(np.roots([1.0, 263.8 + 339.8, 9.15e4]))   # eq. (41)
    np.testing.assert_allclose(np.sort_complex(d.poles), expected, rtol=1e-9)
    assert d.gamma is None and d.hinf_norm >= d.riccati_gamma
    # the radius-15 disk of section IV-A does not contain them: verification refuses
    h15, _ = spec('controller.hinf.source="published"', f"controller.hinf.published_num={list(num)}",
                  f"controller.hinf.published_den={list(den)}")
    with pytest.raises(VerificationError, match="outside"):
        hinf.design_inner(h15, ts)


def test_to_json_fields():
    d = hinf.design_inner(*spec())
    j = json.loads(json.dumps(d.to_json(), allow_nan=False))
    assert set(j["plant"]) == {"A", "B1", "B2", "C1", "C2", "D11", "D12", "D21"}
    assert np.array(j["plant"]["D11"]).shape == (2, 2)
    assert j["region"]["kind"] == "disk" and np.array(j["region"]["alpha"]).shape == (2, 2)
    assert len(j["num"]) == 2 and len(j["den"]) == 2
    assert np.array(j["poles"]).shape == (2, 2) and np.array(j["discrete_poles"]).shape == (2, 2)
    for key in ("gamma", "hinf_norm", "riccati_gamma", "solve_seconds"):
        assert isinstance(j[key], float) and j[key] > 0
    assert j["solver"] == "clarabel" and j["method"] == "tustin" and j["sample_time_s"] == 0.005
    for key in ("Ad", "Bd", "Cd", "Dd"):
        assert np.array(j[key]).shape == (1, 1)
    assert "K(s)" in d.summary() and "Riccati" in d.summary()
