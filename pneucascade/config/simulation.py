"""Config tables that change only the co-simulation, never the controller design: ``[plant]``
(deviations of the simulated plant) and ``[simulation]`` (with the baselines' gains
``[simulation.sliding_mode]`` and ``[simulation.pid]``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pneucascade.schema import at_least, between, nonnegative, positive, spec


@dataclass(frozen=True)
class Plant:
    """Deviations of the simulated plant from the design (robustness tests); design ignores them."""

    added_tip_mass_kg: float = field(default=0.0, metadata=nonnegative("kg"))
    supply_pressure_offset_Pa: float = field(default=0.0, metadata=spec("Pa"))
    friction_scale: float = field(default=1.0, metadata=nonnegative())
    valve_flow_scale: float = field(default=1.0, metadata=positive())
    dead_volume_scale: float = field(default=1.0, metadata=positive())
    pressure_noise_scale: float = field(default=1.0, metadata=nonnegative())
    # --- issue 13 (identification) keys: begin ---
    blocked_position_m: float | None = field(default=None, metadata=spec(
        "m", doc="piston clamped at this s (from mid-stroke) in simulate --open-loop: the valve experiment"))
    # --- issue 13 (identification) keys: end ---


@dataclass(frozen=True)
class SlidingMode:
    """Sliding-mode position baseline (cosim only), in the cylinder coordinate s [m].

    Surface ``sigma = e'' + 2 lam e' + lam^2 e`` (``integral = false``) or
    ``sigma = e'' + 3 lam e' + 3 lam^2 e + lam^3 int(e)`` (``integral = true``), e = s - s_ref;
    the law imposes ``sigma' = -k sat(sigma / phi)`` through the model's linearizing law.
    """

    bandwidth_rad_per_s: float = field(default=30.0, metadata=positive("rad/s", doc="lam, the surface's pole"))
    switching_gain_m_per_s3: float = field(default=5.0, metadata=nonnegative("m/s^3", doc="k"))
    boundary_layer_m_per_s2: float = field(default=1.0, metadata=positive("m/s^2", doc="phi"))
    integral: bool = False


@dataclass(frozen=True)
class Pid:
    """PID position baseline (cosim only): volts rel. neutral from the load-coordinate error."""

    kp_V_per_rad: float = field(default=20.0, metadata=nonnegative("V/rad"))
    ki_V_per_rad_s: float = field(default=0.0, metadata=nonnegative("V/(rad s)"))
    kd_V_s_per_rad: float = field(default=0.5, metadata=nonnegative("V s/rad"))
    derivative_cutoff_Hz: float = field(default=30.0, metadata=positive("Hz"))


@dataclass(frozen=True)
class Simulation:
    """Co-simulation settings and the baselines' gains; never part of the controller design."""

    plant_substeps: int = field(default=20, metadata=between(1, 1000, doc="fixed-step RK4 steps per outer controller sample (sample_time_s)"))
    seed: int = field(default=0, metadata=at_least(0, doc="seed of the sensor-noise generator"))
    sliding_mode: SlidingMode = field(default_factory=SlidingMode)
    pid: Pid = field(default_factory=Pid)
