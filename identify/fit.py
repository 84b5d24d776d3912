"""The simulation-error fits: multiple shooting on the CasADi model, IPOPT through ``nlpsol``.

Two output-error problems, each on the model/ expressions of :mod:`identify.model`:

* the chambers (``pneumatic_ode``, states p1, p2) over the blocked-piston logs, driven by the
  spool (the config's spool model run on the logged voltage) and the clamp position;
* the load (``mechanical_ode``, states s, sdot) over the motion logs, driven by the logged
  pressures (Savitzky-Golay smoothed: the sensors' noise is 0.1 N of force, the encoder 0.1 mm).

Decision variables: the group's free multipliers ``theta`` and, per log, the state at every
shooting node (every ``K`` samples), scaled to O(1). Between nodes the ODE is integrated by RK4
(``substeps`` per sample) with the inputs held per sample; each interval's end must equal the
next node (continuity). The cost is half the sum of squared residuals divided by the noise
levels (pressures: from the logs' second differences; position: the encoder's ``q / sqrt(12)``).
A state given a process-noise std (``gap_std``) is continuous in the least-squares sense instead:
its gaps, divided by that std, join the residuals (the load fit's velocity, whose driving
pressures are noisy: :func:`identify.estimate._velocity_gap_std`).
IPOPT gets the Gauss-Newton Hessian ``J'J`` (option ``hess_lag``): for a least-squares cost it
converges like the exact one near the optimum at the cost of one Jacobian.

Uncertainty: with ``J`` the residuals' Jacobian and ``G`` the continuity constraints' Jacobian,
the covariance of the variables is the top-left block of ``[[J'J, G'], [G, 0]]^-1`` (a sparse
solve for the theta columns), times the residual variance ``RSS / (N - n_free)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .model import interval_function

THETA_BOUNDS = (0.2, 5.0)


@dataclass(frozen=True)
class Segment:
    """One log as the fit sees it: inputs ``W`` (nw x n, held per sample), measured outputs ``Y``
    (ny x n, ``y = C x``), their noise levels ``sigma`` (ny), a first guess of the states
    ``X0`` (nx x n) and the sample time [s]."""

    W: np.ndarray
    Y: np.ndarray
    C: np.ndarray
    sigma: np.ndarray
    X0: np.ndarray
    sample_time_s: float


@dataclass(frozen=True)
class FitResult:
    """theta at the optimum (all entries; fixed ones as given), the covariance of the free ones
    (full size, zero rows for fixed entries), the scale-free condition number of their Fisher
    information, the residual RMS per output (in the outputs' units), IPOPT's status."""

    theta: np.ndarray
    covariance: np.ndarray
    fisher_condition: float
    rms: np.ndarray
    status: str
    iterations: int
    n_residuals: int
    cost: float = float("nan")      # 0.5 sum of squared normalised residuals at the optimum


def fit(ode: ca.Function, segments: list[Segment], theta0: np.ndarray, free: np.ndarray,
        lower: np.ndarray, upper: np.ndarray, x_scale: np.ndarray, constraints=(), K: int = 10,
        substeps: int = 1, max_iter: int = 60, gap_std: np.ndarray | None = None,
        held: tuple[int, ...] = ()) -> FitResult:
    """Minimise the simulation error of ``ode(x, w, theta)`` over ``segments``.

    ``free`` marks the estimated entries of ``theta`` (bounds ``lower``, ``upper``); ``x_scale``
    scales the states; ``constraints`` is a list of ``(fn(theta) -> expr, lb, ub)``. ``gap_std``
    (nx, in the states' units; 0 = exact continuity): the std of the process noise a shooting
    interval accumulates per state. A state with a positive entry is continuous only in the least
    squares sense: its gap divided by ``gap_std`` joins the residuals (the noise of measured inputs
    acts as process noise; module docstring of :mod:`identify.estimate`). ``held``: the input rows
    held over each sample (:func:`identify.model.interval_function`)."""
    n_th = theta0.size
    idx = np.flatnonzero(free)
    tf = ca.MX.sym("theta", idx.size)
    theta = ca.MX(ca.DM(theta0))
    for j, i in enumerate(idx):
        theta[int(i)] = tf[j]
    xs = ca.DM(x_scale)
    w, w0, lbw, ubw = [tf], [theta0[idx]], [lower[idx]], [upper[idx]]
    res, gaps, soft_res = [], [], []
    gstd = np.zeros(x_scale.size) if gap_std is None else np.asarray(gap_std, dtype=float) / x_scale
    hard, soft = [int(i) for i in np.flatnonzero(gstd <= 0)], [int(i) for i in np.flatnonzero(gstd > 0)]
    for seg in segments:
        n = seg.Y.shape[1]
        J = (n - 1) // K
        F = interval_function(ode, K, seg.sample_time_s, substeps, held).map(J, "serial")
        X = ca.MX.sym("X", ode.size1_in(0), J + 1)
        w.append(ca.vec(X))
        w0.append((seg.X0[:, : J * K + 1: K] / x_scale[:, None]).ravel(order="F"))
        lbw.append(np.full(X.numel(), -np.inf))
        ubw.append(np.full(X.numel(), np.inf))
        Xp = X * xs
        # map stacks the calls' inputs side by side: interval j gets the inputs at samples jK .. jK+K
        Wj = np.hstack([seg.W[:, j * K: j * K + K + 1] for j in range(J)])
        pred = F(Xp[:, :J], ca.DM(Wj), ca.repmat(theta, 1, J))   # nx x (K J)
        gap = (pred[:, K - 1::K] - Xp[:, 1:]) / xs
        gaps.append(ca.vec(gap[hard, :]))
        if soft:
            soft_res.append(ca.vec(gap[soft, :] / ca.DM(gstd[soft])))
        allx = ca.horzcat(Xp[:, 0], pred)
        y = ca.mtimes(ca.DM(seg.C), allx)
        res.append(ca.vec((y - ca.DM(seg.Y[:, : J * K + 1])) / ca.DM(seg.sigma)))
    r = ca.vertcat(*res, *soft_res)     # the outputs' residuals first (_rms_per_output reads them)
    g0 = ca.vertcat(*gaps)
    g, lbg, ubg = [g0], [np.zeros(g0.numel())], [np.zeros(g0.numel())]
    for fn, lo, hi in constraints:
        g.append(fn(theta))
        lbg.append(np.atleast_1d(lo))
        ubg.append(np.atleast_1d(hi))
    wv = ca.vertcat(*w)
    gv = ca.vertcat(*g)
    Jr = ca.jacobian(r, wv)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", gv.numel())
    hess = ca.Function("gn", [wv, ca.MX.sym("p", 0), lam_f, lam_g], [ca.triu(lam_f * ca.mtimes(Jr.T, Jr))],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    nlp = {"x": wv, "f": 0.5 * ca.sumsqr(r), "g": gv}
    opts = {"ipopt": {"print_level": 0, "sb": "yes", "max_iter": max_iter, "tol": 1e-8, "acceptable_tol": 1e-5,
                      "acceptable_iter": 5}, "print_time": False, "hess_lag": hess}
    solver = ca.nlpsol("ident", "ipopt", nlp, opts)
    sol = solver(x0=np.concatenate(w0), lbx=np.concatenate(lbw), ubx=np.concatenate(ubw),
                 lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    stats = solver.stats()
    wopt = np.asarray(sol["x"]).ravel()
    th = np.array(theta0, dtype=float)
    th[idx] = wopt[: idx.size]
    rv, Jv, Gv = ca.Function("rj", [wv], [r, Jr, ca.jacobian(g0, wv)])(wopt)
    rv = np.asarray(rv).ravel()
    cov, cond = _covariance(Jv.sparse(), Gv.sparse(), idx.size, rv)
    cov_full = np.zeros((n_th, n_th))
    cov_full[np.ix_(idx, idx)] = cov
    rms = _rms_per_output(rv, segments, K)
    return FitResult(theta=th, covariance=cov_full, fisher_condition=cond, rms=rms,
                     status=str(stats["return_status"]), iterations=int(stats["iter_count"]), n_residuals=rv.size,
                     cost=0.5 * float(rv @ rv))


def _rms_per_output(rv: np.ndarray, segments: list[Segment], K: int) -> np.ndarray:
    acc, off = [], 0
    for seg in segments:
        m = ((seg.Y.shape[1] - 1) // K) * K + 1
        ny = seg.Y.shape[0]
        block = rv[off: off + ny * m].reshape(m, ny) * seg.sigma[None, :]
        acc.append(block)
        off += ny * m
    return np.sqrt(np.mean(np.vstack(acc) ** 2, axis=0))


def _covariance(J: sp.csc_matrix, G: sp.csc_matrix, n_theta: int, r: np.ndarray):
    """Gauss-Newton covariance of the first ``n_theta`` variables and the condition number of
    their Fisher information, scaled to unit diagonal (module docstring)."""
    n, m = J.shape[1], G.shape[0]
    H = (J.T @ J).tocsc()
    KKT = sp.bmat([[H, G.T], [G, None]], format="csc")
    rhs = np.zeros((n + m, n_theta))
    rhs[np.arange(n_theta), np.arange(n_theta)] = 1.0
    try:
        sol = spla.splu(KKT).solve(rhs)
    except RuntimeError:          # singular: some direction is not determined at all
        return np.full((n_theta, n_theta), np.inf), np.inf
    cov = sol[:n_theta, :]
    cov = 0.5 * (cov + cov.T) * float(r @ r) / max(r.size - n_theta, 1)
    d = np.sqrt(np.abs(np.diag(cov)))
    if not np.all(np.isfinite(d)) or np.any(d == 0):
        return cov, np.inf
    return cov, float(np.linalg.cond(np.linalg.inv(cov / np.outer(d, d))))
