"""The testbed ODE with its unknown parameters symbolic, built from model/'s own expressions.

The estimated parameters (:data:`PARAMETERS`) enter as multipliers ``theta_i`` of the config's
values (so the decision variables are O(1)): ``value_i = theta_i * nominal_i``. The ODE is the
testbed's (:func:`pneucascade.model.cylinder.build_sim_ode`): ISO 6358 valve with the config's
spool dynamics, eq. (3) chambers, friction, gravity, end stops. The same model/ functions build
it, on a copy of the config whose estimated fields are CasADi symbols; the mass and the gravity
moment are scaled at the acceleration.

State ``x = [s, sdot, p1, p2, spool...]`` ([m, m/s, Pa abs, Pa abs, V(, V/s)]), without the
testbed's supply-air meter; input ``u`` [V rel. neutral].
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import casadi as ca

from pneucascade.config import G_ACCEL, Config
from pneucascade.model import chamber, mechanics, valve


@dataclass(frozen=True)
class Parameter:
    """One estimated quantity: its dotted key (a config key, or ``equivalent_mass_kg`` /
    ``gravity_moment_N_m``), unit, the config's value (``nominal``) and the experiment group
    that determines it (``valve``: blocked-piston logs, ``motion``: free-motion logs)."""

    key: str
    unit: str
    nominal: float
    group: str


def gravity_moment_N_m(cfg: Config, tip_mass_kg: float) -> float:
    """The gravity term :func:`mechanics.gravity_force` scales: for a rotary arm the moment
    ``(m_arm l_com + m_tip L) g sin(inclination)`` [N m], for a linear axis the weight along the
    axis ``(m_moving + m_arm + m_tip) g sin(inclination)`` [N]."""
    a = cfg.arm
    g_eff = G_ACCEL * math.sin(a.plane_inclination_rad)
    if a.type == "rotary":
        return (a.mass_kg * a.com_distance_m + tip_mass_kg * a.tip_distance_m) * g_eff
    return (cfg.cylinder.moving_mass_kg + a.mass_kg + tip_mass_kg) * g_eff


def parameters(cfg: Config) -> tuple[Parameter, ...]:
    """The estimated parameters of ``cfg``, in the order of theta."""
    c, v, f = cfg.cylinder, cfg.valve, cfg.friction
    grav = gravity_moment_N_m(cfg, cfg.load.tip_mass_kg)
    return (Parameter("valve.sonic_conductance_m3_per_s_Pa", "m^3/(s Pa)", v.sonic_conductance_m3_per_s_Pa, "valve"),
            Parameter("valve.critical_pressure_ratio", "1", v.critical_pressure_ratio, "valve"),
            Parameter("cylinder.dead_volume_1_m3", "m^3", c.dead_volume_1_m3, "valve"),
            Parameter("cylinder.dead_volume_2_m3", "m^3", c.dead_volume_2_m3, "valve"),
            Parameter("equivalent_mass_kg", "kg", mechanics.design_equivalent_mass_kg(cfg), "motion"),
            Parameter("gravity_moment_N_m" if cfg.arm.type == "rotary" else "gravity_force_N",
                      "N m" if cfg.arm.type == "rotary" else "N", grav if grav > 0 else 1.0, "motion"),
            Parameter("friction.coulomb_N", "N", f.coulomb_N, "motion"),
            Parameter("friction.static_N", "N", f.static_N, "motion"),
            Parameter("friction.viscous_N_s_per_m", "N s/m", f.viscous_N_s_per_m, "motion"),
            Parameter("friction.stribeck_velocity_m_per_s", "m/s", f.stribeck_velocity_m_per_s, "motion"),
            Parameter("valve.spool_bandwidth_Hz", "Hz", v.spool_bandwidth_Hz, "valve"))


N_PARAMS = 11
I_C, I_B, I_D1, I_D2, I_M, I_G, I_FC, I_FS, I_FV, I_VS, I_BW = range(N_PARAMS)


def n_states(cfg: Config) -> int:
    """Size of the estimation state: 4 + the spool states."""
    return 4 + valve.spool_state_size(cfg)


def symbolic_config(cfg: Config, theta) -> Config:
    """``cfg`` with the estimated fields replaced by ``theta_i * nominal_i`` (CasADi expressions).

    Only for building expressions: the result is never validated or written. The leakage
    conductance scales with the sonic conductance (one flow scale for the valve's edges)."""
    c, v, f = cfg.cylinder, cfg.valve, cfg.friction
    sym_valve = dataclasses.replace(
        v, sonic_conductance_m3_per_s_Pa=theta[I_C] * v.sonic_conductance_m3_per_s_Pa,
        leakage_conductance_m3_per_s_Pa=theta[I_C] * v.leakage_conductance_m3_per_s_Pa,
        critical_pressure_ratio=theta[I_B] * v.critical_pressure_ratio,
        spool_bandwidth_Hz=theta[I_BW] * v.spool_bandwidth_Hz)
    sym_cyl = dataclasses.replace(c, dead_volume_1_m3=theta[I_D1] * c.dead_volume_1_m3,
                                  dead_volume_2_m3=theta[I_D2] * c.dead_volume_2_m3)
    sym_fric = dataclasses.replace(f, coulomb_N=theta[I_FC] * f.coulomb_N, static_N=theta[I_FS] * f.static_N,
                                   viscous_N_s_per_m=theta[I_FV] * f.viscous_N_s_per_m,
                                   stribeck_velocity_m_per_s=theta[I_VS] * f.stribeck_velocity_m_per_s)
    return dataclasses.replace(cfg, valve=sym_valve, cylinder=sym_cyl, friction=sym_fric)


def _air(cfg: Config) -> dict:
    a = cfg.air
    return {"polytropic_index": a.polytropic_index, "gas_constant": a.gas_constant_J_per_kg_K,
            "temperature_K": a.temperature_K}


def build_ode(cfg: Config, blocked: bool = False) -> ca.Function:
    """``ode(x, u, theta) -> xdot`` (SX). ``blocked``: the piston clamped (``ds/dt = dsdot/dt = 0``).

    Gravity is ``theta_G`` times the config's :func:`mechanics.gravity_force` (with its
    ``load.tip_mass_kg``), the mass ``theta_M`` times :func:`mechanics.design_equivalent_mass_kg`.
    """
    nx = n_states(cfg)
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u")
    th = ca.SX.sym("theta", N_PARAMS)
    sc = symbolic_config(cfg, th)
    s, sdot, p1, p2 = x[0], x[1], x[2], x[3]
    spool = [x[i] for i in range(4, nx)]
    a1, a2 = chamber.piston_areas(cfg)
    v10, v20 = chamber.mid_stroke_volumes(sc)
    v1, v2 = chamber.chamber_volumes(s, a1, a2, v10, v20)
    q1, q2 = valve.chamber_mass_flows(sc, spool[0], p1, p2)
    if blocked:
        sdot = 0.0 * sdot
    dp1 = chamber.pressure_rate(p1, v1, a1 * sdot, q1, **_air(cfg))
    dp2 = chamber.pressure_rate(p2, v2, -a2 * sdot, q2, **_air(cfg))
    sddot = _acceleration(cfg, th, s, sdot, p1, p2)
    rates = valve.spool_rates(sc, spool, u)
    head = [0.0 * s, 0.0 * s] if blocked else [sdot, sddot]
    return ca.Function("ident_ode", [x, u, th], [ca.vertcat(*head, dp1, dp2, *rates)], ["x", "u", "theta"], ["xdot"])


def pneumatic_ode(cfg: Config) -> ca.Function:
    """``ode(x, w, theta) -> xdot`` of the chambers and the spool: ``x = [p1, p2, spool...]`` ([Pa
    abs, Pa abs, V(, V/s)]), the measured inputs ``w = [u, s, sdot]`` ([V rel. neutral, m, m/s]; the
    fit holds ``u`` over each sample); the same expressions as :func:`build_ode` (ISO 6358 edges,
    eq. 3, the config's spool model with the bandwidth ``theta_BW`` times the config's)."""
    n_sp = valve.spool_state_size(cfg)
    x, w, th = ca.SX.sym("x", 2 + n_sp), ca.SX.sym("w", 3), ca.SX.sym("theta", N_PARAMS)
    sc = symbolic_config(cfg, th)
    a1, a2 = chamber.piston_areas(cfg)
    v10, v20 = chamber.mid_stroke_volumes(sc)
    v1, v2 = chamber.chamber_volumes(w[1], a1, a2, v10, v20)
    q1, q2 = valve.chamber_mass_flows(sc, x[2], x[0], x[1])
    dp1 = chamber.pressure_rate(x[0], v1, a1 * w[2], q1, **_air(cfg))
    dp2 = chamber.pressure_rate(x[1], v2, -a2 * w[2], q2, **_air(cfg))
    rates = valve.spool_rates(sc, [x[2 + i] for i in range(n_sp)], w[0])
    return ca.Function("pneumatic_ode", [x, w, th], [ca.vertcat(dp1, dp2, *rates)], ["x", "w", "theta"], ["xdot"])


def mechanical_ode(cfg: Config) -> ca.Function:
    """``ode(x, w, theta) -> xdot`` of the load alone: ``x = [s, sdot]`` [m, m/s], the measured
    inputs ``w = [p1, p2]`` [Pa abs]; the force balance of :func:`build_ode`."""
    x, w, th = ca.SX.sym("x", 2), ca.SX.sym("w", 2), ca.SX.sym("theta", N_PARAMS)
    return ca.Function("mechanical_ode", [x, w, th], [ca.vertcat(x[1], _acceleration(cfg, th, x[0], x[1], w[0], w[1]))],
                       ["x", "w", "theta"], ["xdot"])


def _acceleration(cfg: Config, th, s, sdot, p1, p2):
    sc = symbolic_config(cfg, th)
    a1, a2 = chamber.piston_areas(cfg)
    force = (a1 * p1 - a2 * p2 + mechanics.atmospheric_rod_force(cfg)
             + th[I_G] * mechanics.gravity_force(cfg, s, cfg.load.tip_mass_kg) + mechanics.friction_force(sc, sdot)
             + mechanics.end_stop_force(cfg, s, sdot))
    return force / (th[I_M] * mechanics.design_equivalent_mass_kg(cfg))


def interval_function(ode: ca.Function, n_samples: int, sample_time_s: float, substeps: int,
                      held: tuple[int, ...] = ()) -> ca.Function:
    """``F(x0, W, theta) -> X``: the states after each of ``n_samples`` samples (nx x n_samples),
    RK4 with ``substeps`` steps per sample. ``W`` (nw x (n_samples + 1)) holds the inputs at the
    sample instants; each RK4 stage takes them linearly interpolated at its time (the measured
    inputs, pressures or spool, move within a sample); the rows in ``held`` (a logged valve
    command) are held over each sample at their value at its start instead."""
    nx, nw = ode.size1_in(0), ode.size1_in(1)
    x0 = ca.SX.sym("x0", nx)
    ws = ca.SX.sym("w", nw, n_samples + 1)
    th = ca.SX.sym("theta", ode.size1_in(2))
    h = sample_time_s / substeps
    x = x0
    out = []
    for k in range(n_samples):
        a = ws[:, k]
        b = ca.vertcat(*[ws[i, k] if i in held else ws[i, k + 1] for i in range(nw)])
        for j in range(substeps):
            w0, wm, w1 = (a + (b - a) * ((j + f) / substeps) for f in (0.0, 0.5, 1.0))
            k1 = ode(x, w0, th)
            k2 = ode(x + 0.5 * h * k1, wm, th)
            k3 = ode(x + 0.5 * h * k2, wm, th)
            k4 = ode(x + h * k3, w1, th)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return ca.Function("interval", [x0, ws, th], [ca.horzcat(*out)], ["x0", "w", "theta"], ["X"])
