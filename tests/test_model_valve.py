"""Valve: ISO 6358 edge flow, spool geometry, chamber flows and the eq. (4) polynomial fit."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.model import valve

from conftest import CONFIGS

ISO = dict(b=0.3, r_lam=0.995, temperature_K=293.15, rho0_kg_per_m3=1.185, T0_K=293.15)
C = 2.75e-8  # m^3/(s Pa)


@pytest.fixture(scope="module")
def cfg():
    return load_config(CONFIGS / "paper_rodless.toml")


def q(p_a, p_b, c=C, **kw):
    return float(valve.edge_mass_flow(c, p_a, p_b, **{**ISO, **kw}))


def test_choked_flow_matches_hand_computation():
    # by hand from ISO 6358: rho0 C p_up sqrt(T0/T) = 1.185 * 2.75e-8 * 7.0e5 * 1 = 2.281125e-2 kg/s
    assert q(7.0e5, 1.0e5) == pytest.approx(2.281125e-2, rel=1e-12)
    assert q(7.0e5, 0.3 * 7.0e5) == pytest.approx(2.281125e-2, rel=1e-12)  # r = b is still choked
    # upstream temperature 4x the reference halves the flow: sqrt(T0 / T) = 1/2
    assert q(7.0e5, 1.0e5, temperature_K=4 * 293.15) == pytest.approx(2.281125e-2 / 2, rel=1e-12)


def test_subsonic_flow_matches_hand_computation():
    # by hand: r = 6/7, x = (6/7 - 0.3)/0.7 = 0.795918, sqrt(1 - x^2) = 0.605404,
    # q = 2.281125e-2 * 0.605404 = 1.381002e-2 kg/s
    assert q(7.0e5, 6.0e5) == pytest.approx(1.381002e-2, rel=1e-6)
    # catalogue cross-check (docs/testbed.md): 700 l/min ANR at 6 bar gauge with 1 bar drop
    assert q(7.0e5, 6.0e5) / 1.185 * 60e3 == pytest.approx(700.0, rel=0.01)


def test_flow_is_continuous_and_smooth_at_b_and_at_the_laminar_ratio():
    p_up = 5.0e5
    for r in (ISO["b"], ISO["r_lam"]):
        below, above = q(p_up, p_up * (r - 1e-9)), q(p_up, p_up * (r + 1e-9))
        assert abs(below - above) < 1e-6 * 2.3e-2  # slope x 2e-9 is ~4e-10; a jump would be larger
        # one-sided slopes agree (C1): finite differences 1e-6 on either side
        h = 1e-6
        left = (q(p_up, p_up * r) - q(p_up, p_up * (r - h))) / h
        right = (q(p_up, p_up * (r + h)) - q(p_up, p_up * r)) / h
        assert left == pytest.approx(right, rel=1e-3, abs=1e-6)


def test_zero_drop_gives_zero_flow_and_a_finite_symmetric_slope():
    p = 4.0e5
    assert q(p, p) == 0.0
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    dq = ca.Function("dq", [a, b], [ca.jacobian(valve.edge_mass_flow(C, a, b, **ISO), a)])
    h = 1.0  # Pa
    slope_fd = (q(p + h, p) - q(p - h, p)) / (2 * h)
    assert np.isfinite(float(dq(p, p))) and float(dq(p, p)) > 0
    assert float(dq(p, p)) == pytest.approx(slope_fd, rel=1e-4)
    # laminar: the flow is odd in the pressure drop near zero
    assert q(p + 10.0, p) == pytest.approx(-q(p, p + 10.0), rel=1e-3)


def test_flow_reverses_with_the_pressure_drop():
    assert q(1.0e5, 7.0e5) == pytest.approx(-q(7.0e5, 1.0e5), rel=1e-12)


def test_direction_convention_u_positive_fills_chamber_1(cfg):
    pm = 4.0e5
    q1, q2 = (float(v) for v in valve.chamber_mass_flows(cfg, 1.0, pm, pm))
    assert q1 > 0 and q2 < 0
    q1n, q2n = (float(v) for v in valve.chamber_mass_flows(cfg, -1.0, pm, pm))
    assert q1n < 0 and q2n > 0
    # the valve is symmetric: chamber 2 at command -u behaves as chamber 1 at u
    assert q2n == pytest.approx(q1, rel=1e-12)


def test_centre_position_only_leaks(cfg):
    q_open = float(valve.physics_flow(cfg, 5.0, 4.0e5))
    q_centre = float(valve.physics_flow(cfg, 0.0, 4.0e5))
    ratio = cfg.valve.leakage_conductance_m3_per_s_Pa / cfg.valve.sonic_conductance_m3_per_s_Pa
    assert 0 < abs(q_centre) < 2 * ratio * q_open


def test_spool_opening_saturates_at_the_voltage_limits(cfg):
    assert float(valve.spool_opening(cfg, 5.0)) == 1.0
    assert float(valve.spool_opening(cfg, 7.0)) == 1.0
    assert float(valve.spool_opening(cfg, -2.5)) == -0.5


@pytest.fixture(scope="module")
def fit(cfg):
    return valve.fit_valve(cfg)


def test_fit_is_a_least_squares_optimum(cfg, fit):
    # independent of how lstsq was called: at the optimum the residual on the fit grid is
    # orthogonal to every regressor p^k and p^k u (normal equations)
    pp, uu = np.meshgrid(np.linspace(fit.p_min, fit.p_max, 61), np.linspace(-fit.u_span, fit.u_span, 41))
    p, u = pp.ravel(), uu.ravel()
    qp = np.array([float(valve.physics_flow(cfg, a, b)) for a, b in zip(u, p)])
    qf = np.array([float(valve.fitted_flow(fit, a, b)) for a, b in zip(u, p)])
    powers = (p / fit.p_scale)[:, None] ** np.arange(fit.order + 1)
    X = np.hstack([powers, powers * (u / fit.u_span)[:, None]])
    grad = X.T @ (qf - qp)
    assert np.max(np.abs(grad)) < 1e-10 * np.max(np.abs(X.T @ qp))


def test_fit_error_report_is_honest(cfg, fit):
    # random points of the fit box, evaluated here, against the reported figures
    rng = np.random.default_rng(1)
    p = rng.uniform(fit.p_min, fit.p_max, 400)
    u = rng.uniform(-fit.u_span, fit.u_span, 400)
    err = np.array([float(valve.fitted_flow(fit, a, b) - valve.physics_flow(cfg, a, b)) for a, b in zip(u, p)])
    assert np.sqrt(np.mean(err**2)) == pytest.approx(fit.rms_error_kg_per_s, rel=0.15)
    assert np.max(np.abs(err)) <= 1.02 * fit.max_error_kg_per_s
    assert fit.max_error_rel == pytest.approx(fit.max_error_kg_per_s / fit.max_flow_kg_per_s)
    # the bound documented in docs/testbed.md: eq. (4) is linear in u, the physics is not
    assert fit.rms_error_rel < 0.10 and fit.max_error_rel < 0.35
    assert fit.condition_number < 1e6


def test_fit_coefficients_ascending_and_psi_positive_on_the_range(fit):
    assert fit.phi.shape == fit.psi.shape == (fit.order + 1,)
    # ascending order: the constant term is the value at p = 0
    assert float(valve.phi(fit, 0.0)) == pytest.approx(fit.phi[0])
    p = np.linspace(fit.p_min, fit.p_max, 50)
    assert all(float(valve.psi(fit, v)) > 0 for v in p)


def test_spool_dynamics_orders(cfg):
    first = load_config(CONFIGS / "paper_rodless.toml", ["valve.spool_model=first_order"])
    w = 2 * np.pi * cfg.valve.spool_bandwidth_Hz
    assert [float(v) for v in valve.spool_rates(first, [1.0], 3.0)] == pytest.approx([w * 2.0])
    r = [float(v) for v in valve.spool_rates(cfg, [1.0, 10.0], 3.0)]
    assert r == pytest.approx([10.0, w**2 * 2.0 - 2 * cfg.valve.spool_damping_ratio * w * 10.0])
    # the command saturates at max_voltage_V - neutral = 5 V
    assert float(valve.spool_rates(first, [0.0], 50.0)[0]) == pytest.approx(w * 5.0)
