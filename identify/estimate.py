"""The identification, named: logs -> regressions -> simulation-error fits -> identifiability
-> validation (``pneucascade identify``).

Groups: the blocked-piston logs determine the valve and the dead volumes
(:func:`identify.model.pneumatic_ode`), the motion logs the mass, gravity and friction
(:func:`identify.model.mechanical_ode`). A parameter is *determined* when its group has logs,
its relative standard deviation is below :data:`MAX_REL_STD` and the fit converged; otherwise
the config's value is kept and the reason names the experiment that would determine it.
Validation: the full model (:func:`identify.model.build_ode`) run free on a motion log, or the
last part of one, that the fit did not see.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.signal import savgol_filter

from pneucascade.config import Config

from . import fit as fitmod
from .logs import Log
from .model import (I_B, I_BW, I_C, I_D1, I_D2, I_FC, I_FS, I_FV, I_G, I_M, I_VS, N_PARAMS, build_ode,
                    mechanical_ode,
                    n_states, parameters, pneumatic_ode)
from .regress import WINDOW, first_guess, load_to_s, spool_response

MAX_REL_STD = 0.5          # a relative std above this: not determined by the logs
VALID_FRACTION = 0.3       # with one motion log, its last 30 % validates
FIT_BUDGET_SAMPLES = 6000  # the load fit sees at most this many motion samples (windows, see _fit_windows)
FIT_WINDOW_SAMPLES = 1500  # a window of a long motion log: 1.5 s at 1 kHz (a drift reversal or more)
VALVE_GROUP = (I_C, I_B, I_D1, I_D2, I_BW)
MOTION_GROUP = (I_M, I_G, I_FC, I_FS, I_FV, I_VS)


@dataclass(frozen=True)
class Estimate:
    key: str
    value: float
    std: float
    unit: str
    determined: bool
    sources: tuple[str, ...]
    note: str = ""


@dataclass(frozen=True)
class Identification:
    """Everything ``identify`` reports: per-parameter estimates, theta, the fits and the validation."""

    estimates: tuple[Estimate, ...]
    theta: np.ndarray
    fit: dict = field(default_factory=dict)
    validation: dict = field(default_factory=dict)


def _valve_segments(cfg: Config, logs: list[Log]) -> list[fitmod.Segment]:
    segs = []
    n_sp = n_states(cfg) - 4
    for log in logs:
        ts = log.sample_time_s
        u = log.valve_V - cfg.valve.neutral_voltage_V
        spool = spool_response(cfg, u, ts)           # the states' first guess: the config's spool model
        s_b = np.full(log.n, float(np.mean(load_to_s(cfg, log.position))))
        W = np.vstack([u, s_b, np.zeros(log.n)])
        Y = np.vstack([log.p1_Pa, log.p2_Pa])
        sig = np.array([fitmod_noise(log.p1_Pa), fitmod_noise(log.p2_Pa)])
        X0 = np.vstack([savgol_filter(log.p1_Pa, WINDOW, 3), savgol_filter(log.p2_Pa, WINDOW, 3), spool]
                       + ([np.gradient(spool, ts)] if n_sp == 2 else []))
        segs.append(fitmod.Segment(W=W, Y=Y, C=np.hstack([np.eye(2), np.zeros((2, n_sp))]), sigma=sig, X0=X0,
                                   sample_time_s=ts))
    return segs


def fitmod_noise(p: np.ndarray) -> float:
    """White-noise std [Pa] of a logged pressure: 1.4826 MAD of the second difference / sqrt(6)."""
    d2 = np.diff(p, 2)
    return max(1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / math.sqrt(6.0), 1.0)


def _load_gain(cfg: Config) -> float:
    return 1.0 / cfg.arm.pulley_radius_m if cfg.arm.type == "rotary" else 1.0


def _motion_segment(cfg: Config, log: Log, rows: slice) -> fitmod.Segment:
    ts = log.sample_time_s
    s = load_to_s(cfg, log.position)
    w = 4 * WINDOW + 1
    X0 = np.vstack([savgol_filter(s, w, 3), savgol_filter(s, w, 3, deriv=1, delta=ts)])[:, rows]
    # raw pressures at the samples (150 Pa of noise is 0.1 N of force), interpolated within a sample
    W = np.vstack([log.p1_Pa, log.p2_Pa])[:, rows]
    Y = log.position[rows][None, :]
    sig = np.array([cfg.sensors.encoder_resolution / math.sqrt(12.0)])
    return fitmod.Segment(W=W, Y=Y, C=np.array([[_load_gain(cfg), 0.0]]), sigma=sig, X0=X0, sample_time_s=ts)


def _split_motion(logs: list[Log]) -> tuple[list[tuple[Log, slice]], tuple[Log, slice] | None]:
    """(fit pieces, validation piece): the last motion log validates when there are two or more,
    else the last :data:`VALID_FRACTION` of the only one."""
    if not logs:
        return [], None
    if len(logs) >= 2:
        return [(lg, slice(0, lg.n)) for lg in logs[:-1]], (logs[-1], slice(0, logs[-1].n))
    lg = logs[0]
    cut = int(round((1 - VALID_FRACTION) * lg.n))
    return [(lg, slice(0, cut))], (lg, slice(cut, lg.n))


def _velocity_gap_std(cfg: Config, logs: list[Log], mass_kg: float, K: int) -> np.ndarray:
    """The process noise of the load fit per shooting interval, ``[0 m, sigma_v m/s]``.

    The load fit is driven by the logged pressures, whose noise (std ``sigma_p``, from each log's
    second differences) is a force ``A1 n1 - A2 n2`` on the load: a white acceleration noise that
    the fit's ODE integrates as if it were force. Over an interval of ``K`` samples, inputs
    interpolated linearly within a sample, the velocity gathers ``h sigma_F sqrt(K - 1/2) / M`` of
    it (``h`` the sample time); the position, a thousandth of an encoder count, is kept exactly
    continuous. With exact continuity instead, that noise, integrated over the whole segment, is
    part of the simulation error: an errors-in-variables bias that grew with the segment's length
    (docs/identification.md, the Stribeck velocity)."""
    a1, a2 = cfg.cylinder.area_1_m2, cfg.cylinder.area_2_m2
    sig_f = float(np.mean([math.hypot(a1 * fitmod_noise(lg.p1_Pa), a2 * fitmod_noise(lg.p2_Pa)) for lg in logs]))
    ts = logs[0].sample_time_s
    return np.array([0.0, ts * sig_f * math.sqrt(K - 0.5) / mass_kg])


def _converged(status: str) -> bool:
    return status.startswith("Solve_Succeeded") or "Acceptable" in status


def _fit_windows(pieces: list[tuple[Log, slice]], budget: int = FIT_BUDGET_SAMPLES,
                 window: int = FIT_WINDOW_SAMPLES) -> list[tuple[Log, slice]]:
    """The motion data the simulation-error fit sees: ``pieces`` as they are when they hold at
    most ``budget`` samples, else ``budget // window`` windows of ``window`` samples spread evenly
    over them (each piece gets windows in proportion to its length, evenly spaced within it).

    The fit's cost is linear in its samples (RK4 and its sensitivities over each one); a few
    seconds of motion determine the load's parameters (docs/identification.md, Speed), and the
    regressions and the validation still see every sample."""
    total = sum(r.stop - r.start for _, r in pieces)
    if total <= budget:
        return pieces
    n_win = max(budget // window, 1)
    lengths = np.array([r.stop - r.start for _, r in pieces], dtype=float)
    share = np.floor(n_win * lengths / lengths.sum()).astype(int)
    for i in np.argsort(-(n_win * lengths / lengths.sum() - share))[: n_win - int(share.sum())]:
        share[i] += 1
    out = []
    for (lg, r), m in zip(pieces, share):
        if m == 0 or r.stop - r.start < window:
            continue
        for a in np.linspace(r.start, r.stop - window, m).round().astype(int):
            out.append((lg, slice(int(a), int(a) + window)))
    # every piece shorter than a window (many short motion logs): no window fits, the fit sees them all
    return out or pieces


def identify(cfg: Config, logs: list[Log], K: int = 10, substeps: int = 2, valve_substeps: int = 1) -> Identification:
    """Identify the parameters of :func:`identify.model.parameters` from ``logs``. RK4 steps per
    sample: ``valve_substeps`` in the chambers' fit, ``substeps`` in the load's (its friction at
    rest, slope ``Fs / v_eps``, needs h <= 0.5 ms for RK4 to stay stable)."""
    params = parameters(cfg)
    valve_logs = [lg for lg in logs if lg.kind == "valve"]
    motion_logs = [lg for lg in logs if lg.kind == "motion"]
    fit_pieces, valid = _split_motion(motion_logs)
    guess = first_guess(cfg, valve_logs + [lg for lg, _ in fit_pieces])
    theta = guess.theta.copy()
    reasons: dict[int, str] = {}
    sources: dict[int, tuple[str, ...]] = {}
    std = np.zeros(N_PARAMS)
    fits: dict = {"first_guess_theta": guess.theta.tolist(), "valve_regression_condition": guess.valve_condition,
                  "motion_regression_condition": guess.motion_condition}
    lower, upper = np.full(N_PARAMS, fitmod.THETA_BOUNDS[0]), np.full(N_PARAMS, fitmod.THETA_BOUNDS[1])
    b0 = params[I_B].nominal
    lower[I_B], upper[I_B] = 0.05 / b0, min(0.95, cfg.valve.laminar_pressure_ratio - 0.02) / b0
    positions = {round(float(np.mean(load_to_s(cfg, lg.position))), 4) for lg in valve_logs}
    if not valve_logs:
        for i in VALVE_GROUP:
            reasons[i] = "no blocked-piston log: run `pneucascade experiment CONFIG --kind valve`"
    else:
        free = np.zeros(N_PARAMS, dtype=bool)
        free[list(VALVE_GROUP)] = True
        if len(positions) < 2:
            free[[I_C, I_D1, I_D2]] = False
            for i in (I_C, I_D1, I_D2):
                reasons[i] = ("blocked at one position only, where just conductance/volume shows: block the "
                              "piston at a second position (experiment --kind valve, # blocked_positions_m)")
            theta[[I_C, I_D1, I_D2]] = 1.0
        x_scale = np.array([1e5, 1e5, 1.0, 2.0 * math.pi * cfg.valve.spool_bandwidth_Hz][: n_states(cfg) - 2])
        r = fitmod.fit(pneumatic_ode(cfg), _valve_segments(cfg, valve_logs), theta, free, lower, upper, x_scale,
                       K=K, substeps=valve_substeps, held=(0,))
        theta = np.where(free, r.theta, theta)
        std = np.where(free, np.sqrt(np.abs(np.diag(r.covariance))), std)
        fits["valve"] = {"logs": [lg.name for lg in valve_logs], "rms_p1_Pa": float(r.rms[0]),
                         "rms_p2_Pa": float(r.rms[1]), "status": r.status, "iterations": r.iterations,
                         "fisher_condition": r.fisher_condition, "residuals": r.n_residuals}
        for i in np.flatnonzero(free):
            sources[i] = tuple(lg.name for lg in valve_logs)
            if not _converged(r.status):
                reasons[i] = f"the valve fit did not converge ({r.status})"
    if not fit_pieces:
        for i in MOTION_GROUP:
            reasons[i] = ("no log with motion (each log's position stays within a few encoder counts): run "
                          "`pneucascade experiment CONFIG --kind motion` (or closed-loop)")
    else:
        free = np.zeros(N_PARAMS, dtype=bool)
        free[list(MOTION_GROUP)] = True
        windows = _fit_windows(fit_pieces)
        segs = [_motion_segment(cfg, lg, rows) for lg, rows in windows]
        fs_ge_fc = (lambda th: th[I_FS] * params[I_FS].nominal - th[I_FC] * params[I_FC].nominal, 0.0, np.inf)
        ode = mechanical_ode(cfg)

        def load_fit(segments, th0):
            return fitmod.fit(ode, segments, th0, free, lower, upper, np.array([0.1, 0.1]), constraints=[fs_ge_fc],
                              K=K, substeps=substeps, gap_std=_velocity_gap_std(cfg, [lg for lg, _ in windows],
                                                                                th0[I_M] * params[I_M].nominal, K))

        # a pre-fit on the first window from two starts: the regression's guess and the config's
        # Stribeck curve (the regression scans v_s on a coarse grid; the cost has local minima along
        # the Fs - v_s ridge); the converged one of lower cost starts the fit over all the windows
        lg0, r0 = windows[0]
        pre_seg = [_motion_segment(cfg, lg0, slice(r0.start, min(r0.stop, r0.start + FIT_WINDOW_SAMPLES)))]
        starts = [theta, np.where(np.isin(np.arange(N_PARAMS), [I_FS, I_VS]),
                                  np.maximum(theta[I_FC], 1.0) * np.isin(np.arange(N_PARAMS), [I_FS]) + 1.0 *
                                  np.isin(np.arange(N_PARAMS), [I_VS]), theta)]
        runs = [load_fit(pre_seg, th0) for th0 in starts]
        pre = min([x for x in runs if _converged(x.status)] or runs, key=lambda x: x.cost)   # converged first
        r = load_fit(segs, np.where(free, pre.theta, theta))
        fits["motion_prefit"] = {"samples": pre_seg[0].Y.shape[1], "starts_cost": [x.cost for x in runs],
                                 "starts_iterations": [x.iterations for x in runs]}
        theta = np.where(free, r.theta, theta)
        std = np.where(free, np.sqrt(np.abs(np.diag(r.covariance))), std)
        fits["motion"] = {"logs": [lg.name for lg, _ in fit_pieces], "rms_position": float(r.rms[0]),
                          "status": r.status, "iterations": r.iterations, "fisher_condition": r.fisher_condition,
                          "residuals": r.n_residuals, "windows": [[lg.name, rw.start, rw.stop] for lg, rw in windows]}
        for i in np.flatnonzero(free):
            sources[i] = tuple(lg.name for lg, _ in fit_pieces)
            if not _converged(r.status):
                reasons[i] = f"the motion fit did not converge ({r.status})"
    for i in range(N_PARAMS):
        if i not in reasons and theta[i] > 0 and std[i] / theta[i] > MAX_REL_STD:
            reasons[i] = (f"relative std {std[i] / theta[i]:.3g} > {MAX_REL_STD:g}: the logs do not determine it "
                          + ("(a motion log with slow reversals through zero velocity would)" if i in MOTION_GROUP
                             else "(blocked logs at two positions with small openings would)"))
    final = np.where([i in reasons for i in range(N_PARAMS)], 1.0, theta)
    estimates = tuple(
        Estimate(key=p.key, value=float(final[i] * p.nominal), std=float(std[i] * p.nominal) if i not in reasons else
                 math.nan, unit=p.unit, determined=i not in reasons, sources=sources.get(i, ()),
                 note=reasons.get(i, "")) for i, p in enumerate(params))
    validation = validate(cfg, valid, final) if valid is not None else {
        "note": "no motion log: nothing to run free"}
    return Identification(estimates=estimates, theta=final, fit=fits, validation=validation)


def free_run(cfg: Config, log: Log, rows: slice, theta: np.ndarray, substeps: int = 4) -> np.ndarray:
    """The full model run free over ``rows`` of ``log`` from the log's smoothed state at the first
    row, driven by the logged voltage: the position [load unit] and both pressures [Pa abs] at each
    row (3 x n). A blocked log (kind "valve") runs with the piston clamped at its mean position."""
    ts = log.sample_time_s
    blocked = log.kind == "valve"
    s = load_to_s(cfg, log.position)
    w = 4 * WINDOW + 1
    sm, v = savgol_filter(s, w, 3), savgol_filter(s, w, 3, deriv=1, delta=ts)
    if blocked:
        sm, v = np.full(log.n, float(np.mean(s))), np.zeros(log.n)
    p1, p2 = savgol_filter(log.p1_Pa, WINDOW, 3), savgol_filter(log.p2_Pa, WINDOW, 3)
    u = log.valve_V - cfg.valve.neutral_voltage_V
    spool = spool_response(cfg, u, ts)
    k0 = rows.start
    x0 = [sm[k0], v[k0], p1[k0], p2[k0], spool[k0]] + ([float(np.gradient(spool, ts)[k0])] if n_states(cfg) == 6 else [])
    ode = build_ode(cfg, blocked)
    xs, us = ca.SX.sym("x", n_states(cfg)), ca.SX.sym("u")
    h = ts / substeps
    y = xs
    for _ in range(substeps):
        k1 = ode(y, us, theta)
        k2 = ode(y + h / 2 * k1, us, theta)
        k3 = ode(y + h / 2 * k2, us, theta)
        k4 = ode(y + h * k3, us, theta)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    n = rows.stop - k0
    step = ca.Function("step", [xs, us], [y]).mapaccum(n - 1)
    traj = np.hstack([np.array(x0)[:, None], np.asarray(step(np.array(x0), u[k0: rows.stop - 1].reshape(1, -1)))])
    return np.vstack([traj[0] * _load_gain(cfg), traj[2], traj[3]])


def simulate_free(cfg: Config, log: Log, rows: slice, theta: np.ndarray, substeps: int = 4) -> np.ndarray:
    """The position [load unit] of :func:`free_run` at each row."""
    return free_run(cfg, log, rows, theta, substeps)[0]


def validate(cfg: Config, piece: tuple[Log, slice], theta: np.ndarray) -> dict:
    """Free-run error of the identified model on a held-out log or segment."""
    log, rows = piece
    pos = simulate_free(cfg, log, rows, theta)
    err = pos - log.position[rows]
    rms = float(np.sqrt(np.mean(err**2)))
    out = {"log": log.name, "rows": [rows.start, rows.stop], "duration_s": (rows.stop - rows.start) * log.sample_time_s,
           "rms_position": rms, "max_position": float(np.max(np.abs(err)))}
    if cfg.arm.type == "rotary":
        out["rms_position_deg"] = math.degrees(rms)
    return out
