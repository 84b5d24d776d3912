"""The compiled closed loop (cosim/cloop.py, cosim/csrc/loop.c) against the Python loop of
cosim/loop.py: same trajectories, same errors, and which commands use it.

Reference for every comparison: the Python loop (``engine="python"``), which drives the same
generated C through ctypes one sample at a time. Both loops do the same double operations in
the same order, so the trajectories must be bit-identical (np.array_equal, not a tolerance).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim import robustness as rb
from pneucascade.cosim.run import simulate
from pneucascade.cosim.scenarios import get_scenario

from conftest import CONFIGS

RODLESS = CONFIGS / "paper_rodless.toml"
DOUBLE = CONFIGS / "paper_double_acting.toml"
COLUMNS = ("theta", "theta_measured", "p1", "p2", "y", "y_ref", "volts", "volts_applied", "tip_mass_kg",
           "p1_measured", "p2_measured", "status")


def assert_same_trajectories(a, b) -> None:
    for name in COLUMNS:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert np.array_equal(a.t, b.t) and np.array_equal(a.reference, b.reference)
    assert a.supply_air_kg == b.supply_air_kg and a.supply_air_kg > 0   # the testbed's air meter


@pytest.mark.parametrize("path", [RODLESS, DOUBLE], ids=lambda p: p.stem)
def test_compiled_loop_equals_python_loop_on_the_shipped_configs(path):
    cfg = load_config(path)   # shipped: float build, inner loop at 1 kHz, GPC every 5th call
    c = simulate(cfg, "pulse", "cascade", "generated-c", engine="auto")
    py = simulate(cfg, "pulse", "cascade", "generated-c", engine="python")
    assert c.result.engine == "c" and py.result.engine == "python"
    assert_same_trajectories(c.result, py.result)
    assert c.metrics == py.metrics
    # not vacuous: the arm went through both pulses and the valve was driven
    assert np.ptp(c.result.theta) > math.radians(25)
    assert np.ptp(c.result.volts) > 1.0


def test_compiled_loop_double_build_with_a_time_varying_plant():
    # the double layout of NAME_in_t / NAME_out_t (8-byte reals), and per-sample plant
    # parameters (5 kg added at the tip at 5 s) and a perturbed testbed
    cfg = load_config(RODLESS, ["codegen.precision=double", "plant.friction_scale=1.5"])
    c = simulate(cfg, "load-step", "cascade", "generated-c", precision="double", engine="c")
    py = simulate(cfg, "load-step", "cascade", "generated-c", precision="double", engine="python")
    assert_same_trajectories(c.result, py.result)
    assert c.result.tip_mass_kg[0] == 0.0 and c.result.tip_mass_kg[-1] == 5.0


def test_a_blown_up_plant_fails_at_the_same_sample_in_both_loops():
    from pneucascade.cosim.loop import run_loop
    from pneucascade.cosim.run import compiled_plant, make_controller, plant_model
    from pneucascade.cosim.sensors import sensor_model

    cfg = load_config(RODLESS)
    # a NaN tip mass from 1.2 s on makes the state non-finite in the first RK4 substep there
    sc = dataclasses.replace(get_scenario("pulse"), tip_mass_events=((1.2, math.nan),))
    model, plant = plant_model(cfg), compiled_plant(cfg)
    n = int(round(sc.duration_s / cfg.controller.inner_sample_time_s))
    messages = []
    for engine in ("c", "python"):
        ctrl = make_controller(cfg, cfg, sc, "cascade", "generated-c", n)
        x0 = model.sim_rest_state(cfg, 0.0, model.sim_nominal_parameters)
        with pytest.raises(FloatingPointError) as err:
            run_loop(cfg, plant, model.sim_ode, x0, model.sim_nominal_parameters, sc, ctrl, sensor_model(cfg),
                     cfg.simulation.seed, model.linearized_output, engine)
        messages.append(str(err.value))
    assert messages[0] == messages[1] and "t = 1.2000 s" in messages[0]


def test_which_loop_runs():
    cfg = load_config(RODLESS)
    assert simulate(cfg, "pulse", "pid").result.engine == "python"            # baselines: Python only
    assert simulate(cfg, "pulse", "cascade", "python").result.engine == "python"
    with pytest.raises(ValueError, match="no compiled loop"):
        simulate(cfg, "pulse", "cascade", "python", engine="c")


def test_robustness_samples_use_the_compiled_loop():
    cfg = load_config(RODLESS)
    ctx = rb.prepare(cfg)
    assert ctx.controller.c_target() is not None   # so run_loop's "auto" picks the C loop
    s = rb.Sample(index=0, tip_mass_kg=2.0, supply_offset_Pa=0.0, friction_scale=1.0, valve_flow_scale=1.0,
                  dead_volume_scale=1.0, noise_scale=1.0, noise_seed=cfg.simulation.seed)
    got = rb.run_sample(ctx, s)
    # the same sample through the Python loop (independent path, same controller instance)
    from pneucascade.cosim.loop import run_loop
    from pneucascade.cosim.metrics import compute_metrics

    p = rb.parameter_vector(ctx, s)
    res = run_loop(ctx.cfg, ctx.plant, ctx.model.sim_ode, ctx.model.sim_rest_state(ctx.cfg, 0.0, p), p, ctx.scenario,
                   ctx.controller, ctx.sensors, s.noise_seed, ctx.model.linearized_output, "python")
    m = compute_metrics(res.t, res.reference, res.theta, res.volts, cfg.valve.min_voltage_V, cfg.valve.max_voltage_V,
                        ctx.scenario.edges(), ctx.scenario.plateau_starts(), preview_s=ctx.preview_s)
    assert got.error is None and got.rms_error_deg == m.rms_error_deg
    assert got.precision_deg == rb.precision_deg(res.t, res.reference, res.theta, ctx.scenario.plateau_starts(),
                                                 ctx.preview_s)
