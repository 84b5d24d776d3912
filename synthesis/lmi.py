"""The Chilali-Gahinet LMIs (paper eqs. 23-26) for H-infinity synthesis with a pole region.

Generalized plant (paper eq. 15, D22 = 0)::

    dx/dt = A x + B1 w + B2 u,   e = C1 x + D11 w + D12 u,   y = C2 x + D21 w

The unknowns are ``R, S`` (symmetric n x n), the changed controller variables ``Ah, Bh, Ch``
of eq. (21) and ``DK``. Strict inequalities are imposed with a margin ``eps`` (``< -eps I``).
Two problems share these constraints:

* ``minimise gamma`` (the optimal level ``gamma*``);
* at ``gamma <= gamma_bound``, ``maximise t`` with ``[[R, tI], [tI, S]] >= 0`` and
  ``R <= r_max I, S <= s_max I``: pushes ``RS`` away from ``I`` so that ``I - RS = M N^T`` is
  well conditioned for the recovery (see docs/design-notes.md).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Literal

import cvxpy as cp
import numpy as np

Solver = Literal["clarabel", "scs"]

_SOLVERS = {"clarabel": cp.CLARABEL, "scs": cp.SCS}
# SCS only reaches region-accurate poles with tight tolerances (../shared/NOTES.md).
_OPTIONS: dict[str, dict] = {"clarabel": {}, "scs": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200000}}


@dataclass(frozen=True)
class LmiSolution:
    """Values of the LMI variables (eqs. 21-26), plus solver facts.

    ``status`` is cvxpy's status string; ``seconds`` the wall time of build and solve [s].
    """

    R: np.ndarray
    S: np.ndarray
    Ah: np.ndarray
    Bh: np.ndarray
    Ch: np.ndarray
    DK: np.ndarray
    gamma: float
    t: float
    status: str
    seconds: float


def _sym(m: cp.Expression) -> cp.Expression:
    # The block matrices below are symmetric by construction; cvxpy wants it visible.
    return (m + m.T) / 2


def solve_lmis(A: np.ndarray, B1: np.ndarray, B2: np.ndarray, C1: np.ndarray, C2: np.ndarray,
               D11: np.ndarray, D12: np.ndarray, D21: np.ndarray, alpha: np.ndarray, beta: np.ndarray,
               solver: Solver, *, eps: float = 1e-7, gamma_bound: float | None = None,
               r_max: float | None = None, s_max: float | None = None) -> LmiSolution | None:
    """Solve eqs. (23)-(25) for region ``(alpha, beta)``; ``None`` when the solver finds no solution.

    ``alpha`` and ``beta`` of shape (0, 0) mean no region (stability only, from eq. 25).

    Without ``gamma_bound`` minimise gamma. With it, maximise ``t`` (the conditioning problem);
    then ``r_max`` and ``s_max`` bound ``R`` and ``S``.
    """
    n, nu, ny = A.shape[0], B2.shape[1], C2.shape[0]
    nw, ne = B1.shape[1], C1.shape[0]
    m = alpha.shape[0]
    eye = np.eye(n)
    R = cp.Variable((n, n), symmetric=True)
    S = cp.Variable((n, n), symmetric=True)
    Ah = cp.Variable((n, n))
    Bh = cp.Variable((n, ny))
    Ch = cp.Variable((nu, n))
    DK = cp.Variable((nu, ny))
    gamma = cp.Variable()

    RI = cp.bmat([[R, eye], [eye, S]])                                         # (23)
    Phi = cp.bmat([[A @ R + B2 @ Ch, A + B2 @ DK @ C2], [Ah, S @ A + Bh @ C2]])  # (26)
    region = (cp.kron(alpha, RI) + cp.kron(beta, Phi) + cp.kron(beta.T, Phi.T)  # (24), blocks k, l
              if m else None)
    Bt = cp.vstack([B1 + B2 @ DK @ D21, S @ B1 + Bh @ D21])
    Ct = cp.hstack([C1 @ R + D12 @ Ch, C1 + D12 @ DK @ C2])
    Dcl = D11 + D12 @ DK @ D21
    hinf = cp.bmat([[Phi + Phi.T, Bt, Ct.T],
                    [Bt.T, -gamma * np.eye(nw), Dcl.T],
                    [Ct, Dcl, -gamma * np.eye(ne)]])                           # (25)
    cons = [_sym(RI) >> eps * np.eye(2 * n)]
    if region is not None:  # no region: (25) with R, S > 0 already makes the closed loop stable
        cons.append(_sym(region) << -eps * np.eye(2 * n * m))
    cons.append(_sym(hinf) << -eps * np.eye(2 * n + nw + ne))
    t = cp.Variable()
    if gamma_bound is None:
        objective = cp.Minimize(gamma)
    else:
        cons += [gamma <= gamma_bound, _sym(cp.bmat([[R, t * eye], [t * eye, S]])) >> 0,
                 R << (r_max if r_max is not None else 1e6) * eye,
                 S << (s_max if s_max is not None else 1e6) * eye]
        objective = cp.Maximize(t)
    problem = cp.Problem(objective, cons)
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "optimal_inaccurate": the verification decides
            problem.solve(solver=_SOLVERS[solver], canon_backend="CPP", **_OPTIONS[solver])
    except cp.error.SolverError:
        return None
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or gamma.value is None:
        return None
    seconds = time.perf_counter() - start
    return LmiSolution(R=np.asarray(R.value), S=np.asarray(S.value), Ah=np.asarray(Ah.value),
                       Bh=np.asarray(Bh.value), Ch=np.asarray(Ch.value), DK=np.asarray(DK.value),
                       gamma=float(gamma.value), t=float(t.value) if t.value is not None else 0.0,
                       status=problem.status, seconds=seconds)
