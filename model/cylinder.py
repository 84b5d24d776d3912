"""The cylinder ODEs: the design model (eqs. 4, 7, 5) and the nonlinear testbed.

Design state ``x = [s, sdot, p1, p2]`` ([m, m/s, Pa abs, Pa abs]), input ``u`` [V rel. neutral].

Testbed state ``x = [s, sdot, p1, p2, x_v, m_air]`` (first-order spool) or
``[s, sdot, p1, p2, x_v, xdot_v, m_air]`` (second-order spool), spool in volts-equivalent [V],
[V/s]; ``m_air`` [kg] (``supply_air_kg``, last) integrates the mass flow drawn from the supply
(:func:`valve.supply_mass_flow`, both supply edges). It feeds nothing back: it is a meter, zero
in :func:`sim_rest_state`, for the ``air_consumption_NL`` metric.
Testbed parameter vector ``p`` (plant deviations, see :data:`SIM_PARAMETERS`):

0. ``added_tip_mass_kg`` [kg], on top of ``load.tip_mass_kg``;
1. ``supply_pressure_Pa`` [Pa abs];
2. ``friction_scale`` [-], multiplies every friction term;
3. ``valve_flow_scale`` [-], multiplies every sonic conductance;
4. ``dead_volume_scale`` [-], multiplies both dead volumes.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from pneucascade.config import Config
from . import chamber, mechanics, valve

DESIGN_STATES = ("s_m", "sdot_m_per_s", "p1_Pa", "p2_Pa")
AIR_STATE = "supply_air_kg"   # the last testbed state, see the module docstring
SIM_PARAMETERS = ("added_tip_mass_kg", "supply_pressure_Pa", "friction_scale", "valve_flow_scale",
                  "dead_volume_scale")


def sim_state_names(cfg: Config) -> tuple[str, ...]:
    """Names (with units) of the testbed states, in order."""
    spool = ("spool_V",) if valve.spool_state_size(cfg) == 1 else ("spool_V", "spool_rate_V_per_s")
    return DESIGN_STATES + spool + (AIR_STATE,)


def nominal_sim_parameters(cfg: Config) -> np.ndarray:
    """The testbed parameter vector (order of :data:`SIM_PARAMETERS`) from the config's [plant] table."""
    pl = cfg.plant
    return np.array([pl.added_tip_mass_kg, cfg.supply.pressure_Pa + pl.supply_pressure_offset_Pa,
                     pl.friction_scale, pl.valve_flow_scale, pl.dead_volume_scale])


def _air(cfg: Config) -> dict:
    a = cfg.air
    return {"polytropic_index": a.polytropic_index, "gas_constant": a.gas_constant_J_per_kg_K,
            "temperature_K": a.temperature_K}


def _design_function(cfg: Config, name: str, flows) -> ca.Function:
    """``name(x, u) -> xdot`` with x = [s, sdot, p1, p2]: eq. (7) chambers fed by
    ``flows(u, p1, p2) -> (q1, q2)`` [kg/s], eq. (5) mechanics (SX)."""
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u")
    s, sdot, p1, p2 = x[0], x[1], x[2], x[3]
    a1, a2 = chamber.piston_areas(cfg)
    v10, v20 = chamber.mid_stroke_volumes(cfg)
    v1, v2 = chamber.chamber_volumes(s, a1, a2, v10, v20)
    q1, q2 = flows(u, p1, p2)
    dp1 = chamber.pressure_rate(p1, v1, a1 * sdot, q1, **_air(cfg))
    dp2 = chamber.pressure_rate(p2, v2, -a2 * sdot, q2, **_air(cfg))
    sddot = mechanics.design_acceleration(cfg, p1, p2, mechanics.design_equivalent_mass_kg(cfg))
    return ca.Function(name, [x, u], [ca.vertcat(sdot, sddot, dp1, dp2)], ["x", "u"], ["xdot"])


def build_design_ode(cfg: Config, fit: valve.ValveFit) -> ca.Function:
    """``design_ode(x, u) -> xdot``: eq. (4) valve, eq. (7) chambers, eq. (5) mechanics (SX)."""
    # eq. (7): u2 = -u
    return _design_function(cfg, "design_ode", lambda u, p1, p2: (valve.fitted_flow(fit, u, p1),
                                                                   valve.fitted_flow(fit, -u, p2)))


def build_branch_design_odes(cfg: Config) -> tuple[ca.Function, ca.Function]:
    """``(ode_plus, ode_minus)``: the design ODE with the static physics valve
    (:func:`valve.branch_mass_flows`) on each side of neutral, both affine in ``u`` [V]; eq. (5)
    mechanics. ``ode_plus`` holds for ``u >= 0``, ``ode_minus`` for ``u <= 0``; they agree at 0."""
    return tuple(_design_function(cfg, name, lambda u, p1, p2, b=branch: valve.branch_mass_flows(cfg, u, p1, p2, b))
                 for name, branch in (("design_ode_plus", "+"), ("design_ode_minus", "-")))


MIN_VOLUME_FRACTION = 0.05  # of the dead volume: floor on V in the testbed (deep end-stop overshoot)


def build_sim_ode(cfg: Config) -> ca.Function:
    """``sim_ode(x, u, p) -> xdot``: physics valve with spool dynamics, full load (SX, no callbacks).

    ``u`` [V rel. neutral] is the valve command, saturated to the valve's voltage range.
    """
    n = len(sim_state_names(cfg))
    x = ca.SX.sym("x", n)
    u = ca.SX.sym("u")
    p = ca.SX.sym("p", len(SIM_PARAMETERS))
    added_mass, p_supply, fric, flow_scale, dead_scale = (p[i] for i in range(5))
    s, sdot, p1, p2 = x[0], x[1], x[2], x[3]
    n_spool = valve.spool_state_size(cfg)
    spool = [x[i] for i in range(4, 4 + n_spool)]   # x[n - 1] is the air meter
    a1, a2 = chamber.piston_areas(cfg)
    v10, v20 = chamber.mid_stroke_volumes(cfg, dead_scale)
    v1, v2 = chamber.chamber_volumes(s, a1, a2, v10, v20)
    c = cfg.cylinder
    v1 = ca.fmax(v1, MIN_VOLUME_FRACTION * dead_scale * c.dead_volume_1_m3)
    v2 = ca.fmax(v2, MIN_VOLUME_FRACTION * dead_scale * c.dead_volume_2_m3)
    # "ordered" edges: the same values at half the operations (the simulation takes no derivatives)
    q1, q2 = valve.chamber_mass_flows(cfg, spool[0], p1, p2, p_supply, flow_scale, form="ordered")
    dp1 = chamber.pressure_rate(p1, v1, a1 * sdot, q1, **_air(cfg))
    dp2 = chamber.pressure_rate(p2, v2, -a2 * sdot, q2, **_air(cfg))
    tip = cfg.load.tip_mass_kg + added_mass
    sddot = mechanics.sim_acceleration(cfg, s, sdot, p1, p2, tip_mass_kg=tip, friction_scale=fric)
    air = valve.supply_mass_flow(cfg, spool[0], p1, p2, p_supply, flow_scale, form="ordered")
    xdot = ca.vertcat(sdot, sddot, dp1, dp2, *valve.spool_rates(cfg, spool, u), air)
    return ca.Function("sim_ode", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])


REST_BISECTIONS = 80   # halvings of [atmospheric, supply] in the rest-pressure search


@functools.lru_cache(maxsize=8)
def _rest_flow(cfg: Config) -> ca.Function:
    """``q(p, p_supply, flow_scale)``: the net flow [kg/s] into chamber 1 with the spool centred and
    both chambers at ``p`` [Pa]; built once per config (a campaign asks for a rest state per run)."""
    pp, ps, fs = ca.SX.sym("p"), ca.SX.sym("p_supply"), ca.SX.sym("flow_scale")
    return ca.Function("q", [pp, ps, fs], [valve.chamber_mass_flows(cfg, 0.0, pp, pp, ps, fs)[0]])


@functools.lru_cache(maxsize=8)
def _rest_pressure(cfg: Config) -> ca.Function:
    """``p_rest(p_supply, flow_scale)`` [Pa]: the whole bisection of :func:`sim_rest_state` as one
    SX function (built once per config), so a run costs one call instead of one per halving.

    Each halving is written as the Python loop did it: ``mid = 0.5 (lo + hi)``, then
    ``(lo, hi) = (mid, hi)`` if ``q(mid) > 0`` else ``(lo, mid)``, the choice made by ``if_else``,
    which selects one operand exactly; so the result is the same double, bit for bit
    (tests/test_testbed_fast_forms.py compares it with the loop)."""
    ps, fs = ca.SX.sym("p_supply"), ca.SX.sym("flow_scale")
    q = _rest_flow(cfg)
    lo, hi = ca.SX(cfg.supply.atmospheric_Pa), ps
    for _ in range(REST_BISECTIONS):
        mid = 0.5 * (lo + hi)
        up = q(mid, ps, fs) > 0
        lo, hi = ca.if_else(up, mid, lo), ca.if_else(up, hi, mid)
    return ca.Function("p_rest", [ps, fs], [0.5 * (lo + hi)])


def sim_rest_state(cfg: Config, s: float = 0.0, p_vector: np.ndarray | None = None) -> np.ndarray:
    """A testbed state at position ``s`` [m], at rest, spool centred, both chambers at the
    pressure where the centre leakage in from supply balances the leakage out to exhaust, and
    the supply-air meter at 0 kg.

    The pressures are found by bisection on the static valve flow (it is monotone in p), 80
    halvings of [atmospheric, supply], evaluated as one CasADi function (:func:`_rest_pressure`).
    """
    pv = nominal_sim_parameters(cfg) if p_vector is None else np.asarray(p_vector, dtype=float)
    p_rest = float(_rest_pressure(cfg)(float(pv[1]), float(pv[3])))
    return np.array([s, 0.0, p_rest, p_rest] + [0.0] * valve.spool_state_size(cfg) + [0.0])
