"""Step metrics of the linear closed-loop simulation and the paper's +/-15 deg pulse."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.synthesis import cascade, gpc
from pneucascade.synthesis.linear_sim import edge_metrics, pulse_response
from tests.conftest import CONFIGS


def test_metrics_of_a_first_order_response():
    # analytic: y = 1 - exp(-t/tau): rise 10-90 % = tau ln 9, 2 % settling = tau ln 50
    tau, dt = 0.05, 1e-5
    t = np.arange(0.0, 1.0, dt)
    y = 1.0 - np.exp(-t / tau)
    m = edge_metrics(t, y, 0, 0, len(t), 0.0, 1.0)
    assert m.rise_time_s == pytest.approx(tau * math.log(9.0), abs=2 * dt)
    assert m.settling_time_s == pytest.approx(tau * math.log(50.0), abs=2 * dt)
    assert m.overshoot_pct == 0.0
    assert m.steady_state_error == pytest.approx(math.exp(-1.0 / tau), abs=1e-12)


def test_overshoot_of_a_second_order_response():
    # analytic: underdamped unit step, overshoot = exp(-pi zeta / sqrt(1 - zeta^2)), here on a
    # downward step of -2 (metrics are normalised by the step)
    zeta, wn, dt = 0.4, 20.0, 1e-5
    t = np.arange(0.0, 2.0, dt)
    wd = wn * math.sqrt(1 - zeta**2)
    unit = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    m = edge_metrics(t, 1.0 - 2.0 * unit, 0, 0, len(t), 1.0, -1.0)
    assert m.overshoot_pct == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-4)


def test_paper_pulse_response():
    cfg = load_config(CONFIGS / "paper_published.toml")
    h = cfg.controller.hinf
    model = cascade.position_model(cfg, SimpleNamespace(num=np.array(h.published_num),
                                                        den=np.array(h.published_den), source=h.source))
    design = gpc.design_gpc(model, cfg.controller.gpc)
    res = pulse_response(design)
    assert [round(math.degrees(e.step)) for e in res.edges] == [15, -30]
    for e in res.edges:
        # measured on this deterministic linear model (both edges): rise 104.5 ms, settling 307.2 ms
        # (interpolated between samples; 105 ms and 310 ms on the 5 ms grid), overshoot 8.878 %,
        # steady-state error 6.5e-7 rad (the paper's experiment reports 45 ms and 240 ms; see
        # docs/paper-notes.md). Margins: one 5 ms sample for the times, 0.1 % of overshoot, 1e-5 rad
        # for the error.
        assert e.rise_time_s == pytest.approx(0.105, abs=0.0051)
        assert e.settling_time_s == pytest.approx(0.310, abs=0.0051)
        assert e.overshoot_pct == pytest.approx(8.878, abs=0.1)
        assert abs(e.steady_state_error) < 1e-5
    # the inner reference stays inside what a 7 bar supply can give (|p1 - p2| < 6 bar)
    assert res.peak_yref < 6e5
    assert "rise" in res.summary()
