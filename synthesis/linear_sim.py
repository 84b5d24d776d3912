"""Linear closed-loop simulation of the GPC on its own discrete CARIMA model, in SI units.

The plant is ``A(z^-1) y(t) = z^-d B(z^-1) u(t-1)`` (eq. 27, noise-free) with
``y = y_scale * theta`` [m] and ``u = u_scale * yref`` [N]; the controller is one of

* "safe": :class:`synthesis.gpc.FixedLaw` safe form (what the firmware runs);
* "naive": the same law as ``R du = T w - S theta`` on absolute positions;
* "direct": ``du(t) = K (w - f)`` with the free response f of eq. (34) from the I/O history.

:func:`pulse_response` runs the +/-15 deg pulse of the paper's Fig. 6 and measures each edge:
rise time (10-90 %), 2 % settling time and overshoot, as defined in
:mod:`pneucascade.step_response`, and the steady-state error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from pneucascade.step_response import step_response

from .gpc import FixedLaw, GpcDesign

Controller = Literal["safe", "naive", "direct"]


@dataclass(frozen=True)
class Run:
    """One closed-loop run: time [s], reference and load coordinate (load unit), yref (ref unit)."""

    t: np.ndarray
    reference: np.ndarray
    theta: np.ndarray
    yref: np.ndarray


@dataclass(frozen=True)
class EdgeMetrics:
    """Response to one reference step of size ``step`` (load unit) at ``t_step`` [s].

    ``rise_time_s``, ``settling_time_s``, ``overshoot_pct`` as in :mod:`pneucascade.step_response`
    (a response that never rises or settles gives ``math.inf``); ``steady_state_error`` =
    reference - output at the end of the segment (load unit).
    """

    t_step: float
    step: float
    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float
    steady_state_error: float


@dataclass(frozen=True)
class PulseResult:
    run: Run
    edges: tuple[EdgeMetrics, ...]
    peak_yref: float

    def summary(self) -> str:
        unit = "deg"
        lines = []
        for e in self.edges:
            lines.append(f"  step {math.degrees(e.step):+.1f} {unit} at {e.t_step:.3f} s: rise {e.rise_time_s * 1e3:.1f} ms, "
                         f"settle(2 %) {e.settling_time_s * 1e3:.1f} ms, overshoot {e.overshoot_pct:.2f} %, "
                         f"ss error {math.degrees(e.steady_state_error):.2e} {unit}")
        lines.append(f"  peak |yref| = {self.peak_yref:.4g}")
        return "\n".join(lines)


def pulse_reference(Ts: float, amplitude: float = math.radians(15.0), hold_s: float = 1.0,
                    t0_s: float = 0.1) -> np.ndarray:
    """0, then +amplitude from ``t0_s`` for ``hold_s``, then -amplitude for ``hold_s`` (load unit)."""
    n = int(round((t0_s + 2 * hold_s) / Ts)) + 1
    t = np.arange(n) * Ts
    w = np.zeros(n)
    w[t >= t0_s - 1e-12] = amplitude
    w[t >= t0_s + hold_s - 1e-12] = -amplitude
    return w


def simulate(design: GpcDesign, reference: np.ndarray, *, controller: Controller = "safe",
             preview: bool = False, dtype: type = np.float64, theta0: float = 0.0) -> Run:
    """Close the loop on the CARIMA model for ``len(reference)`` samples.

    Parameters
    ----------
    reference:
        ``w(t)`` per sample, load unit. With ``preview`` the controller sees
        ``w(t+N1..t+N2)`` (held at the last value past the end); without, ``w(t)`` only.
    dtype:
        Controller arithmetic (safe/naive only); the plant always runs in float64.
    theta0:
        Initial rest position (load unit); the reference is taken relative to nothing: pass
        ``theta0 + pulse`` to run around an operating point.
    """
    ref = np.asarray(reference, dtype=float)
    n = len(ref)
    A, B, d = design.A, design.B, design.d
    na, nb = len(A) - 1, len(B) - 1
    ys, us = design.y_scale, design.u_scale
    y_hist = np.full(na + 1, ys * theta0)          # y(t), y(t-1), ..., y(t-na)  [m]
    u_hist = np.zeros(nb + d + 1)                  # u(t-1), ..., u(t-1-nb-d)    [N]
    du_hist = np.zeros(nb + d)                     # du(t-1), ..., du(t-nb-d)    [N]
    law = FixedLaw(design, form=controller, dtype=dtype, theta0=theta0) if controller != "direct" else None
    padded = np.concatenate([ref, np.full(design.N2, ref[-1])])
    theta = np.empty(n)
    yref = np.empty(n)
    u_prev = 0.0
    for t in range(n):
        # plant output at t from past inputs (eq. 27)
        y = -A[1:] @ y_hist[:na] + B @ u_hist[d:d + nb + 1]
        y_hist = np.concatenate([[y], y_hist[:na]])
        theta[t] = y / ys
        w = padded[t + design.N1:t + design.N2 + 1] if preview else padded[t]
        if law is not None:
            yref[t] = law.step(theta[t], w)
            u = us * yref[t]
        else:
            f = design.free_response(y_hist, du_hist)
            u = u_prev + design.move(ys * np.asarray(w), f)
            yref[t] = u / us
        du_hist = np.concatenate([[u - u_prev], du_hist[:-1]]) if du_hist.size else du_hist
        u_hist = np.concatenate([[u], u_hist[:-1]])
        u_prev = u
    return Run(t=np.arange(n) * design.Ts, reference=ref, theta=theta, yref=yref)


def edge_metrics(t: np.ndarray, y: np.ndarray, i_start: int, i_step: int, i_end: int,
                 y_from: float, y_to: float) -> EdgeMetrics:
    """Metrics of the response ``y[i_start:i_end]`` to a step from ``y_from`` to ``y_to`` at
    ``t[i_step]`` (``i_start < i_step`` when a previewing controller moves before the step);
    definitions: :mod:`pneucascade.step_response`."""
    r = step_response(t[i_start:i_end], y[i_start:i_end], float(t[i_step]), y_from, y_to)
    return EdgeMetrics(t_step=float(t[i_step]), step=float(y_to - y_from), rise_time_s=r.rise_time_s,
                       settling_time_s=r.settling_time_s, overshoot_pct=r.overshoot_pct,
                       steady_state_error=r.final_error)


def pulse_response(design: GpcDesign, amplitude: float = math.radians(15.0), hold_s: float = 1.0, *,
                   controller: Controller = "safe", preview: bool = False,
                   dtype: type = np.float64) -> PulseResult:
    """Run the +/-``amplitude`` pulse (load unit) and measure both edges."""
    w = pulse_reference(design.Ts, amplitude, hold_s)
    run = simulate(design, w, controller=controller, preview=preview, dtype=dtype)
    changes = list(np.nonzero(np.diff(w))[0] + 1)
    bounds = changes + [len(w)]
    edges = []
    for k, i0 in enumerate(changes):
        start = max(i0 - design.N2, bounds[k - 1] if k else 0) if preview else i0
        end = bounds[k + 1] - design.N2 if preview and k + 1 < len(changes) else bounds[k + 1]
        edges.append(edge_metrics(run.t, run.theta, start, i0, end, float(w[i0 - 1]), float(w[i0])))
    return PulseResult(run=run, edges=tuple(edges), peak_yref=float(np.max(np.abs(run.yref))))
