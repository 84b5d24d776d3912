"""The mechanical load seen by the cylinder: eq. (5) for design, the full testbed for simulation.

Forces are along the cylinder axis, positive in the direction of ``s`` [m]. A rotary arm turns
through a pulley of radius r, ``theta = s / r`` [rad]; a torque ``tau`` [N m] on the arm is the
force ``tau / r`` at the cylinder, and an inertia ``J`` [kg m^2] is the mass ``J / r^2``.
"""

from __future__ import annotations

import math

import casadi as ca

from pneucascade.config import G_ACCEL, Config


def load_mass_kg(cfg: Config, tip_mass_kg):
    """Mass [kg] at the cylinder of the moving parts with ``tip_mass_kg`` at the arm tip.

    Rotary arm: ``m_moving + (J_arm + m_tip L^2) / r^2`` (tip mass as a point at
    ``arm.tip_distance_m``). Linear axis: ``m_moving + m_arm + m_tip``, all translating with ``s``.
    """
    c, a = cfg.cylinder, cfg.arm
    if a.type == "rotary":
        return c.moving_mass_kg + (a.inertia_kg_m2 + tip_mass_kg * a.tip_distance_m**2) / a.pulley_radius_m**2
    return c.moving_mass_kg + a.mass_kg + tip_mass_kg


def design_equivalent_mass_kg(cfg: Config) -> float:
    """The constant M of eq. (5) [kg], at the cylinder, with the design tip load ``load.tip_mass_kg``.

    Convention (see :func:`load_mass_kg`): rotary arm ``m_moving + (J_arm + m_tip L^2) / r^2``;
    gravity, friction and the ``[plant]`` deviations are not included.
    """
    return load_mass_kg(cfg, cfg.load.tip_mass_kg)


def design_acceleration(cfg: Config, p1, p2, mass_kg: float):
    """Eq. (5): ``sddot = (A1 p1 - A2 p2) / M`` [m/s^2], p1, p2 absolute [Pa], as in the paper."""
    return (cfg.cylinder.area_1_m2 * p1 - cfg.cylinder.area_2_m2 * p2) / mass_kg


def gravity_force(cfg: Config, s, tip_mass_kg):
    """Gravity force [N] along ``s`` at position ``s`` [m].

    Rotary arm: the arm's angle from hanging down is ``phi = arm.zero_angle_from_down_rad + s / r``
    and gravity acts with ``g sin(plane_inclination)`` in the arm plane, so the torque is
    ``-(m_arm l_com + m_tip L) g_eff sin(phi)``. Linear axis inclined by ``plane_inclination_rad``
    with ``s`` pointing uphill: ``-(m_moving + m_arm + m_tip) g sin(inclination)``.
    """
    a = cfg.arm
    g_eff = G_ACCEL * math.sin(a.plane_inclination_rad)
    if a.type == "rotary":
        angle = a.zero_angle_from_down_rad + s / a.pulley_radius_m
        moment = a.mass_kg * a.com_distance_m + tip_mass_kg * a.tip_distance_m
        return -moment * g_eff * ca.sin(angle) / a.pulley_radius_m
    return -(cfg.cylinder.moving_mass_kg + a.mass_kg + tip_mass_kg) * g_eff + 0 * s


def friction_force(cfg: Config, sdot, scale=1.0):
    """Friction force [N] opposing the velocity ``sdot`` [m/s] (a smoothed Stribeck curve).

    ``F = scale [ (Fc + (Fs - Fc) exp(-(v/vs)^2)) tanh(v / v_eps) + b v ]``: static ``Fs``,
    Coulomb ``Fc``, viscous ``b``, Stribeck velocity ``vs``; ``tanh(v / v_eps)`` replaces
    ``sign(v)`` so the ODE stays smooth for fixed-step integration (slope at rest
    ``Fs / v_eps`` [N s/m]). Returned with the sign of ``-sdot`` (it is a force on the load).
    """
    f = cfg.friction
    stribeck = f.coulomb_N + (f.static_N - f.coulomb_N) * ca.exp(-((sdot / f.stribeck_velocity_m_per_s) ** 2))
    return -scale * (stribeck * ca.tanh(sdot / f.smoothing_velocity_m_per_s) + f.viscous_N_s_per_m * sdot)


def end_stop_force(cfg: Config, s, sdot):
    """End-stop force [N]: spring-damper beyond ``|s| > stroke / 2``.

    ``F = -k e - c sdot tanh(|e| / 1e-4 m)`` with ``e`` the penetration (signed); the tanh fades
    the damper in over 0.1 mm so the force stays continuous at contact.
    """
    c = cfg.cylinder
    half = 0.5 * c.stroke_m
    pen = ca.fmax(s - half, 0.0) + ca.fmin(s + half, 0.0)
    return (-c.end_stop_stiffness_N_per_m * pen
            - c.end_stop_damping_N_s_per_m * sdot * ca.tanh(ca.fabs(pen) / 1e-4))


def atmospheric_rod_force(cfg: Config) -> float:
    """The force [N] of the atmosphere on the rod section, ``-(A1 - A2) p_atm`` (0 when rodless)."""
    return -(cfg.cylinder.area_1_m2 - cfg.cylinder.area_2_m2) * cfg.supply.atmospheric_Pa


def sim_acceleration(cfg: Config, s, sdot, p1, p2, *, tip_mass_kg, friction_scale=1.0):
    """Testbed acceleration [m/s^2]: pressure, atmosphere, gravity, friction and end stops."""
    force = (cfg.cylinder.area_1_m2 * p1 - cfg.cylinder.area_2_m2 * p2 + atmospheric_rod_force(cfg)
             + gravity_force(cfg, s, tip_mass_kg) + friction_force(cfg, sdot, friction_scale)
             + end_stop_force(cfg, s, sdot))
    return force / load_mass_kg(cfg, tip_mass_kg)
