"""Sliding-mode position baseline (Brun / Smaoui family), with the model's linearizing term.

Works in the cylinder coordinate ``s`` [m] with the error ``e = s - s_ref``. Surface:

* ``sigma = e'' + 2 lam e' + lam^2 e`` (``integral = false``), or
* ``sigma = e'' + 3 lam e' + 3 lam^2 e + lam^3 int(e)`` (``integral = true``),

so that ``sigma = 0`` is a stable double (triple) pole at ``-lam``. The law imposes
``sigma' = -k sat(sigma / phi)`` (boundary layer ``phi``): with the design model, eq. (5),
``s''' = a_y y' / M`` where ``y`` is the linearized output (``a_y = A`` for ``p1 - p2``, 1 for the
force), so the wanted output rate is

``y'_d = (M / a_y) (s_ref''' - 2 lam e'' - lam^2 e' - k sat(sigma / phi))``

(resp. ``3 lam e'' + 3 lam^2 e' + lam^3 e``) and the valve command is the model's linearizing law
``u = (y'_d - f1) / f2`` with f1, f2 from model/ and the same singularity guard as the generated
code, one-sided: ``f2 >= f2_guard``. The velocity comes from the filtered differentiator (the config's
velocity cutoff), the acceleration from the measured pressures through eq. (5); the reference
derivatives are the scenario's analytic ones (zero for set-point steps). The command is saturated
to the valve's range, and the integral is frozen while saturated.

A sample with a non-finite position or pressure (a sensor dropout, ``--fault``) commands the
valve's neutral and leaves every state as it was; the first good sample after it restarts the
velocity difference from that sample, so the motion during the gap is not read as one step. This
mirrors the generated C's BAD_INPUT response (docs/firmware.md), so the fault page compares like
with like; before, one NaN poisoned the filter and the baseline's command stayed NaN.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from pneucascade.config import Config

from .estimators import FilteredDifferentiator


class SlidingModeController:
    """The sliding-mode baseline in the loop. References in the load coordinate."""

    name = "sliding-mode"
    impl = "python"

    def __init__(self, cfg: Config, plant, reference: np.ndarray, reference_derivatives: np.ndarray) -> None:
        g = cfg.simulation.sliding_mode
        self.lam, self.k, self.phi, self.use_int = (g.bandwidth_rad_per_s, g.switching_gain_m_per_s3,
                                                     g.boundary_layer_m_per_s2, g.integral)
        self.ts = cfg.controller.inner_sample_time_s
        self.to_s = cfg.arm.pulley_radius_m if cfg.arm.type == "rotary" else 1.0   # m per load unit
        self.ref = reference * self.to_s
        self.dref = reference_derivatives * self.to_s
        self.a1, self.a2 = plant.A1, plant.A2
        self.mass = plant.equivalent_mass_kg
        self.a_y = plant.A1 if plant.linearized_output == "pressure_difference" else 1.0
        self.c2 = 1.0 if plant.linearized_output == "pressure_difference" else plant.A2
        self.c1 = 1.0 if plant.linearized_output == "pressure_difference" else plant.A1
        self.guard = plant.f2_guard
        sym = [ca.SX.sym(n) for n in ("s", "sdot", "p1", "p2")]
        self.terms = ca.Function("f1f2", sym, [plant.drift(*sym), plant.gain(sym[0], sym[2], sym[3])])
        self.neutral = cfg.valve.neutral_voltage_V
        self.u_lo = cfg.valve.min_voltage_V - self.neutral
        self.u_hi = cfg.valve.max_voltage_V - self.neutral
        self.vel = FilteredDifferentiator(self.ts, cfg.controller.velocity_cutoff_Hz)
        self.integral = 0.0
        self.resync = False

    def reset(self, position: float) -> None:
        self.vel.reset(position * self.to_s)
        self.integral = 0.0
        self.resync = False

    def step(self, k: int, position: float, p1: float, p2: float) -> tuple[float, float]:
        if not (math.isfinite(position) and math.isfinite(p1) and math.isfinite(p2)):
            self.resync = True
            return self.neutral, math.nan
        s = position * self.to_s
        if self.resync:               # first good sample after a dropout: no stale difference
            self.vel.prev, self.resync = s, False
        v = self.vel.update(s)
        acc = (self.a1 * p1 - self.a2 * p2) / self.mass            # eq. (5)
        e = s - self.ref[k]
        de = v - self.dref[0, k]
        dde = acc - self.dref[1, k]
        lam = self.lam
        if self.use_int:
            sigma = dde + 3 * lam * de + 3 * lam**2 * e + lam**3 * self.integral
            tail = 3 * lam * dde + 3 * lam**2 * de + lam**3 * e
        else:
            sigma = dde + 2 * lam * de + lam**2 * e
            tail = 2 * lam * dde + lam**2 * de
        sat = max(-1.0, min(1.0, sigma / self.phi))
        jerk = self.dref[2, k] - tail - self.k * sat
        ydot = self.mass / self.a_y * jerk
        f1, f2 = self.terms(s, v, p1, p2)
        f1, f2 = float(f1), float(f2)
        if not f2 >= self.guard:   # one-sided, as the generated code: f2 > 0 in the model, and a
            f2 = self.guard        # negative f2 (fitted psi beyond its range) must not invert u
        u = (ydot - f1) / f2
        cmd = min(max(u, self.u_lo), self.u_hi)
        if cmd == u:
            self.integral += e * self.ts
        return self.neutral + cmd, math.nan
