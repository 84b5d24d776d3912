"""Load-step recovery and the never / n/a wording (issue 11, items 8 and 14).

References: hand-made signals whose answers follow from their definition (a first-order
recovery e(t) = E exp(-(t - td)/tau) leaves a band B at td + tau ln(E/B)).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pneucascade.cosim.metrics import NEVER, compute_metrics, format_metric

DEG = math.pi / 180.0


def _load_step_run(tau: float = 0.05, peak_deg: float = 1.0, recover: bool = True):
    """A 15 deg step at 0.5 s reached exactly, then a load at 5 s that pushes the angle down by
    ``peak_deg`` and decays with ``tau`` (or stays, if not ``recover``)."""
    dt = 1e-3
    t = np.arange(0.0, 8.0, dt)
    ref = np.where(t >= 0.5, 15 * DEG, 0.0)
    tau_step = 0.02
    y = np.where(t >= 0.5, 15 * DEG * (1 - np.exp(-(t - 0.5) / tau_step)), 0.0)
    dev = peak_deg * DEG * (np.exp(-(t - 5.0) / tau) if recover else 1.0)
    y = y - np.where(t >= 5.0, dev, 0.0)
    volts = np.full_like(t, 5.0)
    return t, ref, y, volts


def test_recovery_and_peak_deviation_follow_the_definition():
    t, ref, y, v = _load_step_run(tau=0.05, peak_deg=1.0)
    m = compute_metrics(t, ref, y, v, 0.0, 10.0, [(0.5, 0.0, 15 * DEG)], [0.5], disturbance_times=[5.0])
    band_deg = 0.02 * 15.0
    assert m.disturbance_peak_deg == pytest.approx(1.0, rel=1e-6)
    assert m.disturbance_recovery_s == pytest.approx(0.05 * math.log(1.0 / band_deg), abs=2e-3)
    # the edge is measured only up to the load: it settled (tau_step ln 50), not "through" the load
    assert m.settling_time_s == pytest.approx(0.02 * math.log(50.0), abs=2e-3)


def test_without_the_disturbance_the_load_would_spoil_settling():
    """The bug the issue reports: measured through the load step, settling is about 4.5 s."""
    t, ref, y, v = _load_step_run(tau=0.05, peak_deg=1.0)
    m = compute_metrics(t, ref, y, v, 0.0, 10.0, [(0.5, 0.0, 15 * DEG)], [0.5])
    assert m.settling_time_s > 4.5 and m.disturbance_peak_deg is None


def test_never_recovered_is_never_and_json_tells_never_from_na():
    t, ref, y, v = _load_step_run(recover=False)
    m = compute_metrics(t, ref, y, v, 0.0, 10.0, [(0.5, 0.0, 15 * DEG)], [0.5], disturbance_times=[5.0])
    assert math.isinf(m.disturbance_recovery_s)
    assert format_metric(m.disturbance_recovery_s, ".3f") == "never" == NEVER
    assert format_metric(None, ".3f") == "n/a" and format_metric(0.25, ".3f") == "0.250"
    d = json.loads(json.dumps(m.to_json(), allow_nan=False))
    assert d["disturbance_recovery_s"] == "never"
    # a run without edges: the step metrics are n/a, null in JSON
    flat = compute_metrics(t, ref * 0, y * 0, v, 0.0, 10.0, [], [0.0])
    assert flat.to_json()["settling_time_s"] is None and flat.to_json()["disturbance_peak_deg"] is None
