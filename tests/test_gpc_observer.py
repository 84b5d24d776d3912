"""The GPC's observer polynomial T (synthesis/gpc.py) and the payload-scheduled gains of the
generated C (NAME_set_payload).

Independent references:
* a noise-free CARIMA simulation: the T-filtered predictor must predict the model's own future
  output exactly whatever T is (T only shapes how noise and disturbances enter);
* the direct law ``du = K (w - f)`` with the filtered free response, against the safe
  filtered-increment form that the C runs;
* ``prediction_matrices`` (T = 1) for the step-response matrix G, which T must not change;
* linear interpolation written out here for set_payload, and the table rows at grid points.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneucascade.codegen import build
from tests.support import harness
from pneucascade.codegen.ctypes_binding import Controller
from pneucascade.codegen.reference import ReferenceController
from pneucascade.codegen.spec import STATUS_BAD_INPUT
from pneucascade.config import load_config
from pneucascade.synthesis import cascade, gpc, hinf
from pneucascade.synthesis.pipeline import synthesize

from conftest import CONFIGS, require_tool

T_POLES = (0.65, 0.3)


@pytest.fixture(scope="module")
def model():
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    inner = hinf.design_inner(cfg.controller.hinf, cfg.controller.inner_sample_time_s)
    return cfg, cascade.position_model(cfg, inner)


def _filter(x: np.ndarray, T: np.ndarray) -> np.ndarray:
    out = np.zeros_like(x)
    for t in range(len(x)):
        out[t] = x[t] - sum(T[i] * out[t - i] for i in range(1, len(T)) if t - i >= 0)
    return out


def test_observer_polynomial_coefficients():
    # (1 - 0.5 z^-1)(1 - 0.2 z^-1) = 1 - 0.7 z^-1 + 0.1 z^-2
    assert np.allclose(gpc.observer_polynomial((0.5, 0.2)), [1.0, -0.7, 0.1])
    assert np.array_equal(gpc.observer_polynomial(()), [1.0])


def test_filtered_predictor_is_exact_on_noise_free_model_data(model):
    _, m = model
    A, B = np.asarray(m.A), np.asarray(m.B)
    T = gpc.observer_polynomial(T_POLES)
    N2 = 20
    G, Fs, Gs = gpc.filtered_prediction(A, B, 0, T, 1, N2, N2)
    at = np.convolve([1.0, -1.0], A)
    rng = np.random.default_rng(3)
    n = 200
    du = rng.standard_normal(n) * 10.0
    y = np.zeros(n)
    for t in range(n):   # Atilde y(t) = B du(t-1), the CARIMA model without noise
        acc = sum(B[i] * du[t - 1 - i] for i in range(len(B)) if t - 1 - i >= 0)
        acc -= sum(at[i] * y[t - i] for i in range(1, len(at)) if t - i >= 0)
        y[t] = acc
    yf, duf = _filter(y, T), _filter(du, T)
    t0 = 150
    future = du[t0:t0 + N2]
    for r, (F, Gm) in enumerate(zip(Fs, Gs)):
        j = r + 1
        free = sum(F[k] * yf[t0 - k] for k in range(len(F))) + sum(Gm[i] * duf[t0 - 1 - i] for i in range(len(Gm)))
        pred = G[r] @ future + free
        assert pred == pytest.approx(y[t0 + j], rel=1e-9, abs=1e-12 * np.max(np.abs(y)))


def test_step_response_does_not_depend_on_T(model):
    _, m = model
    G0, _, _ = gpc.prediction_matrices(m.A, m.B, 0, 1, 50, 50)
    G1, _, _ = gpc.filtered_prediction(m.A, m.B, 0, gpc.observer_polynomial(T_POLES), 1, 50, 50)
    assert np.allclose(G1, G0, rtol=1e-10, atol=0.0)


def test_safe_form_equals_direct_filtered_law(model):
    cfg, m = model
    d = gpc.design_gpc(m, cfg.controller.gpc, observer_poles=T_POLES)
    T = d.t_filter
    _, Fs, Gs = gpc.filtered_prediction(m.A, m.B, 0, T, d.N1, d.N2, d.Nu)
    fold = d.y_scale / d.u_scale
    rng = np.random.default_rng(7)
    n = 120
    y = np.cumsum(rng.standard_normal(n)) * 1e-3
    du = rng.standard_normal(n) * 50.0
    yf, duf, dyf = _filter(y, T), _filter(du, T), _filter(np.diff(y, prepend=0.0), T)
    t = 100
    w = y[t] + rng.standard_normal(d.N2 - d.N1 + 1) * 1e-2
    f = np.array([sum(F[k] * yf[t - k] for k in range(len(F))) + sum(Gm[i] * duf[t - 1 - i] for i in range(len(Gm)))
                  for F, Gm in zip(Fs, Gs)])
    direct = float(d.K @ (w - f))
    safe = float(d.K @ (w - y[t]) - sum(d.c_dy[i] / fold * dyf[t - i] for i in range(len(d.c_dy)))
                 - sum(d.r[i] * duf[t - 1 - i] for i in range(len(d.r))))
    assert safe == pytest.approx(direct, rel=1e-9)


def test_T_equal_one_keeps_the_closed_form(model):
    cfg, m = model
    a = gpc.design_gpc(m, cfg.controller.gpc, observer_poles=())
    G, Fm, Gp = gpc.prediction_matrices(m.A, m.B, 0, a.N1, a.N2, a.Nu)
    S = a.K @ Fm
    stilde = -np.cumsum(S[::-1])[::-1][1:]       # module docstring of synthesis/gpc.py
    assert np.allclose(a.c_dy, stilde * a.y_scale / a.u_scale, rtol=1e-12)
    assert np.allclose(a.r, a.K @ Gp, rtol=1e-12)


@pytest.mark.parametrize("config, overrides", [   # the rest gains measured for each (design-notes section 9, rung 23)
    ("paper_double_acting", ("controller.gpc.rest_observer_poles=[0.85,0.85]",)),
    ("paper_rodless", ("controller.gpc.rest_observer_poles=[0.7,0.7,0.65]",))])
def test_rest_gains_are_the_T_filtered_gpc_of_each_payload_model(config, overrides):
    """Synthesis.gpc_rest (controller.gpc.rest_observer_poles, the C's rest gains) against a direct
    computation written out here: on data that satisfies the CARIMA model exactly, the T-filtered
    predictor predicts exactly whatever T is, so the rest design's safe form (increments and moves
    filtered by T_rest, its c_dy and r) must give the move du = K (w - f) with the free response f
    simulated forward here from the model with every future move 0. T_rest comes from numpy.poly."""
    cfg = load_config(CONFIGS / f"{config}.toml", overrides)
    poles = cfg.controller.gpc.rest_observer_poles
    assert poles, "the design runs rest gains"
    syn = synthesize(cfg)
    assert len(syn.gpc_rest) == len(syn.gpc_payload) == len(syn.payload_grid_kg)
    rng = np.random.default_rng(11)
    for d, dn in zip(syn.gpc_rest, syn.gpc_payload):
        assert np.allclose(d.t_filter, np.poly(poles), rtol=0.0, atol=1e-15)
        # the same model and K as the payload's design: at rest (constant preview) only ke_sum acts,
        # and the C keeps the payload's
        assert np.array_equal(d.A, dn.A) and np.array_equal(d.B, dn.B) and np.allclose(d.K, dn.K, rtol=1e-12)
        assert d.ke_sum == pytest.approx(dn.ke_sum, rel=1e-12)
        A, B, delay, T = np.asarray(d.A), np.asarray(d.B), int(d.d), d.t_filter
        at = np.convolve([1.0, -1.0], A)
        n, t = 260, 200
        du = np.concatenate([rng.standard_normal(t) * 20.0, np.zeros(n - t)])   # moves from t on: 0
        y = np.zeros(n)
        for k in range(n):   # Atilde y(k) = B du(k - 1 - delay)
            acc = sum(B[i] * du[k - 1 - delay - i] for i in range(len(B)) if k - 1 - delay - i >= 0)
            y[k] = acc - sum(at[i] * y[k - i] for i in range(1, len(at)) if k - i >= 0)
        f = y[t + d.N1:t + d.N2 + 1]               # the free response y(t+N1..t+N2), simulated
        w = y[t] + rng.standard_normal(d.N2 - d.N1 + 1) * 1e-3
        direct = float(d.K @ (w - f))
        fold = d.y_scale / d.u_scale
        dyf, duf = _filter(np.diff(y[:t + 1], prepend=0.0), T), _filter(du[:t], T)
        safe = float(d.K @ (w - y[t]) - sum(d.c_dy[i] / fold * dyf[t - i] for i in range(len(d.c_dy)))
                     - sum(d.r[i] * duf[t - 1 - i] for i in range(len(d.r))))
        assert safe == pytest.approx(direct, rel=1e-8)


def test_bad_observer_poles_are_config_errors(cli):
    r = cli("synth", CONFIGS / "paper_rodless.toml", "--set", "controller.gpc.observer_poles=[1.2]")
    assert r.returncode == 2 and "observer_poles" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


# ------------------------------------------------------------------ payload scheduling in the C

@pytest.fixture(scope="module")
def built(tmp_path_factory):
    require_tool("gcc")
    tmp = tmp_path_factory.mktemp("payload")
    p = harness.prepare(CONFIGS / "paper_rodless.toml", tmp, ("codegen.precision=double",))
    lib = build.build_shared_library(p.gen_dir, "double", tmp / "lib")
    return p, lib


def test_payload_grid_designs_use_the_payload_mass():
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    syn = synthesize(cfg)
    assert syn.payload_grid_kg == (0.0, 2.5, 5.0)
    a = cfg.arm
    margin = cfg.controller.gpc.robust_payload_kg      # the feedback is designed for kg + margin
    for kg, M in zip(syn.payload_grid_kg, syn.payload_masses_kg):
        # rotary arm: m_moving + (J + m L^2) / r^2 (model/mechanics.py, load_mass_kg)
        expect = cfg.cylinder.moving_mass_kg + (a.inertia_kg_m2 + (kg + margin) * a.tip_distance_m**2) / a.pulley_radius_m**2
        assert M == pytest.approx(expect, rel=1e-12)
    # a heavier payload needs more force for the same error: the preview gains grow
    sums = [float(np.sum(g.ke)) for g in syn.gpc_payload]
    assert sums[0] < sums[1] < sums[2]


def test_set_payload_interpolates_the_tables(built):
    p, lib = built
    sp = p.spec
    ctl = Controller.from_dir(p.gen_dir, lib, "double")
    ref = ReferenceController(sp, p.plant)
    tab = np.array(sp.gpc_ke_tab)
    for kg in (0.0, 1.0, 2.5, 3.7, 5.0):
        assert ctl.set_payload(kg) == 0 and ref.set_payload(kg) == 0
        j = min(int(kg // 2.5), 1)
        a = (kg - 2.5 * j) / 2.5
        expect = tab[j] + a * (tab[j + 1] - tab[j])      # linear interpolation between grid rows
        got = np.frombuffer(ctl.state.gpc_ke, dtype=np.float64)
        assert np.allclose(got, expect, rtol=1e-12, atol=0.0)
        assert np.array_equal(got, np.array(ref.gpc_ke))   # C and reference bit for bit
        assert ctl.state.payload_kg == kg


@pytest.mark.parametrize("kg", [math.nan, math.inf, -math.inf, -1e-3, -5.0, 5.0 + 1e-9, 1e9])
def test_set_payload_rejects_bad_values_and_keeps_the_state(built, kg):
    p, lib = built
    ctl = Controller.from_dir(p.gen_dir, lib, "double")
    ref = ReferenceController(p.spec, p.plant)
    assert ctl.set_payload(1.5) == 0 and ref.set_payload(1.5) == 0
    before = bytes(ctl.state)
    assert ctl.set_payload(kg) == STATUS_BAD_INPUT
    assert ref.set_payload(kg) == STATUS_BAD_INPUT
    assert bytes(ctl.state) == before
    assert ref.payload_kg == 1.5


def test_payload_takes_effect_at_the_next_gpc_sample_and_matches_the_reference(built):
    p, lib = built
    sp = p.spec
    ctl = Controller.from_dir(p.gen_dir, lib, "double")
    ref = ReferenceController(sp, p.plant)
    ctl.reset(0.0)
    ref.reset(0.0)
    other = Controller.from_dir(p.gen_dir, lib, "double")   # told nothing
    other.reset(0.0)
    m = sp.inner_rate_multiple
    p_mid = 0.5 * (sp.pressure_max_Pa + sp.pressure_min_Pa) * 0.3
    outs = []
    for k in range(4 * m):
        if k == m + 2:       # mid GPC period: same output until the next GPC call
            assert ctl.set_payload(4.0) == 0 and ref.set_payload(4.0) == 0
        theta = 0.002 * k
        args = (theta, p_mid + 100.0 * k, p_mid - 50.0 * k, 0.1)
        c, r, o = ctl.step(*args), ref.step(*args), other.step(*args)
        assert c[0] == r.valve_voltage and c[1] == r.dp_ref            # double build = reference
        outs.append((k, c[1], o[1]))
    for k, told, untold in outs:
        if k < 2 * m:
            assert told == untold       # before the next GPC sample nothing changed
    assert any(told != untold for k, told, untold in outs if k >= 2 * m)


# ------------------------------------------------------------------ preview smoothing

def test_smoothed_preview_keeps_the_feedback_and_has_no_phase_lag():
    rng = np.random.default_rng(5)
    kw = rng.uniform(0.0, 1.0, 50)
    sigma = 4.0                                    # samples
    out = gpc.smoothed_preview(kw, sigma)
    assert np.sum(out) == pytest.approx(np.sum(kw), rel=1e-12)     # the gain on theta(t) is unchanged
    assert np.array_equal(gpc.smoothed_preview(kw, 0.0), kw)
    # on a slow sinusoid far from the window's ends, sum_i kw'_i w_i = sum_j kw_j w_s,j with w_s the
    # Gaussian-smoothed sinusoid: amplitude exp(-(omega sigma)^2 / 2), no phase shift (analytic)
    kw = np.zeros(200)
    kw[100] = 1.0
    omega = 0.2                                    # rad per sample
    out = gpc.smoothed_preview(kw, sigma)
    idx = np.arange(200)
    for phase in (0.0, 0.7, 1.9):
        w = np.sin(omega * idx + phase)
        assert float(out @ w) == pytest.approx(math.exp(-0.5 * (omega * sigma) ** 2) * w[100], abs=2e-4)


def test_reference_trajectory_weights():
    # Clarke's r(t+j) = a r(t+j-1) + (1-a) w(t+j), r(t) = y(t): written out for three samples
    K = np.array([1.0, 2.0, 3.0])
    a = 0.5
    kw = gpc.preview_weights(K, a)
    # sum_j K_j (r_j - y) with r_1 = a y + (1-a) w1, r_2 = a r_1 + (1-a) w2, r_3 = a r_2 + (1-a) w3
    y, w = 0.3, np.array([1.0, -2.0, 0.5])
    r = []
    prev = y
    for wj in w:
        prev = a * prev + (1 - a) * wj
        r.append(prev)
    assert float(K @ (np.array(r) - y)) == pytest.approx(float(kw @ (w - y)), rel=1e-12)


def test_robust_payload_margin_designs_for_a_heavier_load():
    cfg = load_config(CONFIGS / "paper_rodless.toml", ["controller.gpc.robust_payload_kg=2.5"])
    syn = synthesize(cfg)
    a = cfg.arm
    for kg, M in zip(syn.payload_grid_kg, syn.payload_masses_kg):
        # the GPC for a told payload kg is designed with kg + 2.5 at the tip (model/mechanics.py)
        expect = cfg.cylinder.moving_mass_kg + (a.inertia_kg_m2 + (kg + 2.5) * a.tip_distance_m**2) / a.pulley_radius_m**2
        assert M == pytest.approx(expect, rel=1e-12)
