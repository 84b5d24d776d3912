"""Well-conditioned Chilali-Gahinet synthesis: scaling, balancing, re-solve, recovery, fallback.

:func:`synthesize` takes a generalized plant (D22 = 0) and a pole region (None: stability only)
and returns a verified controller. The method (docs/design-notes.md, section 3):

1. **Time scale from the plant and the region.** ``w = sqrt(f_min f_max)`` [rad/s] over the
   plant's non-zero pole magnitudes and the region's characteristic frequency, so the scaled
   problem's frequencies sit symmetrically (in decades) about 1. State balancing: diagonal,
   ``|row i of B| = |column i of C|``.
2. **Balancing from the first solution.** When the optimum's ``R*, S*`` spread over more than
   ``BALANCE_SPREAD``, the state is changed to the coordinates in which ``R*`` and ``S*`` are
   equal and diagonal (the balancing of two Gramian-like matrices) and the minimisation is
   solved again there. This is what fixes plants spanning several decades (S&P Example 2.11).
3. **Conditioning re-solve.** At ``gamma <= GAMMA_SLACK gamma*`` maximise ``t`` in
   ``[[R, tI], [tI, S]] >= 0`` with ``R, S`` bounded: ``I - RS = M N^T`` becomes well conditioned.
4. **Fallback.** Each candidate (re-solve, raw optimum, raw optimum before balancing) is
   recovered and independently verified (synthesis/verify.py); the first that passes is returned,
   with its measured conditioning. Only when none passes is the design refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from pneucascade.errors import InfeasibleError
from . import regions as reg
from .lmi import LmiSolution, Solver, solve_lmis
from .verify import Controller, GeneralizedPlant, Verification, VerificationError, riccati_gamma, verify

# Conditioning re-solve: accept gamma up to this factor above gamma*, and bound R, S by this
# factor times their size at the optimum.
GAMMA_SLACK = 1.01
RS_BOUND_FACTOR = 10.0
# The LMI region is shrunk by this fraction of the time scale, so that poles computed from the
# recovered controller land strictly inside the user's region.
REGION_SHRINK = 1e-4
LMI_EPS = 1e-7  # strictness margin of eqs. (23)-(25), in time-scaled units
# Re-solve in R*/S*-balanced coordinates when max/min over the eigenvalues of R* and S* exceeds this.
BALANCE_SPREAD = 1e2

Recovery = Literal["re-solve", "raw optimum", "raw optimum (unbalanced)"]


@dataclass(frozen=True)
class Synthesized:
    """A verified controller for a generalized plant, with the LMI facts behind it.

    ``conditioning_t`` is t of ``[[R, tI], [tI, S]] >= 0`` at the recovery point (0 for a raw
    optimum); ``min_sv_I_minus_RS`` the smallest singular value of ``I - RS`` there and
    ``cond_RI`` the condition number of ``[[R, I], [I, S]]`` (both in the solver's coordinates);
    ``time_scale`` [rad/s] the time unit ``1/w`` used; ``balanced`` whether step 2 ran.
    """

    controller: Controller
    gamma: float          # LMI bound the controller was recovered at
    gamma_optimal: float  # gamma* of the minimisation
    conditioning_t: float
    min_sv_I_minus_RS: float
    cond_RI: float
    solve_seconds: float  # wall time of all LMI builds and solves [s]
    verification: Verification
    recovery: Recovery
    time_scale: float
    balanced: bool
    rejected: tuple[str, ...]  # why earlier candidates failed, one line each


def plant_frequencies(A: np.ndarray) -> np.ndarray:
    """Magnitudes [rad/s] of the non-zero poles of ``A`` (integrators have none)."""
    mags = np.abs(np.linalg.eigvals(A)) if A.size else np.zeros(0)
    tiny = 1e-9 * max(float(np.max(mags, initial=0.0)), 1e-300)
    return mags[mags > tiny]


def time_scale(p: GeneralizedPlant, region: reg.LmiRegion | None) -> float:
    """``sqrt(f_min f_max)`` [rad/s] over the plant's pole magnitudes and the region's frequency."""
    freqs = list(plant_frequencies(p.A))
    f_region = reg.region_frequency(region) if region is not None else None
    if f_region is not None:
        freqs.append(f_region)
    return float(np.sqrt(min(freqs) * max(freqs))) if freqs else 1.0


def scaled(p: GeneralizedPlant, w: float) -> GeneralizedPlant:
    """The plant in time units of 1/w [s] and balanced state coordinates.

    Time: ``(A, B) / w``, same ``C, D``; the H-infinity norm is unchanged and poles scale by 1/w.
    State: ``x = T x_new`` with diagonal ``T_ii = sqrt(|row i of [B1 B2]| / |column i of [C1; C2]|)``,
    which makes R and S of comparable size. K(s) does not depend on the plant's state coordinates,
    so only the time scaling is undone after the recovery.
    """
    B = np.hstack([p.B1, p.B2]) / w
    C = np.vstack([p.C1, p.C2])
    rows, cols = np.linalg.norm(B, axis=1), np.linalg.norm(C, axis=0)
    ok = (rows > 0) & (cols > 0)
    t = np.where(ok, np.sqrt(np.where(ok, rows, 1.0) / np.where(ok, cols, 1.0)), 1.0)
    return GeneralizedPlant(A=(p.A / w) * (t[None, :] / t[:, None]), B1=p.B1 / w / t[:, None],
                            B2=p.B2 / w / t[:, None], C1=p.C1 * t[None, :], C2=p.C2 * t[None, :],
                            D11=p.D11, D12=p.D12, D21=p.D21)


def balancing(R: np.ndarray, S: np.ndarray) -> np.ndarray | None:
    """``T`` with ``T^-1 R T^-T = T^T S T`` diagonal, or None when R or S is not positive definite.

    R transforms like a controllability Gramian and S like an observability Gramian under
    ``x = T x_new``; this is their balancing (Cholesky factors, then an SVD of ``Ls^T Lr``).
    """
    try:
        Lr = np.linalg.cholesky(0.5 * (R + R.T))
        Ls = np.linalg.cholesky(0.5 * (S + S.T))
    except np.linalg.LinAlgError:
        return None
    _, sv, Vt = np.linalg.svd(Ls.T @ Lr)
    if not np.all(sv > 0) or not np.all(np.isfinite(sv)):
        return None
    return (Lr @ Vt.T) / np.sqrt(sv)[None, :]


def transformed(p: GeneralizedPlant, T: np.ndarray) -> GeneralizedPlant:
    """The plant in state coordinates ``x = T x_new`` (same input-output map)."""
    Ti = np.linalg.inv(T)
    return GeneralizedPlant(A=Ti @ p.A @ T, B1=Ti @ p.B1, B2=Ti @ p.B2, C1=p.C1 @ T, C2=p.C2 @ T,
                            D11=p.D11, D12=p.D12, D21=p.D21)


def spread(sol: LmiSolution) -> float:
    """max/min over the eigenvalues of R and S (inf when one is not positive)."""
    e = np.concatenate([np.linalg.eigvalsh(sol.R), np.linalg.eigvalsh(sol.S)])
    return float(e.max() / e.min()) if e.min() > 0 else float("inf")


def recover(p: GeneralizedPlant, sol: LmiSolution) -> Controller:
    """Controller from an LMI solution: SVD factorisation ``M N^T = I - R S``, then eq. (21)
    solved for ``BK``, ``CK``, ``AK`` in this order."""
    n = p.A.shape[0]
    U, sv, Vt = np.linalg.svd(np.eye(n) - sol.R @ sol.S)
    M = U * np.sqrt(sv)
    N = Vt.T * np.sqrt(sv)
    DK = sol.DK
    BK = np.linalg.solve(N, sol.Bh - sol.S @ p.B2 @ DK)
    CK = np.linalg.solve(M, (sol.Ch - DK @ p.C2 @ sol.R).T).T
    inner = sol.Ah - N @ BK @ p.C2 @ sol.R - sol.S @ p.B2 @ CK @ M.T - sol.S @ (p.A + p.B2 @ DK @ p.C2) @ sol.R
    AK = np.linalg.solve(M, np.linalg.solve(N, inner).T).T
    return Controller(AK=AK, BK=BK, CK=CK, DK=DK)


def _lmis(p: GeneralizedPlant, alpha: np.ndarray, beta: np.ndarray, solver: Solver, **kw: float) -> LmiSolution | None:
    return solve_lmis(p.A, p.B1, p.B2, p.C1, p.C2, p.D11, p.D12, p.D21, alpha, beta, solver, eps=LMI_EPS, **kw)


def _facts(sol: LmiSolution) -> tuple[float, float]:
    n = sol.R.shape[0]
    min_sv = float(np.linalg.svd(np.eye(n) - sol.R @ sol.S, compute_uv=False)[-1])
    cond = float(np.linalg.cond(np.block([[sol.R, np.eye(n)], [np.eye(n), sol.S]])))
    return min_sv, cond


def synthesize(p: GeneralizedPlant, region: reg.LmiRegion | None, solver: Solver, *,
               gamma_max: float | None = None, condition: bool = True, scale: bool = True,
               riccati_bound: bool = True) -> Synthesized:
    """H-infinity synthesis with closed-loop poles in ``region`` (None: stable), verified.

    Raises InfeasibleError (one line) when the LMIs have no solution or no candidate passes the
    verification. ``condition=False`` recovers at the raw optimum only and ``scale=False`` solves
    in the plant's own time and state units without balancing (both kept to show, in tests, why
    the defaults are needed). ``riccati_bound`` adds the Riccati lower-bound check of
    synthesis/verify.py (slycot SB10AD; seconds for eight states on a loaded machine).
    """
    if region is not None:
        reg.check_reachable(region)
    check_region = region if region is not None else reg.HalfPlane(alpha_=0.0)
    where = region.describe() if region is not None else "open left half-plane"
    w = time_scale(p, region) if scale else 1.0
    ps = scaled(p, w) if scale else p
    if region is None:
        alpha, beta = np.zeros((0, 0)), np.zeros((0, 0))
    else:
        alpha = region.alpha / w + REGION_SHRINK * np.eye(region.alpha.shape[0])
        beta = region.beta
    first = _lmis(ps, alpha, beta, solver)
    if first is None:
        raise InfeasibleError(f"LMIs (23)-(25) are infeasible for the {where} (solver {solver}); "
                              "widen the pole region")
    seconds = first.seconds
    work, opt, balanced = ps, first, False
    if scale and spread(first) > BALANCE_SPREAD:
        T = balancing(first.R, first.S)
        pb = transformed(ps, T) if T is not None else None
        second = _lmis(pb, alpha, beta, solver) if pb is not None else None
        if second is not None:
            seconds += second.seconds
            work, opt, balanced = pb, second, True
    if gamma_max is not None and opt.gamma > gamma_max:
        raise InfeasibleError(f"the optimal H-infinity level {opt.gamma:.6g} exceeds gamma_max = "
                              f"{gamma_max:.6g}; relax gamma_max or widen the pole region")

    candidates: list[tuple[Recovery, GeneralizedPlant, LmiSolution | None]] = []
    if condition:
        bound = opt.gamma * GAMMA_SLACK if gamma_max is None else min(opt.gamma * GAMMA_SLACK, gamma_max)
        r_max = RS_BOUND_FACTOR * max(float(np.linalg.eigvalsh(opt.R)[-1]), 1e-12)
        s_max = RS_BOUND_FACTOR * max(float(np.linalg.eigvalsh(opt.S)[-1]), 1e-12)
        better = _lmis(work, alpha, beta, solver, gamma_bound=bound, r_max=r_max, s_max=s_max)
        if better is not None:
            seconds += better.seconds
        candidates.append(("re-solve", work, better))
        candidates.append(("raw optimum", work, opt))
        if balanced:
            candidates.append(("raw optimum (unbalanced)", ps, first))
    else:
        candidates.append(("raw optimum", work, opt))

    riccati = riccati_gamma(p) if riccati_bound else None
    rejected: list[str] = []
    for name, plant, sol in candidates:
        if sol is None:
            rejected.append(f"{name}: the solver found no solution at gamma <= {bound:.6g}")
            continue
        ks = recover(plant, sol)
        k = Controller(AK=w * ks.AK, BK=w * ks.BK, CK=ks.CK, DK=ks.DK)
        try:
            check = verify(p, k, check_region, gamma_claimed=sol.gamma, w_scale=w, riccati=riccati)
        except VerificationError as err:
            if len(candidates) == 1:
                raise
            rejected.append(f"{name}: {err}")
            continue
        min_sv, cond = _facts(sol)
        return Synthesized(controller=k, gamma=sol.gamma, gamma_optimal=opt.gamma,
                           conditioning_t=sol.t if name == "re-solve" else 0.0, min_sv_I_minus_RS=min_sv,
                           cond_RI=cond, solve_seconds=seconds, verification=check, recovery=name,
                           time_scale=w, balanced=balanced, rejected=tuple(rejected))
    raise VerificationError(f"the LMIs are numerically infeasible for the {where}: no recovered controller "
                            f"passes the verification ({rejected[0]}); widen the pole region")
