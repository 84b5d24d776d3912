"""The 5/3-way proportional valve (FESTO MPYE-5): ISO 6358 physics and the paper's fit, eq. (4).

Physics
-------
Each chamber is connected through two metering edges: supply -> chamber and chamber -> exhaust.
The mass flow through one edge follows ISO 6358 (see :func:`edge_mass_flow`). The sonic
conductance of an edge grows linearly with the spool opening (critically lapped spool) on top of
a constant centre leakage conductance (see :func:`edge_conductances`). ``u > 0`` opens
supply -> chamber 1 and chamber 2 -> exhaust (paper eq. 7: ``u1 = u = -u2``).

All expressions are built from CasADi operations, so every function here accepts floats, numpy
scalars, ``casadi.DM`` or ``casadi.SX`` and returns the same kind.

Identified form
---------------
The paper approximates the flow into one chamber by ``q_m(u, p) = phi(p) + psi(p) u`` (eq. 4),
with ``phi`` and ``psi`` polynomials. :func:`fit_valve` identifies them by least squares on the
static physics model (spool at rest at the commanded opening). Chamber 2 sees ``q_m(-u, p2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from pneucascade.config import Config

P_FLOOR_PA = 1.0  # Pa, lower bound on the upstream pressure, keeps p_down / p_up finite


def flow_factor(r, b: float, r_lam: float):
    """ISO 6358 flow factor of the pressure ratio ``r = p_down / p_up`` in [0, 1].

    1 when choked (``r <= b``); ``sqrt(1 - ((r - b) / (1 - b))^2)`` when subsonic
    (``b < r < r_lam``); in the laminar end region ``r >= r_lam`` the odd cubic
    ``k1 d + k3 d^3`` of ``d = 1 - r`` that matches the subsonic value and slope at ``r_lam``.
    The result is continuous with a continuous first derivative on [0, 1], zero at ``r = 1`` and
    linear in the pressure drop there (laminar), so the edge flow is differentiable at zero drop.
    """
    d_lam = 1.0 - r_lam
    x_lam = (r_lam - b) / (1.0 - b)
    # b may be symbolic (the identification of issue 13 estimates it); floats keep math.sqrt
    f_lam = ca.sqrt(1.0 - x_lam**2) if isinstance(x_lam, (ca.SX, ca.MX)) else math.sqrt(1.0 - x_lam**2)
    slope_lam = x_lam / ((1.0 - b) * f_lam)  # d(factor)/d(d) of the subsonic law at r_lam
    k1 = (3.0 * f_lam - slope_lam * d_lam) / (2.0 * d_lam)
    k3 = (slope_lam * d_lam - f_lam) / (2.0 * d_lam**3)
    x = (r - b) / (1.0 - b)
    subsonic = ca.sqrt(ca.fmax(1.0 - x**2, 1e-12))  # clamped so the unused branch stays finite
    d = 1.0 - r
    laminar = k1 * d + k3 * d**3
    return ca.if_else(r <= b, 1.0, ca.if_else(r < r_lam, subsonic, laminar))


def edge_mass_flow(C, p_a, p_b, *, b: float, r_lam: float, temperature_K: float,
                   rho0_kg_per_m3: float, T0_K: float, form: Literal["branches", "ordered"] = "branches"):
    """Mass flow [kg/s] from port a to port b through one metering edge (ISO 6358).

    ``q = rho0 C p_up sqrt(T0 / T_up) * flow_factor(p_down / p_up)``, signed: negative when
    ``p_b > p_a`` (the flow reverses). ``C`` [m^3/(s Pa)] sonic conductance, ``p_a``, ``p_b``
    [Pa] absolute, upstream temperature ``temperature_K`` [K], ANR reference density and
    temperature ``rho0``, ``T0`` (ISO 8778).

    ``form``: "branches" evaluates the law once per direction and selects (exact derivatives at
    ``p_a = p_b``); "ordered" evaluates it once on ``(max, min)`` of the pressures and signs it:
    the same value, bit for bit, at half the operations, for the simulation, which takes no
    derivatives (its derivative at ``p_a = p_b`` exactly is half the laminar one).
    """
    k = rho0_kg_per_m3 * C * math.sqrt(T0_K / temperature_K)

    def one_way(p_up, p_down):  # valid for p_up >= p_down; finite (unused) otherwise
        p_up = ca.fmax(p_up, P_FLOOR_PA)
        return k * p_up * flow_factor(ca.fmax(p_down, 0.0) / p_up, b, r_lam)

    if form == "ordered":
        q = one_way(ca.fmax(p_a, p_b), ca.fmin(p_a, p_b))
        return ca.if_else(p_a >= p_b, q, -q)

    # two branches rather than max/min of the pressures, so the slope at p_a = p_b is the
    # laminar one (max/min would halve each partial derivative there)
    return ca.if_else(p_a >= p_b, one_way(p_a, p_b), -one_way(p_b, p_a))


def spool_opening(cfg: Config, u_spool_V):
    """Normalised spool opening in [-1, 1] of a spool at ``u_spool_V`` [V rel. neutral].

    Linear in the voltage on each side of neutral (positive side up to ``max_voltage_V``,
    negative side down to ``min_voltage_V``), clipped at full opening.
    """
    v = cfg.valve
    pos = v.max_voltage_V - v.neutral_voltage_V
    neg = v.neutral_voltage_V - v.min_voltage_V
    a = ca.if_else(u_spool_V >= 0, u_spool_V / pos, u_spool_V / neg)
    return ca.fmin(ca.fmax(a, -1.0), 1.0)


def edge_conductances(cfg: Config, u_spool_V, flow_scale=1.0):
    """Sonic conductances [m^3/(s Pa)] ``(C_plus, C_minus)`` of the two edge pairs.

    ``C_plus`` (open for u > 0): supply -> chamber 1 and chamber 2 -> exhaust.
    ``C_minus`` (open for u < 0): chamber 1 -> exhaust and supply -> chamber 2.
    Critically lapped: ``C = C_max * max(+-opening, 0) + C_leak``; ``flow_scale`` multiplies both.
    """
    v = cfg.valve
    a = spool_opening(cfg, u_spool_V)
    c_plus = v.sonic_conductance_m3_per_s_Pa * ca.fmax(a, 0.0) + v.leakage_conductance_m3_per_s_Pa
    c_minus = v.sonic_conductance_m3_per_s_Pa * ca.fmax(-a, 0.0) + v.leakage_conductance_m3_per_s_Pa
    return flow_scale * c_plus, flow_scale * c_minus


def _edge(cfg: Config, C, p_a, p_b, form: Literal["branches", "ordered"] = "branches"):
    v, air = cfg.valve, cfg.air
    return edge_mass_flow(C, p_a, p_b, b=v.critical_pressure_ratio, r_lam=v.laminar_pressure_ratio,
                          temperature_K=air.temperature_K, rho0_kg_per_m3=air.reference_density_kg_per_m3,
                          T0_K=air.reference_temperature_K, form=form)


def chamber_mass_flows(cfg: Config, u_spool_V, p1, p2, p_supply=None, flow_scale=1.0,
                       form: Literal["branches", "ordered"] = "branches"):
    """Net mass flows [kg/s] into chambers 1 and 2 for a spool at ``u_spool_V`` [V rel. neutral].

    ``p1``, ``p2`` chamber pressures [Pa abs]; ``p_supply`` [Pa abs] defaults to the config's;
    the exhaust is ``supply.atmospheric_Pa``; ``form`` as in :func:`edge_mass_flow`.
    """
    ps = cfg.supply.pressure_Pa if p_supply is None else p_supply
    p0 = cfg.supply.atmospheric_Pa
    c_plus, c_minus = edge_conductances(cfg, u_spool_V, flow_scale)
    q1 = _edge(cfg, c_plus, ps, p1, form) - _edge(cfg, c_minus, p1, p0, form)
    q2 = _edge(cfg, c_minus, ps, p2, form) - _edge(cfg, c_plus, p2, p0, form)
    return q1, q2


def supply_mass_flow(cfg: Config, u_spool_V, p1, p2, p_supply=None, flow_scale=1.0,
                     form: Literal["branches", "ordered"] = "branches"):
    """Mass flow [kg/s] drawn from the supply through its two edges (supply -> chamber 1 and
    supply -> chamber 2), for a spool at ``u_spool_V`` [V rel. neutral], chamber pressures
    ``p1``, ``p2`` [Pa abs] and ``p_supply`` [Pa abs] (default: the config's).

    Signed, as :func:`edge_mass_flow`: an edge whose chamber is above the supply pressure
    counts negative (air pushed back into the supply line). At rest it is the centre leakage.
    """
    ps = cfg.supply.pressure_Pa if p_supply is None else p_supply
    c_plus, c_minus = edge_conductances(cfg, u_spool_V, flow_scale)
    return _edge(cfg, c_plus, ps, p1, form) + _edge(cfg, c_minus, ps, p2, form)


def branch_mass_flows(cfg: Config, u_V, p1, p2, branch: str):
    """The static physics flows ``(q1, q2)`` [kg/s] on one side of neutral, affine in ``u_V``.

    With the spool at the commanded opening ``a = u / (max_voltage - neutral)`` (``branch="+"``,
    valid for ``u >= 0``) or ``a = u / (neutral - min_voltage)`` (``"-"``, for ``u <= 0``), the
    conductance of the opening edges is ``C_max |a| + C_leak`` and of the others ``C_leak``
    (:func:`edge_conductances`), so each flow is ``leak(p) + u gain(p)``. The chamber pressures
    are clamped to [atmospheric, supply], where every edge flows one way (supply -> chamber ->
    exhaust): on that range these are exactly :func:`chamber_mass_flows` with the spool at the
    command (without the clip at full opening), at the config's supply pressure; each ISO 6358
    flow factor is evaluated once and shared by the leak and the opening.
    """
    v, air = cfg.valve, cfg.air
    ps, p0 = cfg.supply.pressure_Pa, cfg.supply.atmospheric_Pa
    span = (v.max_voltage_V - v.neutral_voltage_V) if branch == "+" else (v.neutral_voltage_V - v.min_voltage_V)
    a = u_V / span
    cmax, leak = v.sonic_conductance_m3_per_s_Pa, v.leakage_conductance_m3_per_s_Pa
    kw = dict(b=v.critical_pressure_ratio, r_lam=v.laminar_pressure_ratio, temperature_K=air.temperature_K,
              rho0_kg_per_m3=air.reference_density_kg_per_m3, T0_K=air.reference_temperature_K)
    # per unit conductance: supply -> chamber i, chamber i -> exhaust (one way on [p0, ps])
    pc1, pc2 = ca.fmin(ca.fmax(p1, p0), ps), ca.fmin(ca.fmax(p2, p0), ps)
    in1, out1 = one_way_mass_flow(1.0, ps, pc1, **kw), one_way_mass_flow(1.0, pc1, p0, **kw)
    in2, out2 = one_way_mass_flow(1.0, ps, pc2, **kw), one_way_mass_flow(1.0, pc2, p0, **kw)
    if branch == "+":   # supply -> 1 and 2 -> exhaust open with a >= 0
        q1 = (cmax * a + leak) * in1 - leak * out1
        q2 = leak * in2 - (cmax * a + leak) * out2
    else:               # 1 -> exhaust and supply -> 2 open with a <= 0
        q1 = leak * in1 - (leak - cmax * a) * out1
        q2 = (leak - cmax * a) * in2 - leak * out2
    return q1, q2


def one_way_mass_flow(C, p_up, p_down, *, b: float, r_lam: float, temperature_K: float,
                      rho0_kg_per_m3: float, T0_K: float):
    """ISO 6358 mass flow [kg/s] from ``p_up`` to ``p_down`` [Pa abs], for ``p_up >= p_down``:
    :func:`edge_mass_flow` without its reverse branch."""
    k = rho0_kg_per_m3 * C * math.sqrt(T0_K / temperature_K)
    p_up = ca.fmax(p_up, P_FLOOR_PA)
    return k * p_up * flow_factor(ca.fmax(p_down, 0.0) / p_up, b, r_lam)


def physics_flow(cfg: Config, u_V, p):
    """Static flow [kg/s] into one chamber at pressure ``p`` [Pa abs] for command ``u_V``.

    This is the function eq. (4) approximates: chamber 1 sees ``physics_flow(u, p1)``,
    chamber 2 ``physics_flow(-u, p2)`` (symmetric valve).
    """
    return chamber_mass_flows(cfg, u_V, p, p)[0]


# ----------------------------------------------------------------------------------------------
# The identified form, eq. (4)


@dataclass(frozen=True)
class ValveFit:
    """``q_m(u, p) = phi(p/p_scale) + psi(p/p_scale) u`` (paper eq. 4), q_m [kg/s], u [V rel. neutral].

    ``phi`` [kg/s] and ``psi`` [kg/(s V)] hold polynomial coefficients in ASCENDING powers of the
    normalised pressure ``p / p_scale``. Fitted by least squares on the static physics model for
    ``p`` in ``[p_min, p_max]`` [Pa abs] and ``|u| <= u_span`` [V]. Errors are over a finer
    validation grid of the same box; ``*_rel`` are relative to ``max_flow_kg_per_s``, the largest
    |physics flow| on that grid.
    """

    p_scale: float
    phi: np.ndarray
    psi: np.ndarray
    order: int
    p_min: float
    p_max: float
    u_span: float
    rms_error_kg_per_s: float
    max_error_kg_per_s: float
    max_flow_kg_per_s: float
    rms_error_rel: float
    max_error_rel: float
    condition_number: float

    def to_json(self) -> dict:
        return {"p_scale_Pa": self.p_scale, "phi_ascending_kg_per_s": self.phi.tolist(),
                "psi_ascending_kg_per_s_V": self.psi.tolist(), "order": self.order,
                "p_range_Pa": [self.p_min, self.p_max], "u_span_V": self.u_span,
                "rms_error_kg_per_s": self.rms_error_kg_per_s, "max_error_kg_per_s": self.max_error_kg_per_s,
                "max_flow_kg_per_s": self.max_flow_kg_per_s, "rms_error_rel": self.rms_error_rel,
                "max_error_rel": self.max_error_rel, "condition_number": self.condition_number}


def polyval_ascending(coeffs: np.ndarray, x):
    """``sum_k coeffs[k] x^k`` by Horner's rule (coefficients ASCENDING); works on SX and floats."""
    acc = float(coeffs[-1]) + 0 * x
    for c in coeffs[-2::-1]:
        acc = acc * x + float(c)
    return acc


def phi(fit: ValveFit, p):
    """phi(p) [kg/s] at pressure ``p`` [Pa abs]."""
    return polyval_ascending(fit.phi, p / fit.p_scale)


def psi(fit: ValveFit, p):
    """psi(p) [kg/(s V)] at pressure ``p`` [Pa abs]."""
    return polyval_ascending(fit.psi, p / fit.p_scale)


def fitted_flow(fit: ValveFit, u, p):
    """Eq. (4): ``phi(p) + psi(p) u`` [kg/s]."""
    return phi(fit, p) + psi(fit, p) * u


def _physics_grid(cfg: Config, u: np.ndarray, p: np.ndarray) -> np.ndarray:
    us, ps = ca.SX.sym("u"), ca.SX.sym("p")
    f = ca.Function("q", [us, ps], [physics_flow(cfg, us, ps)]).map(u.size)
    return np.asarray(f(u.reshape(1, -1), p.reshape(1, -1))).ravel()


def fit_valve(cfg: Config, n_p: int = 61, n_u: int = 41) -> ValveFit:
    """Identify eq. (4) on an ``n_p`` x ``n_u`` grid of the static physics model.

    ``p_scale`` is the supply pressure, so the normalised pressure spans [p_atm/p_s, 1] and the
    Vandermonde columns stay of order one. The voltage axis is scaled by the fit span inside the
    least-squares problem for the same reason. Errors are measured on a 2x finer grid.
    """
    order = cfg.valve.fit_order
    p_min, p_max = cfg.supply.atmospheric_Pa, cfg.supply.pressure_Pa
    span = cfg.valve.fit_voltage_span_V
    p_scale = p_max

    def design(pp: np.ndarray, uu: np.ndarray) -> np.ndarray:
        powers = (pp / p_scale)[:, None] ** np.arange(order + 1)[None, :]
        return np.hstack([powers, powers * (uu / span)[:, None]])

    P, U = np.meshgrid(np.linspace(p_min, p_max, n_p), np.linspace(-span, span, n_u), indexing="ij")
    p, u = P.ravel(), U.ravel()
    q = _physics_grid(cfg, u, p)
    X = design(p, u)
    coef, *_ = np.linalg.lstsq(X, q, rcond=None)
    phi_c, psi_c = coef[: order + 1], coef[order + 1:] / span
    P2, U2 = np.meshgrid(np.linspace(p_min, p_max, 2 * n_p - 1), np.linspace(-span, span, 2 * n_u - 1),
                         indexing="ij")
    p2, u2 = P2.ravel(), U2.ravel()
    q2 = _physics_grid(cfg, u2, p2)
    err = design(p2, u2) @ coef - q2
    qmax = float(np.max(np.abs(q2)))
    rms, mx = float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))
    return ValveFit(p_scale=p_scale, phi=phi_c, psi=psi_c, order=order, p_min=p_min, p_max=p_max, u_span=span,
                    rms_error_kg_per_s=rms, max_error_kg_per_s=mx, max_flow_kg_per_s=qmax,
                    rms_error_rel=rms / qmax, max_error_rel=mx / qmax,
                    condition_number=float(np.linalg.cond(X)))


# ----------------------------------------------------------------------------------------------
# Spool dynamics (simulation only; the paper neglects them, section II)


def spool_state_size(cfg: Config) -> int:
    """1 state (spool position) for ``first_order``, 2 (position, velocity) for ``second_order``."""
    return 1 if cfg.valve.spool_model == "first_order" else 2


def saturate_command(cfg: Config, u_V):
    """The command [V rel. neutral] clipped to the valve's input range."""
    v = cfg.valve
    return ca.fmin(ca.fmax(u_V, v.min_voltage_V - v.neutral_voltage_V), v.max_voltage_V - v.neutral_voltage_V)


def spool_rates(cfg: Config, x_spool: list, u_V) -> list:
    """Time derivatives of the spool states, in volts-equivalent [V] and [V/s].

    The spool position is expressed as the voltage whose static opening it equals. First order:
    ``dx/dt = (u - x) / tau`` with ``tau = 1 / (2 pi f_bw)``. Second order:
    ``d2x/dt2 = wn^2 (u - x) - 2 zeta wn dx/dt`` with ``wn = 2 pi f_bw``. ``u`` is saturated first.
    """
    v = cfg.valve
    w = 2.0 * math.pi * v.spool_bandwidth_Hz
    u = saturate_command(cfg, u_V)
    if v.spool_model == "first_order":
        return [w * (u - x_spool[0])]
    return [x_spool[1], w**2 * (u - x_spool[0]) - 2.0 * v.spool_damping_ratio * w * x_spool[1]]
