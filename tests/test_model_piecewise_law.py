"""The exact inversion of the ISO 6358 valve (``controller.linearization = "piecewise"``).

The flow is affine in u on each side of neutral (model/valve.py, branch_mass_flows), so the law
picks the branch by the sign of ``u_aux - f1`` and divides by that branch's gain. Checks, each
shown able to fail:

* symbolic: on each branch's design ODE the residual ``dy/dt(x, law) - u_aux`` is structurally
  zero (model/linearization.py, check_closed_loop, as for eq. 10);
* independent: the testbed's own valve (``valve.chamber_mass_flows`` with the spool at the
  command, two-way edges, clip at full opening) under the law gives ``dy/dt = u_aux`` to
  rounding wherever the command stays within the valve's range;
* both branch gains are positive and the law's sign is that of ``u_aux - f1``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.model import build_plant, chamber, cylinder, valve
from pneucascade.model import linearization as lin

from conftest import CONFIGS

NAMES = ("paper_rodless", "paper_double_acting")
PIECEWISE = 'controller.linearization="piecewise"'


@pytest.fixture(scope="module", params=NAMES)
def model(request):
    cfg = load_config(CONFIGS / f"{request.param}.toml", [PIECEWISE])
    p = build_plant(cfg)
    plus, minus = cylinder.build_branch_design_odes(cfg)
    return cfg, p, plus, minus


def points(p, n=400, seed=0):
    rng = np.random.default_rng(seed)
    half = 0.45 * p.stroke_m
    scale = 3e7 if p.linearized_output == "pressure_difference" else 3e7 * p.A1
    return np.column_stack([rng.uniform(-half, half, n), rng.uniform(-0.5, 0.5, n),
                            rng.uniform(1.05 * p.p_atm, 0.98 * p.p_supply, n),
                            rng.uniform(1.05 * p.p_atm, 0.98 * p.p_supply, n), rng.uniform(-scale, scale, n)])


def test_each_branch_cancels_its_dynamics_symbolically(model):
    _, p, plus, minus = model
    for ode in (plus, minus):
        branch = lin.derive(ode, p.linearized_output, p.A1, p.A2)
        c = lin.check_closed_loop(ode, branch.law, p.linearized_output, p.A1, p.A2, points(p), branch.drift)
        assert c.affine_in_u and c.structurally_zero and c.max_rel_residual < 1e-12


def test_a_perturbed_branch_law_is_caught(model):
    _, p, plus, _ = model
    branch = lin.derive(plus, p.linearized_output, p.A1, p.A2)
    z = [ca.SX.sym(n) for n in ("s", "sdot", "p1", "p2", "u_aux")]
    bad = ca.Function("bad", z, [1.01 * branch.law(*z)])
    c = lin.check_closed_loop(plus, bad, p.linearized_output, p.A1, p.A2, points(p), branch.drift)
    assert not c.structurally_zero and c.max_rel_residual > 1e-4


def _physics_ydot(cfg, p):
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u")
    q1, q2 = valve.chamber_mass_flows(cfg, u, x[2], x[3])      # the testbed's valve, static spool
    v1, v2 = chamber.chamber_volumes(x[0], p.A1, p.A2, p.V1_0, p.V2_0)
    air = dict(polytropic_index=p.polytropic_index, gas_constant=p.gas_constant, temperature_K=p.temperature_K)
    dp1 = chamber.pressure_rate(x[2], v1, p.A1 * x[1], q1, **air)
    dp2 = chamber.pressure_rate(x[3], v2, -p.A2 * x[1], q2, **air)
    c1, c2 = (1.0, 1.0) if p.linearized_output == "pressure_difference" else (p.A1, p.A2)
    return ca.Function("ydot", [x, u], [c1 * dp1 - c2 * dp2])


def test_the_law_inverts_the_testbed_valve(model):
    cfg, p, _, _ = model
    ydot = _physics_ydot(cfg, p)
    pts = points(p, 1500, seed=1)
    u = np.asarray(p.law.map(len(pts))(*pts.T)).ravel()
    inside = np.abs(u) <= 5.0                       # within the valve's command range
    assert inside.sum() > 0.7 * len(pts) and np.any(u[inside] > 1.0) and np.any(u[inside] < -1.0)
    got = np.asarray(ydot.map(int(inside.sum()))(pts[inside, :4].T, u[inside])).ravel()
    want = pts[inside, 4]
    assert np.max(np.abs(got - want) / np.maximum(np.abs(want), 1.0)) < 1e-9


def test_the_fit_law_does_not_invert_the_testbed_valve(model):
    # the same check on the eq. (4) law: it misses by up to the fit's error (docs/linearization.md)
    cfg, _, _, _ = model
    p_fit = build_plant(load_config(CONFIGS / f"{cfg.name}.toml", ['controller.linearization="paper_fit"']))
    ydot = _physics_ydot(cfg, p_fit)
    pts = points(p_fit, 500, seed=2)
    u = np.asarray(p_fit.law.map(len(pts))(*pts.T)).ravel()
    inside = np.abs(u) <= 2.0
    got = np.asarray(ydot.map(int(inside.sum()))(pts[inside, :4].T, u[inside])).ravel()
    assert np.max(np.abs(got - pts[inside, 4]) / np.maximum(np.abs(pts[inside, 4]), 1.0)) > 0.05


def test_branch_gains_are_positive_and_pick_the_sign(model):
    _, p, plus, minus = model
    gp = lin.derive(plus, p.linearized_output, p.A1, p.A2).gain
    gm = lin.derive(minus, p.linearized_output, p.A1, p.A2).gain
    pts = points(p, 300, seed=4)
    for s, sd, p1, p2, w in pts:
        a, b = float(gp(s, p1, p2)), float(gm(s, p1, p2))
        assert a > 0 and b > 0
        u = float(p.law(s, sd, p1, p2, w))
        g = float(p.law_gain(s, sd, p1, p2, w))
        assert g == pytest.approx(a if u >= 0 else b, rel=1e-12)   # the branch of u's sign


def test_config_key_chooses_the_law():
    fit = build_plant(load_config(CONFIGS / "paper_rodless.toml", ['controller.linearization="paper_fit"']))
    pw = build_plant(load_config(CONFIGS / "paper_rodless.toml", [PIECEWISE]))
    args = (0.0, 0.0, 4e5, 3e5, 1e6)
    assert float(fit.law(*args)) != pytest.approx(float(pw.law(*args)), rel=1e-3)
    assert float(pw.law_gain(*args)) > 0


def test_bad_linearization_is_a_config_error(cli):
    r = cli("model", CONFIGS / "paper_rodless.toml", "--set", 'controller.linearization="exact"')
    assert r.returncode == 2 and "controller.linearization" in r.stderr and "Traceback" not in r.stderr
