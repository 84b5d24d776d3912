"""The testbed's supply-air meter (model/cylinder.py, issue 10) against an independent
integration of the supply flow, at rest and in the loop (the metric's own analytic tests are in
tests/test_metrics.py)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim.loop import balanced_rest_state
from pneucascade.cosim.metrics import air_normal_litres
from pneucascade.cosim.plant import CompiledPlant
from pneucascade.cosim.run import plant_model, simulate
from pneucascade.model import valve

from conftest import CONFIGS

TS = 1e-3


# ---- the supply-air meter of the testbed ----------------------------------------------------

def _supply_flow(cfg, nx):
    """q(x, p) [kg/s] through both supply edges, a CasADi function of the testbed state."""
    x, p = ca.SX.sym("x", nx), ca.SX.sym("p", 5)
    return ca.Function("q", [x, p], [valve.supply_mass_flow(cfg, x[4], x[2], x[3], p[1], p[3])])


def _pd_run(cfg, model, p, x0, seconds, moving):
    plant = CompiledPlant(model.sim_ode, TS, 4)          # the shipped h = 0.25 ms
    x, xs = x0.copy(), [x0.copy()]
    for k in range(int(round(seconds / TS))):
        s_ref = (0.026 if (k // 500) % 2 == 0 else -0.026) if moving else 0.0
        u = float(np.clip(60.0 * (s_ref - x[0]) - 4.0 * x[1], -5.0, 5.0)) if moving else 0.0
        plant.advance(x, u, p)
        xs.append(x.copy())
    return np.array(xs)


@pytest.mark.parametrize("name", ["paper_rodless", "paper_double_acting"])
def test_air_meter_equals_a_trapezoid_integration_of_the_supply_flow(name):
    cfg = load_config(CONFIGS / f"{name}.toml")
    model = plant_model(cfg)
    p = np.array(model.sim_nominal_parameters, dtype=float)
    x0 = balanced_rest_state(cfg, model.sim_ode, model.sim_rest_state(cfg), p)
    assert model.sim_state_names[-1] == "supply_air_kg" and x0[-1] == 0.0
    q = _supply_flow(cfg, x0.size)
    moving = _pd_run(cfg, model, p, x0, 1.5, moving=True)    # +-26 mm steps every 0.5 s
    flows = np.array([float(q(xx, p)) for xx in moving])
    trap = float(np.trapezoid(flows, dx=TS))
    # independent: trapezoid rule on the 1 kHz samples of the state vs the meter integrated by RK4
    # at 0.25 ms; measured 2e-5 (rodless) and 9e-5 (double-acting) relative
    assert moving[-1, -1] == pytest.approx(trap, rel=1e-3)
    # at rest (u = 0, spool centred) only the centre leakage flows: the meter is the leakage flow
    # times the time (to 1 %), and a small fraction of what the moves draw
    rest = _pd_run(cfg, model, p, x0, 1.5, moving=False)
    leak = float(q(x0, p))
    assert leak > 0
    assert rest[-1, -1] == pytest.approx(leak * 1.5, rel=0.01)
    assert rest[-1, -1] < 0.1 * moving[-1, -1]
    # the meter feeds nothing back: the mechanical and pressure states do not depend on it
    shifted = x0.copy()
    shifted[-1] = 1.0
    assert np.array_equal(np.asarray(model.sim_ode(shifted, 1.0, p))[:-1], np.asarray(model.sim_ode(x0, 1.0, p))[:-1])


def test_air_consumption_of_a_closed_loop_run():
    # in the loop: the pulse draws much more than the leakage over the same 8.5 s; the value is the
    # meter's mass over rho0 (ISO 8778)
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    run = simulate(cfg, "pulse", "cascade")
    model = plant_model(cfg)
    p = np.array(model.sim_nominal_parameters, dtype=float)
    x0 = balanced_rest_state(cfg, model.sim_ode, model.sim_rest_state(cfg), p)
    leak_NL = air_normal_litres(float(_supply_flow(cfg, x0.size)(x0, p)) * 8.5, cfg.air.reference_density_kg_per_m3)
    m = run.metrics
    assert m.air_consumption_NL == pytest.approx(
        air_normal_litres(run.result.supply_air_kg, cfg.air.reference_density_kg_per_m3), rel=1e-15)
    assert m.air_consumption_NL > 5 * leak_NL
    assert math.isfinite(m.valve_total_variation_V_per_s) and 0 <= m.valve_jump_fraction <= 1


@pytest.mark.parametrize("u_V", [3.0, -3.0, 0.0])
def test_supply_flow_is_both_supply_edges_by_iso_6358(u_V):
    """Independent of model/valve.py's edge code: ISO 6358 written out here for the two supply
    edges (supply -> chamber 1 through C+, supply -> chamber 2 through C-), the spool at u_V
    (critically lapped: C = C_max |a| + C_leak on the opening side, C_leak on the other)."""
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    v, air, ps = cfg.valve, cfg.air, cfg.supply.pressure_Pa
    p1, p2 = 3.1e5, 4.4e5
    a = u_V / ((v.max_voltage_V - v.neutral_voltage_V) if u_V >= 0 else (v.neutral_voltage_V - v.min_voltage_V))
    c_plus = v.sonic_conductance_m3_per_s_Pa * max(a, 0.0) + v.leakage_conductance_m3_per_s_Pa
    c_minus = v.sonic_conductance_m3_per_s_Pa * max(-a, 0.0) + v.leakage_conductance_m3_per_s_Pa
    b = v.critical_pressure_ratio

    def iso6358(C, p_up, p_down):       # ratio well inside the subsonic range here: no laminar end
        r = p_down / p_up
        factor = 1.0 if r <= b else math.sqrt(1.0 - ((r - b) / (1.0 - b)) ** 2)
        return air.reference_density_kg_per_m3 * C * p_up * math.sqrt(air.reference_temperature_K / air.temperature_K) * factor

    want = iso6358(c_plus, ps, p1) + iso6358(c_minus, ps, p2)
    got = float(valve.supply_mass_flow(cfg, u_V, p1, p2))
    assert got == pytest.approx(want, rel=1e-9)
