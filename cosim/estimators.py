"""Velocity from the encoder: a first-order filtered differentiator (baselines' estimator).

``v_k = a v_{k-1} + (1 - a) (x_k - x_{k-1}) / Ts`` with ``a = exp(-2 pi fc Ts)``: the backward
difference low-passed at ``fc`` [Hz] (the config's ``controller.velocity_cutoff_Hz``, the same
cutoff the generated cascade uses for its own estimator).
"""

from __future__ import annotations

import math


class FilteredDifferentiator:
    """Filtered backward difference; positions in any unit, velocities in that unit per s."""

    def __init__(self, sample_time_s: float, cutoff_Hz: float) -> None:
        self.ts = sample_time_s
        self.a = math.exp(-2.0 * math.pi * cutoff_Hz * sample_time_s)
        self.prev = 0.0
        self.v = 0.0

    def reset(self, position: float) -> None:
        """At rest at ``position``."""
        self.prev, self.v = position, 0.0

    def update(self, position: float) -> float:
        """The velocity estimate after the sample ``position``."""
        self.v = self.a * self.v + (1.0 - self.a) * (position - self.prev) / self.ts
        self.prev = position
        return self.v
