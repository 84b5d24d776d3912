"""Chamber volumes and the polytropic pressure dynamics of paper eq. (3).

Position ``s`` [m] is zero at mid-stroke and positive when chamber 1 grows (docs/architecture.md):
``V1(s) = V1_0 + A1 s`` and ``V2(s) = V2_0 - A2 s`` with ``Vi_0 = dead_volume_i + Ai stroke / 2``.
Every function accepts floats or CasADi expressions.
"""

from __future__ import annotations

from pneucascade.config import Config


def piston_areas(cfg: Config) -> tuple[float, float]:
    """``(A1, A2)`` [m^2]: full bore (cap side) and annulus (rod side; equal for a rodless cylinder)."""
    return cfg.cylinder.area_1_m2, cfg.cylinder.area_2_m2


def mid_stroke_volumes(cfg: Config, dead_volume_scale=1.0) -> tuple:
    """``(V1_0, V2_0)`` [m^3]: chamber volumes at ``s = 0``, dead volumes (scaled) included."""
    c = cfg.cylinder
    a1, a2 = piston_areas(cfg)
    half = 0.5 * c.stroke_m
    return dead_volume_scale * c.dead_volume_1_m3 + a1 * half, dead_volume_scale * c.dead_volume_2_m3 + a2 * half


def chamber_volumes(s, a1: float, a2: float, v10, v20) -> tuple:
    """``(V1, V2)`` [m^3] at position ``s`` [m]: ``V1 = V1_0 + A1 s``, ``V2 = V2_0 - A2 s``."""
    return v10 + a1 * s, v20 - a2 * s


def pressure_rate(p, volume, volume_rate, mass_flow, *, polytropic_index: float,
                  gas_constant: float, temperature_K: float):
    """Eq. (3): ``dp/dt = gamma / V (r T q_m - p dV/dt)`` [Pa/s].

    ``p`` [Pa abs], ``volume`` [m^3], ``volume_rate`` dV/dt [m^3/s], ``mass_flow`` q_m [kg/s]
    into the chamber, ``gas_constant`` r [J/(kg K)], supply-air temperature T [K].
    """
    return polytropic_index / volume * (gas_constant * temperature_K * mass_flow - p * volume_rate)
