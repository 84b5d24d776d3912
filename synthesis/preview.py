"""Two-degree-of-freedom GPC: a robust feedback with preview weights matched to the told load.

The firmware's GPC recurrence (synthesis/gpc.py, safe form) is

    dyref(t) = sum_j kw_j w(t+j) - ke_sum theta(t) - sum_k c_k dtheta_f(t-k) - sum_i r_i dyref_f(t-i)

The feedback (``ke_sum``, ``c``, ``r``, the observer polynomial) and the preview weights ``kw``
need not come from the same design. A GPC designed for a heavier load than the one it moves
stays damped over a range of untold loads (``controller.gpc.robust_payload_kg``), but its
preview, designed for that heavier load, over-drives the lighter arm it actually moves: the
tracking of a smooth reference suffers. Here the feedback is kept and the preview weights are
chosen again, for the model of the load that the controller is told (the "matched" preview):

    minimise   sum_refs  |Y_r kw - target_r|^2  +  rho |D_r kw|^2      subject to  sum kw = ke_sum

``Y_r`` holds, column by column, the closed-loop output of the told model when only
``w(t+j)`` drives the loop (the loop is linear, so the output is ``Y_r kw``), ``D_r`` the same
for the increments of the inner reference, ``dyref``. The constraint keeps the steady state
(``theta = w`` at rest) and the feedback unchanged. The references are the paper's pulse (target:
the step smoothed by a centred Gaussian of ``controller.gpc.preview_smoothing_s``, so that the
corner is rounded, not overshot)
and its chirp (target: the chirp itself). ``rho`` is scaled so that the increments cost what
they cost in the GPC's own cost, ``lambda / delta`` in model units.

Units: ``theta`` and ``w`` in the load unit, ``dyref`` in the reference unit (Pa or N); the
CARIMA model (``A``, ``B`` ascending in z^-1) in m and N, as in synthesis/cascade.py.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .gpc import GpcDesign, smoothed_preview


def _injection_response(feedback: GpcDesign, plant: GpcDesign, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop of ``plant``'s CARIMA model with ``feedback``'s safe-form feedback, driven by a
    unit impulse added to ``dyref(0)`` [ref unit]: returns theta (load unit) and dyref (ref unit),
    ``n`` samples each. The loop is the firmware's recurrence with every preview weight zero."""
    A, B, d = plant.A, plant.B, plant.d
    na, nb = len(A) - 1, len(B) - 1
    ys, us = plant.y_scale, plant.u_scale
    t_f = np.asarray(feedback.t_filter[1:], dtype=float)
    c, r = np.asarray(feedback.c_dy, dtype=float), np.asarray(feedback.r, dtype=float)
    y_hist = np.zeros(na + 1)
    u_hist = np.zeros(nb + d + 1)
    dth_f = np.zeros(max(len(c), len(t_f) + 1))
    dyr_f = np.zeros(max(len(r), len(t_f), 1))
    theta_prev, yref = 0.0, 0.0
    theta_out, dyref_out = np.empty(n), np.empty(n)
    for t in range(n):
        y = -A[1:] @ y_hist[:na] + B @ u_hist[d:d + nb + 1]
        y_hist = np.concatenate([[y], y_hist[:na]])
        theta = y / ys
        dth = theta - theta_prev
        if len(t_f):
            dth -= t_f @ dth_f[:len(t_f)]
        dth_f = np.concatenate([[dth], dth_f[:-1]])
        du = (1.0 if t == 0 else 0.0) - feedback.ke_sum * theta - c @ dth_f[:len(c)] - r @ dyr_f[:len(r)]
        du_f = du - (t_f @ dyr_f[:len(t_f)] if len(t_f) else 0.0)
        dyr_f = np.concatenate([[du_f], dyr_f[:-1]])
        theta_prev = theta
        yref += du
        u_hist = np.concatenate([[us * yref], u_hist[:-1]])
        theta_out[t], dyref_out[t] = theta, du
    return theta_out, dyref_out


def _columns(h: np.ndarray, w: np.ndarray, N1: int, N2: int) -> np.ndarray:
    """``Y[t, j] = sum_tau h(t - tau) w(tau + N1 + j)``, w held at its last value past the end."""
    n = len(w)
    padded = np.concatenate([w, np.full(N2 + 1, w[-1])])
    cols = []
    for j in range(N2 - N1 + 1):
        drive = padded[N1 + j:N1 + j + n]
        cols.append(np.convolve(h, drive)[:n])
    return np.stack(cols, axis=1)


def training_references(Ts: float, smoothing_s: float, chirp_weight: float = 1.0, margin_s: float = 0.2
                        ) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """(reference, target, weight) triples, load unit: a 15 deg step held 1 s, whose target is the
    step smoothed by a centred Gaussian of ``smoothing_s`` (at least one sample), weight 1, and the
    paper's 15 deg chirp from 0.2 to 2 Hz over 10 s, whose target is itself, weight
    ``chirp_weight`` (``controller.gpc.preview_chirp_weight``). Each starts after ``margin_s`` at
    rest (the chirp also ends ``margin_s`` before its window does); :func:`matched_preview` makes
    it longer than the preview horizon."""
    amp = math.radians(15.0)
    n_step = int(round((margin_s + 1.0) / Ts))
    t = np.arange(n_step) * Ts
    step = np.where(t >= margin_s - 1e-12, amp, 0.0)
    sigma = max(smoothing_s / Ts, 1.0)
    half = int(math.ceil(4.0 * sigma))
    k = np.arange(-half, half + 1)
    g = np.exp(-0.5 * (k / sigma) ** 2)
    g /= g.sum()
    step_target = np.convolve(np.concatenate([np.zeros(half), step, np.full(half, amp)]), g, mode="valid")
    n_chirp = int(round((10.0 + 2 * margin_s) / Ts))
    tc = np.arange(n_chirp) * Ts
    tau = np.clip(tc - margin_s, 0.0, 10.0)
    chirp = np.where(tc >= margin_s - 1e-12, amp * np.sin(2 * math.pi * (0.2 * tau + 1.8 * tau**2 / 20.0)), 0.0)
    return [(step, step_target, 1.0), (chirp, chirp, float(chirp_weight))]


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x = b`` by Gaussian elimination with partial pivoting, in a fixed order of operations
    (row operations are elementwise numpy, no BLAS), then one step of iterative refinement."""
    def eliminate(m: np.ndarray, v: np.ndarray) -> np.ndarray:
        m, v = m.copy(), v.copy()
        n = len(v)
        for k in range(n):
            p = k + int(np.argmax(np.abs(m[k:, k])))
            if p != k:
                m[[k, p]], v[[k, p]] = m[[p, k]], v[[p, k]]
            f = m[k + 1:, k] / m[k, k]
            m[k + 1:, k:] -= f[:, None] * m[k, k:][None, :]
            v[k + 1:] -= f * v[k]
        x = np.zeros(n)
        for k in range(n - 1, -1, -1):
            x[k] = (v[k] - float(np.sum(m[k, k + 1:] * x[k + 1:]))) / m[k, k]
        return x
    x = eliminate(a, b)
    residual = b - np.einsum("ij,j->i", a, x, optimize=False)
    return x + eliminate(a, residual)


def matched_preview(feedback: GpcDesign, told: GpcDesign, smoothing_s: float,
                    chirp_weight: float) -> GpcDesign:
    """``feedback`` with its preview weights ``ke`` chosen for ``told``'s model (module docstring).

    ``told`` is a GPC design on the model of the load the controller is told; only its CARIMA
    model and scales are used. Returns a copy of ``feedback`` whose ``ke`` sum to the same
    ``ke_sum``, so the feedback and the steady state are unchanged."""
    n_pre = feedback.N2 - feedback.N1 + 1
    # the lead-in before each reference moves is longer than the preview horizon, so that every
    # weight's early action on an edge is in the fit. With a 0.2 s lead-in (< N2 Ts = 0.25 s) the
    # weights that looked past it acted before t = 0, unseen by the fit, which put large alternating
    # pairs there (ke[39], ke[40] = +-0.38 ke_sum): a one-sample kick of dp_ref 0.2 s ahead of each
    # edge, and valve jumps (docs/design-notes.md, section 9, rung 17)
    margin_s = 0.2 + feedback.N2 * feedback.Ts
    refs = training_references(feedback.Ts, smoothing_s, chirp_weight, margin_s)
    n_max = max(len(w) for w, _, _ in refs)
    h_theta, h_dyref = _injection_response(feedback, told, n_max)
    # the increments cost what they cost in the GPC's own cost, lambda/delta in N^2 per m^2,
    # here per (ref unit)^2 against (load unit)^2
    rho = (feedback.lambda_ / feedback.delta) * (feedback.u_scale / feedback.y_scale) ** 2
    # The sums are formed by einsum and the system solved by elimination written here, not through
    # BLAS: a multithreaded matrix product may round differently from run to run, and these
    # weights are printed to the last digit in manifest.json (generate --check compares bytes).
    H = np.zeros((n_pre, n_pre))
    g = np.zeros(n_pre)
    for w, target, weight in refs:
        Y = _columns(h_theta[:len(w)], w, feedback.N1, feedback.N2)
        D = _columns(h_dyref[:len(w)], w, feedback.N1, feedback.N2)
        H += weight * (np.einsum("ti,tj->ij", Y, Y, optimize=False)
                       + rho * np.einsum("ti,tj->ij", D, D, optimize=False))
        g += weight * np.einsum("ti,t->i", Y, target, optimize=False)
    ones = np.ones(n_pre)
    kkt = np.block([[2 * H, ones[:, None]], [ones[None, :], np.zeros((1, 1))]])
    rhs = np.concatenate([2 * g, [feedback.ke_sum]])
    ke = _solve(kkt, rhs)[:n_pre]
    # the KKT solve meets the constraint to about 1e-9; make it exact (to the last bit of an exactly
    # rounded sum), so that a constant preview at the C's reference limit is not "beyond" it
    ke[-1] += feedback.ke_sum - math.fsum(ke)
    ke[-1] += feedback.ke_sum - math.fsum(ke)
    return dataclasses.replace(feedback, ke=ke)


__all__ = ["matched_preview", "training_references", "smoothed_preview"]
