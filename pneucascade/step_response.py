"""Step-response metrics: the one definition of rise time, settling time and overshoot.

Both the linear closed-loop simulation of the synthesis (:mod:`pneucascade.synthesis.linear_sim`)
and the co-simulation (:mod:`pneucascade.cosim.metrics`) measure their steps here; each wraps the
result in its own record and units. The module is plain numpy and imports no stage, so either
stage may import it without reaching into the other.

Definitions, for the response ``y`` to a step from ``y_from`` to ``y_to`` at ``t_step`` [s],
normalised as ``z = (y - y_from) / (y_to - y_from)`` (0 before, 1 at the new value), over the
samples of one window:

* **rise time** [s]: the time between the first crossings of ``z = 0.1`` and ``z = 0.9``
  (10 % to 90 %), each linearly interpolated between the samples around it; ``inf`` if ``z``
  never reaches 0.9 in the window.
* **settling time** [s]: from ``t_step`` until ``|z - 1|`` last leaves the band ``BAND`` (2 %),
  linearly interpolated between the last sample outside the band and the next; 0 if no sample
  is outside (or the last one outside precedes ``t_step``); ``inf`` if the last sample of the
  window is outside.
* **overshoot** [%]: ``100 max(0, max z - 1)``; NaN for an empty window.
* **final error**: ``y_to - y`` at the window's last sample (unit of ``y``).

:func:`last_exit` is the band exit itself; the co-simulation's disturbance recovery time uses it
on ``|reference - output|``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BAND = 0.02   # settling band, fraction of the step


@dataclass(frozen=True)
class StepResponse:
    """Rise [s], settling [s] and overshoot [%] of one step, and the final error (unit of y)."""

    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float
    final_error: float


def first_crossing(t: np.ndarray, x: np.ndarray, level: float) -> float:
    """First time ``x`` reaches ``level`` from below, linearly interpolated; ``inf`` if never."""
    idx = np.nonzero(x >= level)[0]
    if idx.size == 0:
        return math.inf
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    x0, x1 = x[i - 1], x[i]
    return float(t[i - 1] + (level - x0) / (x1 - x0) * (t[i] - t[i - 1]))


def last_exit(t: np.ndarray, dev: np.ndarray, band: float) -> float | None:
    """The time [s] the deviation ``dev >= 0`` last leaves ``dev <= band``, linearly interpolated
    between the last sample outside and the next; ``None`` if no sample is outside, ``inf`` if
    the last sample is outside."""
    out = np.nonzero(dev > band)[0]
    if out.size == 0:
        return None
    i = int(out[-1])
    if i == dev.size - 1:
        return math.inf
    e0, e1 = dev[i], dev[i + 1]
    frac = (e0 - band) / (e0 - e1) if e0 != e1 else 0.0
    return float(t[i] + frac * (t[i + 1] - t[i]))


def step_response(t: np.ndarray, y: np.ndarray, t_step: float, y_from: float, y_to: float,
                  band: float = BAND) -> StepResponse:
    """The metrics (module docstring) of the window ``t``, ``y`` for a step at ``t_step`` [s].

    ``t`` [s] and ``y`` (any unit) are the window's samples; the window may start before
    ``t_step`` (a controller with preview moves before the edge).
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    z = (y - y_from) / (y_to - y_from)
    rise = first_crossing(t, z, 0.9)
    if math.isfinite(rise):
        rise -= first_crossing(t, z, 0.1)
    exit_t = last_exit(t, np.abs(z - 1.0), band)
    settle = 0.0 if exit_t is None else max(0.0, exit_t - t_step)
    overshoot = max(0.0, float(np.max(z) - 1.0)) * 100.0 if z.size else math.nan
    final = float(y_to - y[-1]) if y.size else math.nan
    return StepResponse(rise_time_s=float(rise), settling_time_s=float(settle), overshoot_pct=overshoot,
                        final_error=final)
