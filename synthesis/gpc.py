"""Generalized Predictive Control on the CARIMA model (paper section III-C, eqs. 27-38).

Model (eq. 27, C = 1): ``A(z^-1) y(t) = z^-d B(z^-1) u(t-1)``, in the cascade model's units
(force N in, position m out; see synthesis/cascade.py). The j-step predictor comes from the
Diophantine equation ``1 = E_j(z^-1) Atilde(z^-1) + z^-j F_j(z^-1)``, ``Atilde = (1 - z^-1) A``
(eq. 29; the paper prints A_j for E_j), solved by the usual recursion in j. With
``G_j = E_j B`` (eq. 31) the predictions ``yhat(t+j), j = N1..N2`` are ``G u + f`` (eq. 34),
``u = [du(t), ..., du(t+Nu-1)]``, and the cost (eq. 28, constant weights)
``delta |G u + f - w|^2 + lambda |u|^2`` is minimised by ``du(t) = K (w - f)`` (eqs. 37-38).

Fixed-coefficient form
----------------------
Since f is linear in past data, ``du(t) = T w - S(z^-1) y(t) - (R(z^-1) - 1) du(t)`` with
``S = sum_j K_j F_j`` (na+1 coefficients), ``R = 1 + sum_i r_i z^-i`` and ``T = K`` (the
preview weights of ``w(t+N1..t+N2)``; ``T(1) = sum K`` for a constant set-point). Every
``F_j(1) = 1``, so ``S(1) = sum K`` and the large, alternating coefficients of S cancel on
absolute positions. The **safe form** the firmware runs never multiplies an absolute position:

    e_j      = w(t+j) - theta(t),                 j = N1..N2   (or e = w - theta, no preview)
    dtheta_0 = theta(t) - theta(t-1)
    dyref(t) = sum_j ke_j e_j  -  sum_{k=0}^{ns-1} c_k dtheta(t-k)  -  sum_{i=1}^{nr} r_i dyref(t-i)
    yref(t)  = yref(t-1) + dyref(t)

with ``S(z^-1) = S(1) + (1 - z^-1) Stilde(z^-1)``, ``stilde_k = -sum_{i>k} s_i``. The safe-form
coefficients are folded into SI interface units: ``theta`` is the load coordinate (rad or m),
``yref`` the inner reference (Pa or N), ``ke = K * y_scale / u_scale``,
``c = stilde * y_scale / u_scale``; ``r`` is dimensionless. State, in this order:
``theta(t-1)``, ``dtheta(t-1) .. dtheta(t-ns+1)``, ``dyref(t-1) .. dyref(t-nr)``, ``yref(t-1)``.
:class:`FixedLaw` implements it (and the naive form, for comparison) in float64 or float32.
"""

from __future__ import annotations

import math

from dataclasses import dataclass
from dataclasses import field as dataclasses_field
from typing import Any, Literal

import numpy as np

from pneucascade.config import Gpc
from pneucascade.errors import InfeasibleError

# the predictors live in .prediction; their names stay importable from here
from .prediction import diophantine, filtered_prediction, observer_polynomial, prediction_matrices  # noqa: F401


@dataclass(frozen=True)
class GpcDesign:
    """An unconstrained GPC and its fixed-coefficient forms.

    Attributes
    ----------
    Ts:
        Sample time [s].
    N1, N2, Nu, lambda_, delta:
        Horizons and weights of eq. (28) (constant weights).
    d, A, B:
        The CARIMA model (eq. 27): ``A = [1, a1, ...]``, ``B = [b0, ...]`` [m/N], z^-1.
    G, Fm, Gp:
        Prediction matrices (see :func:`prediction_matrices`), model units.
    K:
        First row of ``(G'G + lambda/delta I)^-1 G'`` [N/m], weights of ``w(t+N1..t+N2) - f``.
    R:
        ``[1, r1, ..., r_nr]``, z^-1, dimensionless.
    S:
        ``[s0, ..., s_na]``, z^-1, [N/m], acting on ``y(t), y(t-1), ...``.
    T:
        ``[sum K]`` (constant set-point; z^-1, [N/m]); the preview weights are ``K``.
    ke, ke_sum, c_dy, r:
        The safe form in SI interface units (module docstring): ``ke = K y_scale/u_scale``
        [ref unit per load unit], ``ke_sum = sum ke``, ``c_dy`` (coefficients of the filtered
        increments ``dtheta_f(t), dtheta_f(t-1), ...``), ``r`` (of ``dyref_f(t-1), ...``).
    t_filter:
        The observer polynomial ``T(z^-1) = [1, t1, ...]`` (ascending); ``dtheta_f = dtheta / T``
        and ``dyref_f = dyref / T``. ``[1.0]``: no filter, and ``R = [1, r]``, ``S`` as in
        the module docstring.
    y_scale, u_scale:
        Model output per load unit (m/rad or 1), model input per reference unit (N/Pa or 1).
    load_unit, ref_unit:
        SI units of the measured load coordinate and of the output yref.
    """

    Ts: float
    N1: int
    N2: int
    Nu: int
    lambda_: float
    delta: float
    d: int
    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    Fm: np.ndarray
    Gp: np.ndarray
    K: np.ndarray
    R: np.ndarray
    S: np.ndarray
    T: np.ndarray
    ke: np.ndarray
    ke_sum: float
    c_dy: np.ndarray
    r: np.ndarray
    y_scale: float
    u_scale: float
    load_unit: str
    ref_unit: str
    t_filter: np.ndarray = dataclasses_field(default_factory=lambda: np.array([1.0]))

    def free_response(self, y_past: np.ndarray, du_past: np.ndarray) -> np.ndarray:
        """f of eq. (34) [m]: ``y_past = [y(t), ..., y(t-na)]`` [m], ``du_past = [du(t-1), ...]`` [N]."""
        return self.Fm @ np.asarray(y_past, dtype=float) + self.Gp @ np.asarray(du_past, dtype=float)

    def move(self, w: np.ndarray | float, f: np.ndarray) -> float:
        """``du(t) = K (w - f)`` (eq. 38) [N]; ``w`` [m]: ``w(t+N1..t+N2)`` or one set-point."""
        w = np.broadcast_to(np.asarray(w, dtype=float), f.shape)
        return float(self.K @ (w - f))

    def to_json(self) -> dict[str, Any]:
        return {
            "Ts": self.Ts, "N1": self.N1, "N2": self.N2, "Nu": self.Nu, "lambda": self.lambda_,
            "delta": self.delta, "d": self.d, "A": self.A.tolist(), "B": self.B.tolist(),
            "K": self.K.tolist(), "R": self.R.tolist(), "S": self.S.tolist(), "T": self.T.tolist(),
            "units": {"model": "y in m, u in N; A, R dimensionless; B m/N; K, S, T N/m; polynomials in z^-1",
                      "safe": f"theta in {self.load_unit}, yref in {self.ref_unit}; "
                              f"ke, c_dy in {self.ref_unit}/{self.load_unit}; r dimensionless"},
            "scales": {"y_scale": self.y_scale, "u_scale": self.u_scale,
                       "meaning": f"y[m] = y_scale * theta[{self.load_unit}], u[N] = u_scale * yref[{self.ref_unit}]"},
            "safe": {"ke": self.ke.tolist(), "ke_sum": self.ke_sum, "c_dy": self.c_dy.tolist(),
                     "r": self.r.tolist(), "t_filter": self.t_filter.tolist(),
                     "recurrence": "dyref(t) = sum_j ke[j] (w(t+N1+j) - theta(t)) - sum_k c_dy[k] dtheta(t-k) "
                                   "- sum_i r[i-1] dyref(t-i); dtheta(t) = theta(t) - theta(t-1); "
                                   "yref(t) = yref(t-1) + dyref(t); no preview: ke_sum (w - theta(t))"},
        }

    def summary(self) -> str:
        cancel = float(np.sum(np.abs(self.S)) / abs(self.T[0]))
        safe = float(np.sum(np.abs(self.c_dy)) / abs(self.ke_sum))
        return "\n".join([
            f"GPC: Ts = {self.Ts * 1e3:g} ms, N1 = {self.N1}, N2 = {self.N2}, Nu = {self.Nu}, "
            f"lambda = {self.lambda_:g}, delta = {self.delta:g}, d = {self.d}",
            f"  K(1..3) = " + ", ".join(f"{k:.6g}" for k in self.K[:3]) + f" ... N/m, sum K = {self.T[0]:.6g} N/m",
            "  R = [" + ", ".join(f"{v:.6g}" for v in self.R) + "]",
            "  S = [" + ", ".join(f"{v:.6g}" for v in self.S) + "] N/m",
            f"  naive form sum|s_i|/T = {cancel:.4g}; safe form sum|c_k|/ke_sum = {safe:.4g} (on increments)",
        ])


def preview_weights(K: np.ndarray, alpha: float) -> np.ndarray:
    """The weights of ``w(t+j) - y(t)`` in ``du(t)`` when the GPC tracks Clarke's reference
    trajectory ``r(t+j) = alpha r(t+j-1) + (1 - alpha) w(t+j)``, ``r(t) = y(t)``, instead of w.

    ``sum_j K_j (r(t+j) - y(t)) = sum_i kw_i (w(t+i) - y(t))`` with
    ``kw_i = (1 - alpha) sum_{j >= i} alpha^(j-i) K_j`` (N1 = 1; ``alpha = 0`` gives ``kw = K``).
    The trajectory restarts from the measured output at every sample, so it shapes how the loop
    approaches a set-point (less overshoot, less peak force) without a state of its own.
    """
    K = np.asarray(K, dtype=float)
    if alpha == 0.0:
        return K.copy()
    kw = np.zeros_like(K)
    acc = 0.0
    for i in range(len(K) - 1, -1, -1):
        acc = K[i] + alpha * acc
        kw[i] = (1.0 - alpha) * acc
    return kw


def smoothed_preview(kw: np.ndarray, sigma: float) -> np.ndarray:
    """Preview weights that act on the reference smoothed by a centred Gaussian of ``sigma``
    samples: ``sum_j kw_j w_s(t+j)`` with ``w_s(t+j) = sum_k g_k w(t+j+k)`` equals
    ``sum_i kw'_i w(t+i)``, ``kw' = kw * g`` (a convolution; ``g`` symmetric, ``sum g = 1``).

    The preview sees the future, so the smoothing has no phase lag: a chirp passes (its gain at f
    is ``exp(-(2 pi f sigma Ts)^2 / 2)``) while a step's corner is rounded, which is what makes a
    fast GPC overshoot. Samples the window reaches before ``w(t+1)`` or after ``w(t+N2)`` are
    read as those end values, so ``sum kw' = sum kw`` and the feedback is unchanged.
    """
    kw = np.asarray(kw, dtype=float)
    if sigma <= 0.0:
        return kw.copy()
    half = int(math.ceil(4.0 * sigma))
    k = np.arange(-half, half + 1)
    g = np.exp(-0.5 * (k / sigma) ** 2)
    g /= g.sum()
    out = np.zeros_like(kw)
    n = len(kw)
    for j, weight in enumerate(kw):
        for kk, gk in zip(k, g):
            out[min(max(j + kk, 0), n - 1)] += weight * gk
    return out


def design_gpc(model: Any, spec: Gpc, observer_poles: tuple[float, ...] | None = None) -> GpcDesign:
    """Design the GPC of eqs. (28)-(38) on a CARIMA model.

    Parameters
    ----------
    model:
        ``synthesis.cascade.CascadeModel`` (uses ``A``, ``B``, ``d``, ``Ts``, ``y_scale``,
        ``u_scale``, ``load_unit``, ``ref_unit``).
    spec:
        ``[controller.gpc]``: N1, N2, Nu, lambda, delta, observer_poles.
    observer_poles:
        Overrides ``spec.observer_poles`` (z-plane poles of T at Ts); ``()`` means T = 1.

    Raises
    ------
    InfeasibleError
        When the horizons leave the cost without a unique minimiser (e.g. lambda = 0 and
        no prediction depends on a move).
    """
    A = np.asarray(model.A, dtype=float)
    B = np.asarray(model.B, dtype=float)
    d = int(model.d)
    poles = tuple(spec.observer_poles) if observer_poles is None else tuple(observer_poles)
    T = observer_polynomial(poles)
    G, Fm, Gp = prediction_matrices(A, B, d, spec.N1, spec.N2, spec.Nu)
    H = spec.delta * (G.T @ G) + spec.lambda_ * np.eye(spec.Nu)
    if not np.all(np.isfinite(H)) or np.linalg.cond(H) > 1e14:
        raise InfeasibleError(f"GPC cost has no unique minimiser (cond = {np.linalg.cond(H):.3g}); "
                              "raise lambda or N2, or lower Nu")
    K = np.linalg.solve(H, spec.delta * G.T)[0]
    S = K @ Fm
    R = np.concatenate([[1.0], K @ Gp])
    ksum = float(np.sum(K))
    if len(T) == 1:
        stilde = -np.cumsum(S[::-1])[::-1][1:]     # stilde_k = -sum_{i>k} s_i, k = 0..na-1
        r = R[1:].copy()
    else:
        # safe form on filtered increments: F_j y_f(t) = y(t) + sum_i (Ftilde_ji - Ttilde_i) dy_f(t-i)
        _, Fs, Gs = filtered_prediction(A, B, d, T, spec.N1, spec.N2, spec.Nu)
        tt = -np.cumsum(T[::-1])[::-1][1:]          # Ttilde_i = -sum_{k>i} t_k
        nc = max(max(len(f) for f in Fs) - 1, len(tt), 1)
        nr = max(len(g) for g in Gs)
        stilde, r = np.zeros(nc), np.zeros(nr)
        for kj, f, g in zip(K, Fs, Gs):
            ft = -np.cumsum(f[::-1])[::-1][1:]
            stilde[:len(ft)] += kj * ft
            stilde[:len(tt)] -= kj * tt
            r[:len(g)] += kj * g
        r = np.trim_zeros(r, "b")
    fold = model.y_scale / model.u_scale
    kw = smoothed_preview(preview_weights(K, spec.reference_alpha), spec.preview_smoothing_s / float(model.Ts))
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(stilde)) and np.all(np.isfinite(r))):
        raise InfeasibleError("GPC gains are not finite; check the model and the weights")
    return GpcDesign(
        Ts=float(model.Ts), N1=spec.N1, N2=spec.N2, Nu=spec.Nu, lambda_=spec.lambda_, delta=spec.delta,
        d=d, A=A, B=B, G=G, Fm=Fm, Gp=Gp, K=K, R=R, S=S, T=np.array([ksum]),
        ke=kw * fold, ke_sum=float(np.sum(kw)) * fold, c_dy=stilde * fold, r=r,
        y_scale=float(model.y_scale), u_scale=float(model.u_scale),
        load_unit=str(model.load_unit), ref_unit=str(model.ref_unit), t_filter=T,
    )


class FixedLaw:
    """The fixed-coefficient GPC recurrence, one outer sample per :meth:`step`, in SI units.

    ``form="safe"`` is the firmware recurrence of the module docstring, on increments filtered by
    the observer polynomial (``GpcDesign.t_filter``); ``form="naive"`` is ``R du = T w - S theta``
    on absolute positions (for comparison only, T = 1). ``dtype`` sets the
    arithmetic (``np.float32`` emulates float firmware: every product and sum is rounded,
    sums run in index order). Starts at rest at ``theta0`` with output ``yref0``.
    """

    def __init__(self, design: GpcDesign, form: Literal["safe", "naive"] = "safe",
                 dtype: type = np.float64, theta0: float = 0.0, yref0: float = 0.0) -> None:
        self.form = form
        self.dt = dtype
        fold = design.y_scale / design.u_scale
        c = (lambda v: np.asarray(v, dtype=float).astype(dtype))
        self.ke, self.ke_sum = c(design.ke), dtype(design.ke_sum)
        self.c_dy, self.r = c(design.c_dy), c(design.r)
        self.s_naive = c(design.S * fold)
        self.t_naive, self.t_sum = c(design.K * fold), dtype(design.T[0] * fold)
        self.t = c(design.t_filter[1:])                              # T without its leading 1
        if form == "naive" and len(self.t):
            raise ValueError("the naive form is written for T = 1 only")
        self.theta_prev = dtype(theta0)
        n_hist = max(len(design.c_dy), len(self.t) + 1)
        self.dtheta = np.zeros(n_hist, dtype=dtype)      # dtheta_f(t), dtheta_f(t-1), ... (filtered by 1/T)
        self.thetas = np.full(len(design.S), dtype(theta0), dtype=dtype)  # theta(t-1), ... (naive)
        self.dyref = np.zeros(max(len(design.r), len(self.t)), dtype=dtype)   # dyref_f(t-1), ...
        self.yref = dtype(yref0)

    def _dot(self, a: np.ndarray, b: np.ndarray) -> Any:
        acc = self.dt(0.0)
        for x, y in zip(a, b):
            acc = self.dt(acc + self.dt(x * y))
        return acc

    def step(self, theta: float, w: float | np.ndarray) -> float:
        """One sample: measured load coordinate ``theta`` and reference ``w`` (one set-point, or
        ``w(t+N1..t+N2)`` for preview), both in the load unit. Returns ``yref(t)``."""
        dt = self.dt
        theta = dt(theta)
        w = np.asarray(w, dtype=float).astype(dt)
        if self.form == "safe":
            dth = dt(theta - self.theta_prev)
            dth = dt(dth - self._dot(self.t, self.dtheta)) if len(self.t) else dth   # dtheta / T
            self.dtheta = np.concatenate([[dth], self.dtheta[:-1]]).astype(dt)
            if w.ndim == 0:
                du = dt(self.ke_sum * dt(w - theta))
            else:
                du = self._dot(self.ke, (w - theta).astype(dt))
            du = dt(du - self._dot(self.c_dy, self.dtheta))
        else:
            self.thetas = np.concatenate([[theta], self.thetas[:-1]]).astype(dt)
            du = dt(self.t_sum * w) if w.ndim == 0 else self._dot(self.t_naive, w)
            du = dt(du - self._dot(self.s_naive, self.thetas))
        du = dt(du - self._dot(self.r, self.dyref))
        self.theta_prev = theta
        du_f = dt(du - self._dot(self.t, self.dyref)) if len(self.t) else du        # dyref / T
        if self.dyref.size:
            self.dyref = np.concatenate([[du_f], self.dyref[:-1]]).astype(dt)
        self.yref = dt(self.yref + du)
        return float(self.yref)
