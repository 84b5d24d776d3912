"""pneucascade/step_response.py: the one definition of rise, settling and overshoot (issue 12, item 1).

The definitions are in that module's docstring; both synthesis/linear_sim.py (tests/test_gpc_linear_sim.py)
and cosim/metrics.py (tests/test_metrics.py, tests/test_cosim_loop.py) measure their steps with it.
Every expected value here is analytic (formula beside it).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneucascade.step_response import BAND, first_crossing, last_exit, step_response


def test_first_order_step():
    # analytic: y = 1 - exp(-(t - t0)/tau) from t0: rise 10-90 % = tau ln 9, 2 % settling = tau ln(1/0.02)
    tau, t0, dt = 0.03, 0.2, 1e-3
    t = np.arange(0.0, 1.0, dt)
    y = np.where(t >= t0, 1.0 - np.exp(-(t - t0) / tau), 0.0)
    r = step_response(t[t >= t0], y[t >= t0], t0, 0.0, 1.0)
    # linear interpolation of an exponential between 1 ms samples: error below dt^2/tau
    assert r.rise_time_s == pytest.approx(tau * math.log(9.0), abs=dt**2 / tau)
    assert r.settling_time_s == pytest.approx(tau * math.log(1.0 / BAND), abs=dt**2 / tau)
    assert r.overshoot_pct == 0.0
    assert r.final_error == pytest.approx(math.exp(-(t[-1] - t0) / tau), abs=1e-15)


def test_downward_underdamped_step():
    # analytic: unit step of a second-order system, overshoot exp(-pi zeta / sqrt(1 - zeta^2)), here
    # as a step from +1 to -1 (the metrics are normalised by the step)
    zeta, wn = 0.3, 40.0
    t = np.arange(0.0, 2.0, 1e-5)
    wd = wn * math.sqrt(1 - zeta**2)
    unit = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    r = step_response(t, 1.0 - 2.0 * unit, 0.0, 1.0, -1.0)
    assert r.overshoot_pct == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-6)


def test_ramp_is_interpolated_between_samples():
    # analytic: a ramp 0 -> 1 over 0.1 s then flat, sampled every 7 ms (the crossings fall between
    # samples): 10 % at 0.01 s, 90 % at 0.09 s; it last leaves the 2 % band at 0.098 s
    t = np.arange(0.0, 1.0, 7e-3)
    y = np.clip(t / 0.1, 0.0, 1.0)
    r = step_response(t, y, 0.0, 0.0, 1.0)
    assert r.rise_time_s == pytest.approx(0.08, abs=1e-12)
    assert r.settling_time_s == pytest.approx(0.098, abs=1e-12)


def test_never_rising_or_settling_is_inf_not_nan():
    t = np.linspace(0.0, 1.0, 101)
    flat = step_response(t, np.zeros_like(t), 0.0, 0.0, 1.0)    # never reaches 10 % or 90 %
    assert flat.rise_time_s == math.inf and flat.settling_time_s == math.inf
    half = step_response(t, np.minimum(t, 0.5), 0.0, 0.0, 1.0)  # reaches 50 % only
    assert half.rise_time_s == math.inf and half.settling_time_s == math.inf


def test_a_window_that_starts_before_the_step():
    # a previewing controller moves before the edge: the window starts there; a response that is
    # inside the band before the step has settled at the step (0, not a negative time)
    t = np.linspace(-0.1, 0.5, 601)
    y = np.where(t < -0.05, 0.0, 1.0)
    r = step_response(t, y, 0.0, 0.0, 1.0)
    assert r.settling_time_s == 0.0
    assert r.rise_time_s == pytest.approx(0.0008, abs=1e-12)  # 0.1 and 0.9 interpolated in one 1 ms sample


def test_crossing_and_exit_helpers():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert first_crossing(t, np.array([0.0, 0.2, 0.6, 1.0]), 0.4) == pytest.approx(1.5)
    assert first_crossing(t, np.array([0.5, 0.6, 0.7, 0.8]), 0.4) == 0.0
    assert first_crossing(t, np.zeros(4), 0.4) == math.inf
    assert last_exit(t, np.array([1.0, 0.5, 0.1, 0.0]), 0.3) == pytest.approx(1.5)
    assert last_exit(t, np.array([0.1, 0.0, 0.0, 0.0]), 0.3) is None
    assert last_exit(t, np.array([0.0, 0.0, 0.0, 0.5]), 0.3) == math.inf
