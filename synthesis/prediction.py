"""The GPC's j-step predictors on the CARIMA model (paper eqs. 29-34), plain polynomial algebra.

Every polynomial is a numpy array of coefficients of z^-1, ascending (``A = [1, a1, ..., a_na]``).
:mod:`.gpc` builds the control law from these; the derivation is in its module docstring.
"""

from __future__ import annotations

import numpy as np


def diophantine(A: np.ndarray, N: int) -> tuple[list[np.ndarray], np.ndarray]:
    """Solve ``1 = E_j Atilde + z^-j F_j`` (eq. 29) for j = 1..N by recursion.

    Parameters
    ----------
    A:
        ``[1, a1, ..., a_na]``, coefficients of z^-1.
    N:
        Largest j.

    Returns
    -------
    (E, F):
        ``E[j-1]`` has the j coefficients of E_j (z^-1, ascending); ``F[j-1]`` the na+1
        coefficients of F_j (z^-1, ascending).
    """
    A = np.asarray(A, dtype=float)
    at = np.convolve([1.0, -1.0], A)          # Atilde, na+2 coefficients, at[0] = 1
    na = len(A) - 1
    E: list[np.ndarray] = []
    F = np.empty((N, na + 1))
    e = np.array([1.0])
    f = -at[1:].copy()                         # F_1 = z (1 - Atilde)
    for j in range(N):
        E.append(e)
        F[j] = f
        lead = f[0]
        e = np.append(e, lead)
        f = np.append(f[1:], 0.0) - lead * at[1:]
    return E, F


def prediction_matrices(A: np.ndarray, B: np.ndarray, d: int, N1: int, N2: int, Nu: int
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The stacked predictor ``yhat = G u + Fm y_past + Gp du_past`` for j = N1..N2 (eq. 33).

    Returns
    -------
    (G, Fm, Gp):
        ``G`` (N2-N1+1, Nu) multiplies ``[du(t), ..., du(t+Nu-1)]``; ``Fm`` (N2-N1+1, na+1)
        multiplies ``[y(t), y(t-1), ..., y(t-na)]``; ``Gp`` (N2-N1+1, nb+d) multiplies
        ``[du(t-1), ..., du(t-nb-d)]``.
    """
    B = np.asarray(B, dtype=float)
    nb = len(B) - 1
    E, F = diophantine(A, N2)
    rows = range(N1, N2 + 1)
    G = np.zeros((len(rows), Nu))
    Gp = np.zeros((len(rows), nb + d))
    for r, j in enumerate(rows):
        g = np.convolve(E[j - 1], B)           # G_j, degree j-1+nb
        nf = j - d                             # coefficients acting on future moves
        for m in range(min(max(nf, 0), Nu)):
            G[r, m] = g[nf - 1 - m]
        for i in range(nb + d):
            k = nf + i
            if 0 <= k < len(g):
                Gp[r, i] = g[k]
    return G, F[N1 - 1:N2], Gp


def observer_polynomial(poles: tuple[float, ...] | list[float]) -> np.ndarray:
    """``T(z^-1) = prod_i (1 - p_i z^-1)``, coefficients of z^-1 ascending, ``T[0] = 1``.

    ``poles`` are real z-plane poles in [0, 1) at the GPC sample time (Clarke-Mohtadi-Tuffs'
    observer polynomial); an empty tuple gives ``T = 1`` (no filter).
    """
    t = np.array([1.0])
    for pole in poles:
        t = np.convolve(t, [1.0, -float(pole)])
    return t


def _series_div(num: np.ndarray, den: np.ndarray, n: int) -> np.ndarray:
    """The first ``n`` coefficients of the power series ``num(z^-1) / den(z^-1)`` (den[0] = 1)."""
    out = np.zeros(n)
    rem = np.zeros(n + len(den))
    rem[:len(num)] = num[:len(rem)]
    for k in range(n):
        out[k] = rem[k]
        rem[k:k + len(den)] -= out[k] * den
    return out


def filtered_prediction(A: np.ndarray, B: np.ndarray, d: int, T: np.ndarray, N1: int, N2: int, Nu: int
                        ) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """The predictor with an observer polynomial (Clarke, Mohtadi and Tuffs, 1987), j = N1..N2::

        y(t+j) = G'_j du(t+j-1) + Gamma_j du_f(t-1) + F_j y_f(t),   y_f = y / T, du_f = du / T

    from ``T = E_j Atilde + z^-j F_j`` and ``E_j z^-d B = G'_j T + z^-j Gamma_j``. Polynomials
    are coefficients of z^-1, ascending. With ``T = 1`` this is :func:`prediction_matrices`.

    Returns
    -------
    (G, F, Gamma):
        ``G`` (N2-N1+1, Nu) multiplies ``[du(t), ..., du(t+Nu-1)]`` (the step response, which T
        does not change); ``F[r]`` the coefficients of F_j on ``y_f(t), y_f(t-1), ...``;
        ``Gamma[r]`` those of Gamma_j on ``du_f(t-1), du_f(t-2), ...``.
    """
    A, B, T = (np.asarray(v, dtype=float) for v in (A, B, T))
    Bd = np.concatenate([np.zeros(d), B])           # z^-d B
    at = np.convolve([1.0, -1.0], A)
    G = np.zeros((N2 - N1 + 1, Nu))
    Fs, Gs = [], []
    for r, j in enumerate(range(N1, N2 + 1)):
        E = _series_div(T, at, j)
        Fj = np.zeros(max(len(T), len(at) + j - 1) + 1)
        Fj[:len(T)] += T
        Fj[:len(at) + j - 1] -= np.convolve(E, at)
        Fs.append(np.trim_zeros(Fj[j:], "b") if np.any(Fj[j:]) else np.zeros(1))
        EB = np.convolve(E, Bd)
        Gp = _series_div(EB, T, j)
        rest = np.zeros(max(len(EB), len(T) + j - 1) + 1)
        rest[:len(EB)] += EB
        rest[:len(T) + j - 1] -= np.convolve(Gp, T)
        Gs.append(rest[j:])
        for m in range(min(j, Nu)):
            G[r, m] = Gp[j - 1 - m]
    return G, Fs, Gs
