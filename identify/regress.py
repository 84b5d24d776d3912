"""First guesses by linear regression (before the simulation-error fit of :mod:`identify.fit`).

* Valve and volumes, from blocked-piston logs: eq. (3) with ``dV/dt = 0`` reads
  ``dp/dt = gamma r T q(u, p) / V`` (the paper's method, ``q = V / (gamma r T) dp/dt``). With
  ``q = k q_cfg`` (one flow scale ``k`` on the config's ISO 6358 valve) and ``V = delta d_cfg +
  A x`` (``x`` the blocked stroke length of the chamber, known), it is linear in ``(k, delta)``:
  ``A x dp/dt = k gamma r T q_cfg - delta d_cfg dp/dt``. Two blocked positions separate ``k``
  from ``delta``; at one position the columns are proportional and the regression says so.
* Mass, gravity and friction, from motion logs: the force balance of the testbed
  ``A1 p1 - A2 p2 + F_atm + F_end = M a - theta_G F_g(s) + Fc tanh(v/ve)(1 - e) + Fs tanh(v/ve) e + b v``,
  ``e = exp(-(v/vs)^2)``, linear in ``(M, theta_G, Fc, Fs, b)`` for a given Stribeck velocity
  ``vs``, which is scanned.

Derivatives are Savitzky-Golay (scipy.signal.savgol_filter) of the logged signals.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.signal import savgol_filter

from pneucascade.config import Config
from pneucascade.model import mechanics, valve

from .logs import Log
from .model import I_B, I_C, I_D1, I_D2, I_FC, I_FS, I_FV, I_G, I_M, I_VS, N_PARAMS

WINDOW = 31   # samples of the Savitzky-Golay window (31 ms at 1 kHz)


@dataclass(frozen=True)
class Guess:
    """theta (multipliers of the config's values) and the regressions' condition numbers."""

    theta: np.ndarray
    valve_condition: float
    motion_condition: float


def load_to_s(cfg: Config, position: np.ndarray) -> np.ndarray:
    """Cylinder position s [m] from the logged load coordinate (rad for an arm, m for an axis)."""
    return position * cfg.arm.pulley_radius_m if cfg.arm.type == "rotary" else position


def _flows(cfg: Config):
    u, p1, p2 = ca.SX.sym("u"), ca.SX.sym("p1"), ca.SX.sym("p2")
    q1, q2 = valve.chamber_mass_flows(cfg, u, p1, p2)
    return ca.Function("q", [u, p1, p2], [q1, q2])


def spool_response(cfg: Config, u_rel: np.ndarray, ts: float) -> np.ndarray:
    """The spool position [V] for the commands ``u_rel`` [V rel. neutral] held per sample: the
    config's spool model (:func:`valve.spool_rates`), RK4 with 4 steps per sample."""
    n_sp = valve.spool_state_size(cfg)
    xs, us = ca.SX.sym("x", n_sp), ca.SX.sym("u")
    f = ca.Function("f", [xs, us], [ca.vertcat(*valve.spool_rates(cfg, [xs[i] for i in range(n_sp)], us))])
    h = ts / 4
    x = ca.SX.sym("x0", n_sp)
    y = x
    for _ in range(4):
        k1 = f(y, us)
        k2 = f(y + h / 2 * k1, us)
        k3 = f(y + h / 2 * k2, us)
        k4 = f(y + h * k3, us)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    step = ca.Function("g", [x, us], [y]).mapaccum(u_rel.size)
    traj = np.asarray(step(np.zeros(n_sp), u_rel.reshape(1, -1)))
    return np.concatenate([[0.0], traj[0, :-1]])   # spool at t_k (before the sample's step)


def valve_regression(cfg: Config, logs: list[Log]) -> tuple[np.ndarray, float]:
    """``((k, delta_1, delta_2), condition)`` from blocked logs (module docstring)."""
    a = cfg.air
    grt = a.polytropic_index * a.gas_constant_J_per_kg_K * a.temperature_K
    c = cfg.cylinder
    a1, a2, half = c.area_1_m2, c.area_2_m2, 0.5 * c.stroke_m
    flows = _flows(cfg)
    rows, rhs = [], []
    for log in logs:
        ts = log.sample_time_s
        s_b = float(np.mean(load_to_s(cfg, log.position)))
        spool = spool_response(cfg, log.valve_V - cfg.valve.neutral_voltage_V, ts)
        p1 = savgol_filter(log.p1_Pa, WINDOW, 3)
        p2 = savgol_filter(log.p2_Pa, WINDOW, 3)
        d1 = savgol_filter(log.p1_Pa, WINDOW, 3, deriv=1, delta=ts)
        d2 = savgol_filter(log.p2_Pa, WINDOW, 3, deriv=1, delta=ts)
        q1, q2 = (np.asarray(q).ravel() for q in flows.map(log.n)(spool.reshape(1, -1), p1.reshape(1, -1),
                                                                   p2.reshape(1, -1)))
        x1, x2 = a1 * (half + s_b), a2 * (half - s_b)
        w1, w2 = 1.0 / max(np.std(d1), 1.0), 1.0 / max(np.std(d2), 1.0)
        z = np.zeros(log.n)
        rows.append(np.column_stack([grt * q1, -c.dead_volume_1_m3 * d1, z]) * w1)
        rhs.append(x1 * d1 * w1)
        rows.append(np.column_stack([grt * q2, z, -c.dead_volume_2_m3 * d2]) * w2)
        rhs.append(x2 * d2 * w2)
    X, y = np.vstack(rows), np.concatenate(rhs)
    colscale = np.linalg.norm(X, axis=0)
    Xs = X / colscale
    coef, *_ = np.linalg.lstsq(Xs, y, rcond=None)
    return coef / colscale, float(np.linalg.cond(Xs))


def motion_regression(cfg: Config, logs: list[Log], theta_valve: np.ndarray) -> tuple[np.ndarray, float]:
    """``((theta_M, theta_G, theta_Fc, theta_Fs, theta_b, theta_vs), condition)`` from motion logs."""
    del theta_valve   # the force balance needs only the measured pressures
    c, f = cfg.cylinder, cfg.friction
    m0 = mechanics.design_equivalent_mass_kg(cfg)
    tip = cfg.load.tip_mass_kg
    sx, vx = ca.SX.sym("s"), ca.SX.sym("v")
    grav = ca.Function("g", [sx], [mechanics.gravity_force(cfg, sx, tip)])
    end = ca.Function("e", [sx, vx], [mechanics.end_stop_force(cfg, sx, vx)])
    blocks = []
    for log in logs:
        ts = log.sample_time_s
        s = load_to_s(cfg, log.position)
        w = 4 * WINDOW + 1
        sm = savgol_filter(s, w, 3)
        v = savgol_filter(s, w, 3, deriv=1, delta=ts)
        acc = savgol_filter(s, w, 3, deriv=2, delta=ts)
        p1, p2 = savgol_filter(log.p1_Pa, w, 3), savgol_filter(log.p2_Pa, w, 3)
        fp = (c.area_1_m2 * p1 - c.area_2_m2 * p2 + mechanics.atmospheric_rod_force(cfg)
              + np.asarray(end.map(log.n)(sm.reshape(1, -1), v.reshape(1, -1))).ravel())
        g = np.asarray(grav.map(log.n)(sm.reshape(1, -1))).ravel()
        keep = slice(w, log.n - w)
        blocks.append((fp[keep], g[keep], v[keep], acc[keep]))
    fp, g, v, acc = (np.concatenate([b[i] for b in blocks]) for i in range(4))
    tanh = np.tanh(v / f.smoothing_velocity_m_per_s)
    best = None
    for vs_scale in (0.25, 0.5, 1.0, 2.0, 4.0):
        e = np.exp(-(v / (vs_scale * f.stribeck_velocity_m_per_s)) ** 2)
        X = np.column_stack([m0 * acc, -g, f.coulomb_N * tanh * (1 - e), f.static_N * tanh * e,
                             f.viscous_N_s_per_m * v])
        colscale = np.linalg.norm(X, axis=0)
        coef, res, *_ = np.linalg.lstsq(X / colscale, fp, rcond=None)
        r = float(np.sum((X / colscale @ coef - fp) ** 2))
        if best is None or r < best[0]:
            best = (r, np.append(coef / colscale, vs_scale), float(np.linalg.cond(X / colscale)))
    return best[1], best[2]


def first_guess(cfg: Config, logs: list[Log]) -> Guess:
    """theta from the regressions (1 for what the logs do not cover), clipped to the fit's bounds."""
    theta = np.ones(N_PARAMS)
    vc = mc = float("nan")
    valve_logs = [lg for lg in logs if lg.kind == "valve"]
    motion_logs = [lg for lg in logs if lg.kind == "motion"]
    if valve_logs:
        (k, d1, d2), vc = valve_regression(cfg, valve_logs)
        theta[[I_C, I_D1, I_D2]] = k, d1, d2
    if motion_logs:
        est, mc = motion_regression(cfg, motion_logs, theta)
        theta[[I_M, I_G, I_FC, I_FS, I_FV, I_VS]] = est
    theta[I_B] = 1.0
    return Guess(theta=np.clip(theta, 0.2, 5.0), valve_condition=vc, motion_condition=mc)
