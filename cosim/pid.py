"""PID position baseline: volts from the load-coordinate error (Python, not generated).

``u = kp e + ki int(e) + kd (r' - v)`` [V rel. neutral], ``e = r - x`` in the load coordinate, with
``v`` the filtered-differentiator velocity (cutoff ``pid.derivative_cutoff_Hz``) and ``r'`` the
reference's known derivative (zero for set-point steps, so there is no derivative kick). The
command is saturated to the valve's voltage range; the integrator is frozen while the command
is saturated in the direction of the error (conditional-integration anti-windup).
"""

from __future__ import annotations

import math

import numpy as np

from pneucascade.config import Config

from .estimators import FilteredDifferentiator


class PidController:
    """The PID baseline in the loop (see the module docstring). References in the load coordinate."""

    name = "pid"
    impl = "python"

    def __init__(self, cfg: Config, reference: np.ndarray, reference_rate: np.ndarray) -> None:
        g = cfg.simulation.pid
        self.kp, self.ki, self.kd = g.kp_V_per_rad, g.ki_V_per_rad_s, g.kd_V_s_per_rad
        if cfg.arm.type == "linear":  # gains are per rad of the arm-equivalent angle theta = s / r
            r = cfg.arm.pulley_radius_m
            self.kp, self.ki, self.kd = self.kp / r, self.ki / r, self.kd / r
        self.ts = cfg.controller.inner_sample_time_s
        self.ref, self.ref_rate = reference, reference_rate
        self.neutral = cfg.valve.neutral_voltage_V
        self.u_lo = cfg.valve.min_voltage_V - self.neutral
        self.u_hi = cfg.valve.max_voltage_V - self.neutral
        self.vel = FilteredDifferentiator(self.ts, g.derivative_cutoff_Hz)
        self.integral = 0.0

    def reset(self, position: float) -> None:
        self.vel.reset(position)
        self.integral = 0.0

    def step(self, k: int, position: float, p1: float, p2: float) -> tuple[float, float]:
        v = self.vel.update(position)
        e = self.ref[k] - position
        u = self.kp * e + self.ki * self.integral + self.kd * (self.ref_rate[k] - v)
        sat = min(max(u, self.u_lo), self.u_hi)
        if sat == u or (u > self.u_hi and e < 0) or (u < self.u_lo and e > 0):
            self.integral += e * self.ts
        return self.neutral + sat, math.nan
