"""Symbolic checks of the feedback-linearization law (10), each shown able to fail."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.model import build_plant
from pneucascade.model import linearization as lin
from pneucascade.model.valve import phi, psi

from conftest import CONFIGS

NAMES = ("paper_rodless", "paper_double_acting")


@pytest.fixture(scope="module", params=NAMES)
def plant(request):
    cfg = load_config(CONFIGS / f"{request.param}.toml")
    return cfg, build_plant(cfg)


def grid(plant_model, n: int = 300, seed: int = 0) -> np.ndarray:
    """Random points [s, sdot, p1, p2, u_aux] over the stroke, +-1 m/s, [p_atm, p_s], +-1e6."""
    rng = np.random.default_rng(seed)
    half = 0.45 * plant_model.stroke_m
    scale = 1e6 if plant_model.linearized_output == "pressure_difference" else 1e3
    return np.column_stack([rng.uniform(-half, half, n), rng.uniform(-1, 1, n),
                            rng.uniform(plant_model.p_atm, plant_model.p_supply, n),
                            rng.uniform(plant_model.p_atm, plant_model.p_supply, n),
                            rng.uniform(-scale, scale, n)])


def check(p, law):
    return lin.check_closed_loop(p.design_ode, law, p.linearized_output, p.A1, p.A2, grid(p), p.drift)


def test_output_follows_the_cylinder_type(plant):
    cfg, p = plant
    assert p.linearized_output == {"rodless": "pressure_difference", "double_acting": "force"}[cfg.cylinder.type]


def test_law_cancels_the_dynamics_symbolically_and_numerically(plant):
    _, p = plant
    c = check(p, p.law)
    assert c.affine_in_u
    assert c.structurally_zero and c.structural_nonzeros == 0
    assert c.max_rel_residual < 1e-12


def _perturbed_laws(p):
    s, sd, p1, p2, w = (ca.SX.sym(n) for n in ("s", "sdot", "p1", "p2", "u_aux"))
    f1, f2 = p.drift(s, sd, p1, p2), p.gain(s, p1, p2)
    return {
        "gain +1%": ca.Function("bad", [s, sd, p1, p2, w], [(w - f1) / (1.01 * f2)]),
        "drift +1%": ca.Function("bad", [s, sd, p1, p2, w], [(w - 1.01 * f1) / f2]),
        "whole law +1%": ca.Function("bad", [s, sd, p1, p2, w], [1.01 * p.law(s, sd, p1, p2, w)]),
    }


@pytest.mark.parametrize("which", ["gain +1%", "drift +1%", "whole law +1%"])
def test_checks_catch_a_perturbed_law(plant, which):
    _, p = plant
    c = check(p, _perturbed_laws(p)[which])
    assert not c.structurally_zero and c.structural_nonzeros > 0
    assert c.max_rel_residual > 1e-4


def test_law_matches_the_papers_formula(plant):
    # independent reference: eq. (9)-(10) typed from the paper (rodless), and its force form
    # A1 dp1/dt - A2 dp2/dt from eq. (7) for the double-acting cylinder, with the same phi, psi
    cfg, p = plant
    fit, g, r, T = p.valve_fit, p.polytropic_index, p.gas_constant, p.temperature_K
    pts = grid(p, 50, seed=3)
    for s, sd, p1, p2, w in pts:
        v1, v2 = p.V1_0 + p.A1 * s, p.V2_0 - p.A2 * s
        w1, w2 = (1.0, 1.0) if p.linearized_output == "pressure_difference" else (p.A1, p.A2)
        f1 = (w1 * g * r * T / v1 * float(phi(fit, p1)) - w2 * g * r * T / v2 * float(phi(fit, p2))
              - w1 * g * p.A1 / v1 * p1 * sd - w2 * g * p.A2 / v2 * p2 * sd)
        f2 = w1 * g * r * T / v1 * float(psi(fit, p1)) + w2 * g * r * T / v2 * float(psi(fit, p2))
        assert float(p.drift(s, sd, p1, p2)) == pytest.approx(f1, rel=1e-9, abs=1e-9 * abs(f2) * 5)
        assert float(p.gain(s, p1, p2)) == pytest.approx(f2, rel=1e-12)
        assert float(p.law(s, sd, p1, p2, w)) == pytest.approx((w - f1) / f2, rel=1e-8, abs=1e-9)


def test_relative_degree_one_for_the_linearized_output(plant):
    _, p = plant
    (lg,) = lin.lie_chain(p.design_ode, lambda x: lin.output_expression(p.linearized_output, x, p.A1, p.A2), 1)
    assert lg.nnz_out(0) > 0
    assert abs(float(lg(np.array([0.0, 0.0, 4e5, 4e5])))) > 0


def test_relative_degree_three_for_the_position(plant):
    # the paper's zero-dynamics argument: with y = s, L_g h = L_g L_f h = 0 for every state and
    # L_g L_f^2 h != 0, so 3 of the 4 states are fixed by y and one internal state remains
    _, p = plant
    lg0, lg1, lg2 = lin.lie_chain(p.design_ode, lambda x: x[0], 3)
    assert lg0.nnz_out(0) == 0 and lg1.nnz_out(0) == 0
    values = np.array([float(lg2(row[:4])) for row in grid(p, 40)])
    assert lg2.nnz_out(0) > 0 and np.all(values > 0)
    # independent value: L_g L_f^2 s = (A1 g3 - A2 g4) / M with g3, g4 from eq. (7) at s = 0
    fit, k = p.valve_fit, p.polytropic_index * p.gas_constant * p.temperature_K
    g3, g4 = k / p.V1_0 * float(psi(fit, 4e5)), -k / p.V2_0 * float(psi(fit, 4e5))
    assert float(lg2(np.array([0.0, 0.0, 4e5, 4e5]))) == pytest.approx(
        (p.A1 * g3 - p.A2 * g4) / p.equivalent_mass_kg, rel=1e-12)


def test_relative_degree_check_can_fail(plant):
    # the velocity has relative degree 2: L_g h = 0 but L_g L_f h is not
    _, p = plant
    lg0, lg1 = lin.lie_chain(p.design_ode, lambda x: x[1], 2)
    assert lg0.nnz_out(0) == 0 and lg1.nnz_out(0) > 0


def test_functions_are_pure_sx_with_the_codegen_signature(plant):
    _, p = plant
    assert p.law.is_a("SXFunction") and p.law.n_in() == 5 and p.law.n_out() == 1
    assert all(p.law.size_in(i) == (1, 1) for i in range(5)) and p.law.size_out(0) == (1, 1)
    assert p.law.name_in() == ["s", "sdot", "p1", "p2", "u_aux"]
    assert not p.law.has_free()
    assert p.gain.name_in() == ["s", "p1", "p2"] and p.drift.n_in() == 4
    assert p.sim_ode.is_a("SXFunction") and not p.sim_ode.has_free()


def test_f2_guard_from_the_nominal_gain(plant):
    cfg, p = plant
    pm = 0.5 * (p.p_supply + p.p_atm)
    k = p.polytropic_index * p.gas_constant * p.temperature_K * float(psi(p.valve_fit, pm))
    w1, w2 = (1.0, 1.0) if p.linearized_output == "pressure_difference" else (p.A1, p.A2)
    f2_hand = k * (w1 / p.V1_0 + w2 / p.V2_0)  # eq. (9) at s = 0
    assert p.f2_nominal == pytest.approx(f2_hand, rel=1e-12)
    assert p.f2_guard == pytest.approx(cfg.controller.min_linearizing_gain * abs(f2_hand), rel=1e-12)
    # documented in docs/linearization.md: f2 stays above 0.5 x nominal over the fit box and the
    # stroke, so the guard only acts outside it (extrapolated polynomial)
    S, P1, P2 = (a.ravel() for a in np.meshgrid(np.linspace(-p.stroke_m / 2, p.stroke_m / 2, 9),
                                                np.linspace(p.p_atm, p.p_supply, 21),
                                                np.linspace(p.p_atm, p.p_supply, 21)))
    f2 = np.asarray(p.gain.map(S.size)(S, P1, P2)).ravel()
    assert f2.min() > 0.5 * p.f2_nominal > p.f2_guard
