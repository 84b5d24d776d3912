"""build_plant: the PlantModel contract, the testbed ODE and the `pneucascade model` command."""

from __future__ import annotations

import dataclasses
import json

import casadi as ca
import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.model import PlantModel, build_plant, chamber, cylinder, valve

from conftest import CONFIGS, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"
DOUBLE = CONFIGS / "paper_double_acting.toml"


@pytest.fixture(scope="module")
def rodless():
    cfg = load_config(RODLESS)
    return cfg, build_plant(cfg)


def test_plant_is_frozen_and_complete(rodless):
    _, p = rodless
    assert isinstance(p, PlantModel)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.A1 = 1.0  # type: ignore[misc]
    assert p.sim_state_names == ("s_m", "sdot_m_per_s", "p1_Pa", "p2_Pa", "spool_V", "spool_rate_V_per_s",
                                 "supply_air_kg")
    assert p.sim_parameter_names == cylinder.SIM_PARAMETERS
    assert p.sim_ode.size_in(0) == (7, 1) and p.sim_ode.size_in(2) == (5, 1)


def test_first_order_spool_has_one_state():
    cfg = load_config(RODLESS, ["valve.spool_model=first_order"])
    p = build_plant(cfg)
    assert len(p.sim_state_names) == 6 and p.sim_ode.size_in(0) == (6, 1)
    assert p.sim_state_names[-1] == "supply_air_kg" and p.sim_rest_state(cfg).size == 6


def test_nominal_parameters_come_from_the_plant_table():
    cfg = load_config(RODLESS, ["plant.added_tip_mass_kg=2.0", "plant.supply_pressure_offset_Pa=-1e5",
                                "plant.friction_scale=0.5", "plant.valve_flow_scale=0.9",
                                "plant.dead_volume_scale=1.5"])
    assert build_plant(cfg).sim_nominal_parameters.tolist() == [2.0, 6.0e5, 0.5, 0.9, 1.5]


def test_rest_state_is_an_equilibrium(rodless):
    cfg, p = rodless
    flat = load_config(RODLESS, ["arm.plane_inclination_rad=0.0"])
    x0 = cylinder.sim_rest_state(flat)
    xdot = np.asarray(cylinder.build_sim_ode(flat)(x0, 0.0, p.sim_nominal_parameters)).ravel()
    # centre leakage in equals leakage out: the pressures do not move (Pa/s, vs ~1e7 when open)
    assert abs(xdot[2]) < 1e-3 and abs(xdot[3]) < 1e-3 and np.all(xdot[[0, 1, 4, 5]] == 0)
    assert p.p_atm < x0[2] < p.p_supply


def test_sim_ode_assembles_the_physics_valve_and_eq3(rodless):
    # consistency with the separately tested parts: spool at rest at u, no friction, flat plane,
    # rodless (no rod force): pressures follow eq. (3) with the physics flow, s follows eq. (5)
    cfg = load_config(RODLESS, ["arm.plane_inclination_rad=0.0"])
    p = build_plant(cfg)
    pv = np.array([0.0, cfg.supply.pressure_Pa, 0.0, 1.0, 1.0])
    u, x = 1.5, np.array([0.02, 0.1, 3.0e5, 5.0e5, 1.5, 0.0, 0.0])
    xdot = np.asarray(p.sim_ode(x, u, pv)).ravel()
    air = dict(polytropic_index=p.polytropic_index, gas_constant=p.gas_constant, temperature_K=p.temperature_K)
    q1, q2 = (float(v) for v in valve.chamber_mass_flows(cfg, 1.5, 3.0e5, 5.0e5))
    v1, v2 = chamber.chamber_volumes(0.02, p.A1, p.A2, p.V1_0, p.V2_0)
    assert xdot[2] == pytest.approx(chamber.pressure_rate(3.0e5, v1, p.A1 * 0.1, q1, **air), rel=1e-12)
    assert xdot[3] == pytest.approx(chamber.pressure_rate(5.0e5, v2, -p.A2 * 0.1, q2, **air), rel=1e-12)
    assert xdot[1] == pytest.approx((p.A1 * 3.0e5 - p.A2 * 5.0e5) / p.equivalent_mass_kg, rel=1e-12)
    assert xdot[4] == 0.0
    # the air meter: both supply edges of the physics valve (chamber 1 open to supply at u > 0)
    q_supply = float(valve.supply_mass_flow(cfg, 1.5, 3.0e5, 5.0e5))
    assert xdot[6] == pytest.approx(q_supply, rel=1e-12) and q_supply > 0
    # the fitted design ODE stays within the documented fit error of the physics
    dx_design = np.asarray(p.design_ode(x[:4], u)).ravel()
    q_err = (dx_design[2] - xdot[2]) * v1 / (p.polytropic_index * p.gas_constant * p.temperature_K)
    assert abs(q_err) <= 1.05 * p.valve_fit.max_error_kg_per_s


def test_sim_parameters_act(rodless):
    cfg, p = rodless
    x = np.array([0.0, 0.0, 2.0e5, 4.0e5, 2.0, 0.0, 0.0])
    base = np.asarray(p.sim_ode(x, 2.0, p.sim_nominal_parameters)).ravel()
    scaled = p.sim_nominal_parameters.copy()
    scaled[3] = 0.5  # valve flow scale halves every flow, hence every dp/dt at sdot = 0
    half = np.asarray(p.sim_ode(x, 2.0, scaled)).ravel()
    assert half[2:4] == pytest.approx(0.5 * base[2:4], rel=1e-12)
    heavier = p.sim_nominal_parameters.copy()
    heavier[0] = 1.0  # 1 kg at the tip: mass 8.85 -> 11.1 kg
    assert abs(np.asarray(p.sim_ode(x, 2.0, heavier)).ravel()[1]) < abs(base[1])


def _rk4_final(p, x0, pv, h, t_end, u_of_t):
    x, u, pp = ca.SX.sym("x", x0.size), ca.SX.sym("u"), ca.SX.sym("p", pv.size)
    f = lambda xx: p.sim_ode(xx, u, pp)  # noqa: E731
    k1 = f(x); k2 = f(x + h / 2 * k1); k3 = f(x + h / 2 * k2); k4 = f(x + h * k3)  # noqa: E702
    step = ca.Function("step", [x, u, pp], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    n = int(round(t_end / h))
    us = np.array([u_of_t(k * h) for k in range(n)])
    traj = step.mapaccum(n)(x0, us.reshape(1, -1), np.tile(pv.reshape(-1, 1), (1, n)))
    return np.asarray(traj)


@pytest.mark.parametrize("path", [RODLESS, DOUBLE])
def test_sim_ode_integrates_with_rk4_at_half_a_millisecond(path):
    # step response with the full load, gravity and friction, hitting the end stop: RK4 at
    # 0.5 ms agrees with RK4 at 0.05 ms (reference) and stays finite
    cfg = load_config(path)
    p = build_plant(cfg)
    x0 = p.sim_rest_state(cfg)
    pulse = lambda t: 1.0 if t < 0.25 else -1.0  # noqa: E731
    coarse = _rk4_final(p, x0, p.sim_nominal_parameters, 5e-4, 0.5, pulse)
    fine = _rk4_final(p, x0, p.sim_nominal_parameters, 5e-5, 0.5, pulse)[:, 9::10]
    assert np.all(np.isfinite(coarse))
    assert np.max(np.abs(coarse[0] - fine[0])) < 1e-3  # m
    assert np.max(np.abs(coarse[2:4] - fine[2:4])) < 0.01 * p.p_supply


def test_model_command_prints_the_summary():
    r = run_cli("model", RODLESS)
    assert r.returncode == 0, r.stderr
    for text in ("A1 = 0.000804248 m^2", "M = 8.85 kg", "valve fit", "f2 guard"):
        assert text in r.stdout


def test_model_command_json_matches_build_plant():
    r = run_cli("model", DOUBLE, "--json", "--set", "load.tip_mass_kg=1.0")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    p = build_plant(load_config(DOUBLE, ["load.tip_mass_kg=1.0"]))
    assert d["linearized_output"] == "force" and d["output_unit"] == "N"
    assert d["equivalent_mass_kg"] == pytest.approx(0.40 + (0.32 + 0.09) / 0.04)  # by hand: 10.65 kg
    assert d["f2_guard"] == pytest.approx(p.f2_guard)
    assert d["valve_fit"]["psi_ascending_kg_per_s_V"] == pytest.approx(p.valve_fit.psi.tolist())


def test_model_command_rejects_a_bad_value_in_one_line():
    r = run_cli("model", RODLESS, "--set", "valve.fit_voltage_span_V=9")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "valve.fit_voltage_span_V" in r.stderr and "must be <= 5 V" in r.stderr
    r = run_cli("model", RODLESS, "--set", "friction.smoothing_velocity_m_per_s=0")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "must be > 0" in r.stderr
