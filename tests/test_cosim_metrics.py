"""Issue 10's valve and air metrics (cosim/metrics.py) on synthetic signals with known answers,
and the testbed's supply-air meter (model/cylinder.py) against an independent integration."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim.loop import balanced_rest_state
from pneucascade.cosim.metrics import (WINDOW_S, air_normal_litres, compute_metrics, valve_jump_fraction,
                                       valve_total_variation)
from pneucascade.cosim.plant import CompiledPlant
from pneucascade.cosim.run import plant_model, simulate
from pneucascade.model import valve

from conftest import CONFIGS

TS = 1e-3


def _metrics(volts, t, edges=(), starts=(), **kw):
    ref = np.zeros_like(t)
    return compute_metrics(t, ref, ref, volts, 0.0, 10.0, list(edges), list(starts), **kw)


def test_total_variation_of_a_ramp_is_its_slope():
    # analytic: v = 2 + a t has |dv| = a Ts per sample pair, so sum / ((n - 1) Ts) = a
    t = np.arange(2000) * TS
    a = 3.0
    m = _metrics(2.0 + a * t, t)
    assert m.valve_total_variation_V_per_s == pytest.approx(a, rel=1e-12)
    assert m.valve_jump_fraction == 0.0          # 3 mV per sample, no jump
    assert valve_total_variation(2.0 - a * t, TS) == pytest.approx(a, rel=1e-12)   # direction-free


def test_total_variation_and_jumps_of_a_square_wave():
    # analytic: a square wave 5 +- A V at f Hz toggles 2 f times a second by 2 A: TV = 4 A f;
    # every toggle is a jump when 2 A > 1 V. 1 s at 1 kHz, f = 10 Hz: toggles at every 50th sample
    n, f, amp = 1001, 10.0, 1.5
    k = np.arange(n)
    v = 5.0 + amp * np.where((k // 50) % 2 == 0, 1.0, -1.0)
    toggles = int(np.count_nonzero(np.diff(v)))
    assert toggles == 20                          # 2 f toggles over the 1 s the 1000 pairs span
    t = k * TS
    m = _metrics(v, t)
    assert m.valve_total_variation_V_per_s == pytest.approx(4 * amp * f, rel=1e-12)
    assert m.valve_jump_fraction == pytest.approx(toggles / (n - 1), rel=1e-12)
    # a small square wave (2 A = 0.8 V < 1 V) has the same formula but no jumps
    small = 5.0 + 0.4 * np.where((k // 50) % 2 == 0, 1.0, -1.0)
    assert _metrics(small, t).valve_total_variation_V_per_s == pytest.approx(4 * 0.4 * f, rel=1e-12)
    assert _metrics(small, t).valve_jump_fraction == 0.0


def test_jump_threshold_is_strictly_more_than_one_volt():
    # by hand: steps of 1.0 (not a jump), 1.5, -2.0 (jumps), 0.2 over 4 pairs
    v = np.array([5.0, 6.0, 7.5, 5.5, 5.7])
    assert valve_jump_fraction(v) == pytest.approx(2 / 4)
    assert valve_total_variation(v, TS) == pytest.approx((1.0 + 1.5 + 2.0 + 0.2) / (4 * TS))


def test_plateau_total_variation_uses_the_steady_state_windows():
    # two plateaus starting at 0.5 s and 2.0 s of a 3.5 s run: windows [1.5, 2.0) and [3.0, 3.5)
    # (the last WINDOW_S of each). The command chatters outside them (10 V jumps), is a ramp of
    # 4 V/s in the first window and of 1 V/s in the second: per-window TV 4 and 1 V/s (analytic,
    # as for the ramp), aggregate (4 * 0.499 + 1 * 0.499) / (2 * 0.499) = 2.5 V/s
    t = np.arange(3500) * TS
    k = np.arange(t.size)
    v = np.where(k % 2 == 0, 0.0, 10.0)
    w1 = (t >= 1.5 - 1e-12) & (t < 2.0 - 1e-12)
    w2 = (t >= 3.0 - 1e-12)
    v = np.where(w1, 2.0 + 4.0 * (t - 1.5), v)
    v = np.where(w2, 6.0 + 1.0 * (t - 3.0), v)
    assert np.count_nonzero(w1) == np.count_nonzero(w2) == round(WINDOW_S / TS)
    m = _metrics(v, t, edges=[(0.5, 0.0, 1.0), (2.0, 1.0, 0.0)], starts=[0.5, 2.0])
    assert m.plateau_valve_tv_V_per_s == pytest.approx((4.0, 1.0), rel=1e-9)
    assert m.plateau_valve_total_variation_V_per_s == pytest.approx(2.5, rel=1e-9)
    assert m.valve_total_variation_V_per_s > 1000.0     # the chatter outside counts in the full TV
    # no plateau (a chirp without its end), no plateau TV
    assert _metrics(v, t).plateau_valve_total_variation_V_per_s is None


def test_normal_litres():
    # ISO 8778 ANR: rho0 = 1.185 kg/m^3, so 1.185 g of air is 1 NL
    assert air_normal_litres(1.185e-3, 1.185) == pytest.approx(1.0, rel=1e-15)
    m = _metrics(np.full(10, 5.0), np.arange(10) * TS, air_consumption_NL=2.5)
    assert m.air_consumption_NL == 2.5 and m.to_json()["air_consumption_NL"] == 2.5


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
