"""The baselines are pinned (issue 17): the cascade goals are relative to the tuned sliding mode,
so a weaker baseline would make them easier.

* Recorded figures: docs/cosim.md ("Baselines and their tuning", from benchmarks/tune_baselines.py)
  records the tuned chirp RMS; the runs must reproduce them within 5 %.
* Regression pins: the runs are deterministic (seeded sensor noise, fixed-step RK4); each pin is
  the measured value with a 1 % margin for floating-point differences between machines. Dropping
  the sliding mode's drift term moves its chirp RMS by +4.6 % (rodless) / +3.0 % (double-acting),
  measured by hand with f1 forced to 0, so the 5 % check alone would not notice it.
* The linearizing term itself: on the design model (eq. 5 and the polynomial valve, through
  ``PlantModel.design_ode``, not the controller's own f1, f2), the sliding mode's command must give
  exactly the output rate its surface asks for (the formula of cosim/sliding_mode.py's docstring).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim.run import plant_model, simulate

from conftest import CONFIGS

# docs/cosim.md, "Results (chirp RMS)": tuned by benchmarks/tune_baselines.py
RECORDED_CHIRP_RMS_DEG = {("paper_rodless", "sliding-mode"): 0.211, ("paper_double_acting", "sliding-mode"): 0.210,
                          ("paper_rodless", "pid"): 2.80, ("paper_double_acting", "pid"): 3.45}
RECORDED_RTOL = 0.05
# measured: .venv/bin/python -c "...simulate(load_config(C), 'chirp', B).metrics.rms_error_deg" (2026-12-15)
MEASURED_CHIRP_RMS_DEG = {("paper_rodless", "sliding-mode"): 0.21092, ("paper_double_acting", "sliding-mode"): 0.20960,
                          ("paper_rodless", "pid"): 2.79989, ("paper_double_acting", "pid"): 3.44621}
PIN_RTOL = 0.01


@lru_cache(maxsize=None)
def _run(config: str, scenario: str, controller: str):
    return simulate(load_config(CONFIGS / f"{config}.toml"), scenario, controller)


@pytest.mark.parametrize("key", sorted(RECORDED_CHIRP_RMS_DEG), ids=lambda k: f"{k[0]}-{k[1]}")
def test_baseline_reproduces_its_recorded_chirp_rms(key):
    run = _run(key[0], "chirp", key[1])
    assert run.controller_impl == "python" and run.result.engine == "python"
    rms = run.metrics.rms_error_deg
    assert rms == pytest.approx(RECORDED_CHIRP_RMS_DEG[key], rel=RECORDED_RTOL)
    assert rms == pytest.approx(MEASURED_CHIRP_RMS_DEG[key], rel=PIN_RTOL)


@pytest.mark.parametrize("config", ["paper_rodless", "paper_double_acting"])
def test_tuning_rules_hold_on_the_pulse(config):
    """The tuning's acceptance rules (docs/cosim.md): pulse steady-state error and limit cycle
    <= 1 deg, valve rail <= 10 % of the samples on the pulse and the chirp."""
    for controller in ("sliding-mode", "pid"):
        pulse, chirp = _run(config, "pulse", controller).metrics, _run(config, "chirp", controller).metrics
        assert pulse.steady_state_error_deg <= 1.0 and pulse.limit_cycle_deg <= 1.0
        assert pulse.saturation_fraction <= 0.10 and chirp.saturation_fraction <= 0.10


@pytest.mark.parametrize("config", ["paper_rodless", "paper_double_acting"])
def test_sliding_mode_command_linearizes_the_design_model(config):
    """First call after a reset, with a set-point reference (its derivatives are zero): the
    integral is still 0, the velocity estimate is the filtered difference of one move, and the
    surface (integral variant, docs of cosim/sliding_mode.py) asks for

        sigma = e'' + 3 lam e' + 3 lam^2 e,   jerk = -(3 lam e'' + 3 lam^2 e' + lam^3 e) - k sat(sigma/phi),
        y'_d = (M / a_y) jerk,

    with e'' = (A1 p1 - A2 p2) / M (eq. 5). The model's design ODE under the command must give
    dy/dt = y'_d: that holds only if the command cancels the drift f1."""
    from pneucascade.cosim.sliding_mode import SlidingModeController

    cfg = load_config(CONFIGS / f"{config}.toml")
    g = cfg.simulation.sliding_mode
    assert g.integral, "the shipped tuning uses the integral surface"
    plant = plant_model(cfg)
    r = cfg.arm.pulley_radius_m
    ts = cfg.controller.inner_sample_time_s
    lam, k, phi = g.bandwidth_rad_per_s, g.switching_gain_m_per_s3, g.boundary_layer_m_per_s2
    a_y = plant.A1 if plant.linearized_output == "pressure_difference" else 1.0
    checked = 0
    rng = np.random.default_rng(17)
    for _ in range(40):
        theta0, dtheta = rng.uniform(-0.3, 0.3), rng.uniform(-2e-4, 2e-4)     # rad; |ds| < 0.04 mm per ms
        p2 = rng.uniform(2e5, 5e5)
        p1 = (plant.A2 * p2 + rng.uniform(-20.0, 20.0)) / plant.A1            # nearly balanced: small e''
        theta_ref = theta0 + dtheta + rng.uniform(-2e-5, 2e-5)
        n = 3
        ctrl = SlidingModeController(cfg, plant, np.full(n, theta_ref), np.zeros((3, n)))
        ctrl.reset(theta0)
        volts, _ = ctrl.step(0, theta0 + dtheta, p1, p2)
        u = volts - cfg.valve.neutral_voltage_V
        if not (cfg.valve.min_voltage_V < volts < cfg.valve.max_voltage_V):
            continue   # saturated: the identity does not hold
        s = (theta0 + dtheta) * r
        a = np.exp(-2 * np.pi * cfg.controller.velocity_cutoff_Hz * ts)
        v = (1 - a) * dtheta * r / ts                          # cosim/estimators.py, after a reset
        e, de, dde = s - theta_ref * r, v, (plant.A1 * p1 - plant.A2 * p2) / plant.equivalent_mass_kg
        sigma = dde + 3 * lam * de + 3 * lam**2 * e
        jerk = -(3 * lam * dde + 3 * lam**2 * de + lam**3 * e) - k * float(np.clip(sigma / phi, -1, 1))
        ydot_wanted = plant.equivalent_mass_kg / a_y * jerk
        xdot = np.asarray(plant.design_ode([s, v, p1, p2], u)).ravel()
        if plant.linearized_output == "pressure_difference":
            ydot = xdot[2] - xdot[3]
        else:
            ydot = plant.A1 * xdot[2] - plant.A2 * xdot[3]
        f1 = float(plant.drift(s, v, p1, p2))
        tol = 1e-6 * max(abs(ydot_wanted), 1.0)
        assert ydot == pytest.approx(ydot_wanted, rel=0, abs=tol), (theta0, dtheta, p1, p2)
        if abs(f1) > 100 * tol:   # a command without the drift term would miss by |f1|
            checked += 1
    assert checked >= 10, f"only {checked} unsaturated states where f1 matters"


@pytest.mark.parametrize("config", ["paper_rodless"])
def test_sliding_mode_survives_a_sensor_dropout(config):
    """A 50 ms encoder dropout mid-plateau (1.2 s of pulse): the baseline commands neutral while
    the position reads NaN, never a non-finite voltage, and afterwards returns to its fault-free
    twin's behaviour. Before the guard, one NaN poisoned its velocity filter for good and every
    later command was NaN."""
    cfg = load_config(CONFIGS / f"{config}.toml")
    twin = simulate(cfg, "pulse", controller="sliding-mode", duration_s=2.0)
    run = simulate(cfg, "pulse", controller="sliding-mode", duration_s=2.0,
                   faults=("encoder-dropout@1.2+0.05",))
    res, twin_res = run.result, twin.result
    v = res.volts
    assert np.all(np.isfinite(v))
    t = res.t
    gap = (t >= 1.2 + 1e-9) & (t < 1.25 - 1e-9)
    assert gap.sum() >= 45 and np.allclose(v[gap], cfg.valve.neutral_voltage_V)
    # back with the twin within 0.3 s of the gap's end: same plateau, within 0.1 deg
    late = (t > 1.55) & (t < 1.95)
    err = np.abs(res.theta[late] - twin_res.theta[late])
    assert np.degrees(err.max()) < 0.1
