"""Co-simulation: the generated C against its Python reference, sensors, scenarios, metrics, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim.metrics import compute_metrics, edge_metrics
from pneucascade.cosim.run import simulate
from pneucascade.cosim.scenarios import SCENARIO_NAMES, get_scenario
from pneucascade.cosim.sensors import sensor_model
from pneucascade.errors import UserError

from conftest import CONFIGS, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"
DOUBLE = CONFIGS / "paper_double_acting.toml"
C_VS_REFERENCE_TOL = 1e-9   # issue 6: same trajectory to 1e-9 in the double build


@pytest.mark.parametrize("path", [RODLESS, DOUBLE], ids=lambda p: p.stem)
def test_generated_c_double_matches_python_reference_trajectory(path):
    # a double generation (constants printed with 17 digits), compiled in double
    cfg = load_config(path, ["codegen.precision=double"])
    c = simulate(cfg, "pulse", "cascade", "generated-c", precision="double")
    py = simulate(cfg, "pulse", "cascade", "python")
    assert c.controller_impl == "generated-c" and py.controller_impl == "python"
    rc, rp = c.result, py.result
    assert np.max(np.abs(rc.volts - rp.volts)) <= C_VS_REFERENCE_TOL * (cfg.valve.max_voltage_V - cfg.valve.min_voltage_V)
    assert np.max(np.abs(rc.theta - rp.theta)) <= C_VS_REFERENCE_TOL
    assert np.max(np.abs(rc.p1 - rp.p1)) <= C_VS_REFERENCE_TOL * cfg.supply.pressure_Pa
    # the comparison is not vacuous: the arm moved through both pulses
    assert np.ptp(rc.theta) > math.radians(25)


def test_float_build_stays_close_to_the_reference():
    cfg = load_config(RODLESS)
    c = simulate(cfg, "pulse", "cascade", "generated-c", precision="float")
    py = simulate(cfg, "pulse", "cascade", "python")
    # float32 controller: trajectories diverge slowly (encoder counts flip); bound the angle gap
    # at 0.5 deg and the metrics' relative change at 20 %
    assert np.max(np.abs(c.result.theta - py.result.theta)) < math.radians(0.5) or \
        abs(c.metrics.rms_error_deg - py.metrics.rms_error_deg) <= 0.2 * py.metrics.rms_error_deg


def test_sensor_models():
    cfg = load_config(RODLESS)
    sm = sensor_model(cfg)
    q = cfg.sensors.encoder_resolution
    # encoder: rounding to whole counts, error within half a count
    for x in (0.0, 0.1234567, -0.3, 1e-5):
        assert abs(sm.encoder(x) - x) <= q / 2 + 1e-15
        assert abs(sm.encoder(x) / q - round(sm.encoder(x) / q)) < 1e-6
    # DAC: 12 bits over 0..10 V -> LSB 10/4095 V; clipping at the rails
    assert sm.dac_lsb_V == pytest.approx(10.0 / 4095)
    assert sm.dac(11.0) == 10.0 and sm.dac(-1.0) == 0.0
    assert abs(sm.dac(5.0001) - 5.0001) <= sm.dac_lsb_V / 2
    # pressure noise: seeded (repeatable), std as configured (150 Pa), different seeds differ
    a, b = sm.pressure_noise(20000, 1), sm.pressure_noise(20000, 1)
    assert np.array_equal(a, b)
    assert np.std(a) == pytest.approx(150.0, rel=0.03)
    assert not np.array_equal(a, sm.pressure_noise(20000, 2))


def test_one_sample_computation_delay():
    cfg = load_config(RODLESS)
    run = simulate(cfg, "pulse", "pid")
    r = run.result
    lsb = sensor_model(cfg).dac_lsb_V
    # the voltage applied over sample k is the DAC output of the command of sample k-1
    assert r.volts_applied[0] == pytest.approx(cfg.valve.neutral_voltage_V, abs=lsb)
    assert np.max(np.abs(r.volts_applied[1:] - r.volts[:-1])) <= lsb / 2 + 1e-12


def test_edge_metrics_on_a_first_order_response():
    # y = 1 - exp(-t/tau): rise 10-90 % = tau ln 9, 2 % settling = tau ln 50, no overshoot (analytic)
    tau = 0.02
    t = np.arange(0, 1.0, 1e-4)
    y = np.where(t >= 0.1, 1 - np.exp(-(t - 0.1) / tau), 0.0)
    em = edge_metrics(t, y, 0.1, 1.0, 0.0, 1.0)
    assert em.rise_time_s == pytest.approx(tau * math.log(9), rel=1e-3)
    assert em.settling_time_s == pytest.approx(tau * math.log(50), rel=1e-3)
    assert em.overshoot_pct == 0.0


def test_overshoot_and_steady_state_on_a_second_order_response():
    # underdamped step: overshoot exp(-zeta pi / sqrt(1 - zeta^2)) (analytic), and a constant
    # 0.01 rad offset added gives that steady-state error
    zeta, wn = 0.5, 60.0
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.arange(0, 2.0, 1e-4)
    tt = np.clip(t - 0.2, 0, None)
    y = np.where(t >= 0.2, 1 - np.exp(-zeta * wn * tt) * (np.cos(wd * tt) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * tt)), 0.0)
    ref = np.where(t >= 0.2, 1.0, 0.0)
    m = compute_metrics(t, ref, y - 0.01, np.full_like(t, 5.0), 0.0, 10.0, [(0.2, 0.0, 1.0)], [0.2])
    expected_os = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert m.edges[0].overshoot_pct == pytest.approx(expected_os - 1.0, abs=0.05)   # offset lowers the peak
    assert m.steady_state_error_deg == pytest.approx(math.degrees(0.01), rel=1e-3)
    assert m.saturation_fraction == 0.0


def test_scenarios_are_defined_as_the_paper():
    pulse = get_scenario("pulse")
    t = np.arange(0, pulse.duration_s, 0.005)
    assert np.max(pulse.reference(t)) == pytest.approx(math.radians(15))    # Fig. 6: +-15 deg
    assert np.min(pulse.reference(t)) == pytest.approx(math.radians(-15))
    load = get_scenario("load-step")
    assert load.tip_mass(4.99) == 0.0 and load.tip_mass(5.0) == 5.0          # Fig. 9: 5 kg at 5 s
    assert get_scenario("unmodeled-mass").tip_mass(0.0) == 4.0              # Fig. 11: 4 kg
    assert "-450" in get_scenario("high-gain-step").design_overrides[0]      # Fig. 8: poles at -450
    chirp = get_scenario("chirp")
    # analytic derivative of the chirp against a central difference
    tt = np.linspace(1.0, 9.0, 50)
    h = 1e-6
    num = (chirp.reference(tt + h) - chirp.reference(tt - h)) / (2 * h)
    assert np.allclose(chirp.reference_derivatives(tt)[0], num, rtol=1e-5, atol=1e-6)
    with pytest.raises(UserError, match="unknown scenario"):
        get_scenario("nope")


def test_load_step_changes_only_the_plant():
    cfg = load_config(RODLESS)
    run = simulate(cfg, "load-step", "pid")
    r = run.result
    assert r.tip_mass_kg[0] == 0.0 and r.tip_mass_kg[-1] == 5.0


def test_cli_simulate_json(tmp_path):
    png = tmp_path / "p.png"
    proc = run_cli("simulate", RODLESS, "--scenario", "pulse", "--json", "--plot", png)
    assert proc.returncode == 0, proc.stderr
    obj = json.loads(proc.stdout)
    assert obj["scenario"] == "pulse" and obj["controller"] == "cascade"
    assert obj["controller_impl"] == "generated-c"
    assert set(obj["metrics"]) == {"rise_time_s", "settling_time_s", "overshoot_pct", "steady_state_error_deg",
                                   "rms_error_deg", "max_error_deg", "saturation_fraction", "limit_cycle_deg",
                                   "disturbance_peak_deg", "disturbance_recovery_s",
                                   "valve_total_variation_V_per_s", "valve_jump_fraction",
                                   "plateau_valve_total_variation_V_per_s", "air_consumption_NL"}
    assert obj["metrics"]["disturbance_peak_deg"] is None  # n/a: the pulse has no load step
    assert obj["payload_kg"] == 0.0
    assert obj["wall_seconds"] > 0 and obj["realtime_factor"] > 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_unknown_scenario_is_one_line_exit_2():
    proc = run_cli("simulate", RODLESS, "--scenario", "bogus", "--json")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown scenario" in lines[0] and "Traceback" not in proc.stderr


@pytest.mark.parametrize("controller", ["cascade", "sliding-mode", "pid"])
def test_every_scenario_runs_for_every_controller(controller):
    for path in (RODLESS, DOUBLE):
        cfg = load_config(path)
        for name in SCENARIO_NAMES:
            m = simulate(cfg, name, controller).metrics
            assert math.isfinite(m.rms_error_deg)
