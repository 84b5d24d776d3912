"""The cascade position model: inner closed loop, ZOH CARIMA model, units and errors."""

from __future__ import annotations

import json
from types import SimpleNamespace

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pneucascade.config import load_config
from pneucascade.errors import InfeasibleError
from pneucascade.model.mechanics import design_equivalent_mass_kg
from pneucascade.synthesis import cascade
from tests.conftest import CONFIGS

K_PAPER = SimpleNamespace(num=np.array([-263.8, -9.15e4]), den=np.array([1.0, 339.8]), source="published")


def test_inner_closed_loop_is_eq_41_with_unit_dc_gain():
    num, den = cascade.inner_closed_loop(K_PAPER.num, K_PAPER.den)
    # paper eq. (41): (K1 s + K2) / (s^2 + (K1 + K3) s + K2)
    np.testing.assert_allclose(num, [263.8, 9.15e4], rtol=1e-15)
    np.testing.assert_allclose(den, [1.0, 263.8 + 339.8, 9.15e4], rtol=1e-15)
    assert np.polyval(num, 0.0) / np.polyval(den, 0.0) == pytest.approx(1.0, abs=1e-15)


def test_inner_closed_loop_against_feedback_interconnection():
    # independent: python-control's feedback() of the integrator plant with u_aux = K (y - y_ref)
    K = control.tf(K_PAPER.num, K_PAPER.den)
    plant = control.tf([1.0], [1.0, 0.0])
    # y = P K (y - y_ref)  =>  y / y_ref = -P K / (1 - P K) = feedback(-P K, 1, sign=+1)... written out:
    cl = control.minreal(control.feedback(plant * K, 1, sign=+1) * -1, verbose=False)
    num, den = cascade.inner_closed_loop(K_PAPER.num, K_PAPER.den)
    w = np.array([0.0, 1.0, 30.0, 300.0, 3000.0])
    ref = np.array([complex(cl(1j * x)) for x in w])
    got = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
    np.testing.assert_allclose(got, ref, rtol=1e-12)


def test_wrong_sign_controller_is_rejected():
    with pytest.raises(InfeasibleError, match="not stable"):
        cfg = load_config(CONFIGS / "paper_rodless.toml")
        cascade.position_model(cfg, SimpleNamespace(num=-K_PAPER.num, den=K_PAPER.den, source="published"))


def test_zoh_matches_python_control_c2d():
    num = np.array([263.8, 9.15e4]) / 8.1
    den = np.polymul([1, 0, 0], [1, 603.6, 9.15e4])
    A, B = cascade.zoh_carima(num, den, 0.005)
    # independent: python-control c2d(zoh) of the same transfer function
    d = control.c2d(control.tf(num, den), 0.005, method="zoh")
    dn, dd = np.array(d.num[0][0]), np.array(d.den[0][0])
    np.testing.assert_allclose(A, dd / dd[0], rtol=0, atol=1e-9)
    # c2d goes tf -> ss -> tf through the defective double pole at z = 1, which costs it about
    # 8 digits; the tight check is the sampled step response below
    np.testing.assert_allclose(B, (dn / dd[0])[-4:], rtol=0, atol=1e-7 * np.max(np.abs(B)))


def test_zoh_step_response_equals_sampled_continuous_response():
    # independent: the ZOH model's step response equals the continuous step response at the
    # sample instants; the continuous one is integrated by solve_ivp (DOP853, tight tolerances)
    num = np.array([263.8, 9.15e4]) / 8.844
    den = np.polymul([1, 0, 0], [1, 603.6, 9.15e4])
    A, B = cascade.zoh_carima(num, den, 0.005)
    n = 40
    y = np.zeros(n)
    u = np.ones(n)
    for t in range(1, n):   # A y(t) = B u(t-1), eq. (27) with d = 0
        y[t] = -sum(A[i] * y[t - i] for i in range(1, len(A)) if t - i >= 0) + \
            sum(B[i] * u[t - 1 - i] for i in range(len(B)) if t - 1 - i >= 0)
    ac = np.zeros((4, 4))
    ac[:-1, 1:] = np.eye(3)
    ac[-1, :] = -den[1:][::-1]
    c = np.concatenate([num[::-1], [0.0, 0.0]])
    sol = solve_ivp(lambda t, x: ac @ x + np.array([0, 0, 0, 1.0]), (0, (n - 1) * 0.005), np.zeros(4),
                    t_eval=np.arange(n) * 0.005, method="DOP853", rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(y, c @ sol.y, rtol=1e-10, atol=1e-16)


@pytest.mark.parametrize("name, ref_unit", [("paper_rodless", "Pa"), ("paper_double_acting", "N")])
def test_units_scales_and_mass_follow_the_config(name, ref_unit):
    cfg = load_config(CONFIGS / f"{name}.toml")
    m = cascade.position_model(cfg, K_PAPER)
    assert m.ref_unit == ref_unit and m.load_unit == "rad"
    assert m.y_scale == cfg.arm.pulley_radius_m
    assert m.u_scale == (cfg.cylinder.area_1_m2 if ref_unit == "Pa" else 1.0)
    assert m.mass_source == "mechanics" and m.M == design_equivalent_mass_kg(cfg)
    # the DC gain of the model B/A per unit mass grows as 1/M: B scales exactly with 1/M
    m2 = cascade.position_model(load_config(CONFIGS / f"{name}.toml", ["controller.gpc.equivalent_mass_kg=1.0"]), K_PAPER)
    np.testing.assert_allclose(m.B * m.M, m2.B, rtol=0, atol=1e-12 * np.max(np.abs(m2.B)))
    blob = json.loads(json.dumps(m.to_json()))
    assert blob["M"] == m.M and "model_input" in blob["units"] and blob["units"]["y_ref"].startswith(ref_unit)
    assert "M = " in m.summary()


def test_nonpositive_mass_is_a_config_error(cli):
    p = cli("synth", CONFIGS / "paper_published.toml", "--set", "controller.gpc.equivalent_mass_kg=-1")
    assert p.returncode == 2
    assert "equivalent_mass_kg" in p.stderr and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_synth_json_has_cascade_and_gpc(cli):
    p = cli("synth", CONFIGS / "paper_rodless.toml", "--json")
    assert p.returncode == 0, p.stderr
    blob = json.loads(p.stdout)
    g = blob["gpc"]
    for key in ("Ts", "N1", "N2", "Nu", "lambda", "delta", "d", "A", "B", "K", "R", "S", "T", "safe", "scales"):
        assert key in g
    assert g["A"][0] == 1.0 and abs(sum(g["A"])) < 1e-12      # double integrator: A(1) = 0
    assert len(g["K"]) == g["N2"] - g["N1"] + 1
    assert blob["cascade"]["M"] > 0 and "model_input" in blob["cascade"]["units"]
