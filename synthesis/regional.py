"""``hinfsyn``: H-infinity output feedback with LMI pole regions, shaped like python-control's.

``K, CL, gamma, info = hinfsyn(P, nmeas, ncon, region=None, solver="clarabel")``

Conventions (as ``control.hinfsyn``): ``P`` is a ``control.StateSpace`` generalized plant whose
last ``ncon`` inputs are the controls u and last ``nmeas`` outputs the measurements y; the other
inputs are w and the other outputs e. The controller is ``u = K(s) y`` (positive feedback, the
lower LFT), and ``CL`` is ``T_we``. Time in seconds, frequencies and poles in rad/s.

``region`` is None (closed-loop poles anywhere in the open left half-plane) or a list of region
tables in the config's format, e.g. ``[{"kind": "disk", "center": -300.0, "radius": 15.0}]``,
meaning their intersection (synthesis/regions.py).

The plant must satisfy the standard assumptions, checked here with one-line errors: D12 full
column rank, D21 full row rank, (A, B2) stabilisable, (C2, A) detectable and neither
``[A - jwI, B2; C1, D12]`` nor ``[A - jwI, B1; C2, D21]`` losing rank on the imaginary axis.
A non-zero D22 is removed by loop shifting: synthesise K0 for ``y0 = y - D22 u``, then
``K = K0 (I + D22 K0)^-1``, which gives the same closed loop.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import control
import numpy as np

from pneucascade.errors import UserError
from . import regions as reg
from .conditioning import Synthesized, synthesize
from .lmi import Solver
from .verify import Controller, GeneralizedPlant, closed_loop, riccati_gamma, verify

RANK_RTOL = 1e-10   # relative singular-value threshold of the rank tests
AXIS_RTOL = 1e-8    # |Re z| <= AXIS_RTOL (1 + |z|): a zero on the imaginary axis [rad/s]


class PlantError(UserError):
    """The generalized plant violates a standard assumption; the message says which."""


def partition(P: control.StateSpace, nmeas: int, ncon: int) -> GeneralizedPlant:
    """Split ``P`` into the blocks of eq. (15) (D22 kept, None when zero)."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (P.A, P.B, P.C, P.D))
    n = A.shape[0] if np.asarray(P.A).size else 0
    nout, nin = D.shape
    if n == 0:
        raise PlantError("the plant has no states; hinfsyn needs a dynamic generalized plant")
    if not (isinstance(nmeas, (int, np.integer)) and isinstance(ncon, (int, np.integer))
            and 0 < nmeas < nout and 0 < ncon < nin):
        raise PlantError(f"nmeas = {nmeas} and ncon = {ncon} must be integers with 0 < nmeas < {nout} outputs "
                         f"and 0 < ncon < {nin} inputs (some w and e must remain)")
    if not all(np.all(np.isfinite(m)) for m in (A, B, C, D)):
        raise PlantError("the plant matrices contain NaN or inf")
    nw, ne = nin - ncon, nout - nmeas
    D22 = D[ne:, nw:]
    return GeneralizedPlant(A=A, B1=B[:, :nw], B2=B[:, nw:], C1=C[:ne], C2=C[ne:], D11=D[:ne, :nw],
                            D12=D[:ne, nw:], D21=D[ne:, :nw], D22=D22 if np.any(D22 != 0.0) else None)


def _rank(M: np.ndarray, scale: float) -> int:
    sv = np.linalg.svd(M, compute_uv=False)
    return int(np.sum(sv > RANK_RTOL * max(scale, 1e-300)))


def _axis_zeros(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> list[complex]:
    """Invariant zeros (slycot AB08ND) of (A, B, C, D) on the imaginary axis."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        z = np.atleast_1d(control.ss(A, B, C, D).zeros())
    return [complex(v) for v in z if np.isfinite(v) and abs(v.real) <= AXIS_RTOL * (1.0 + abs(v))]


def check_assumptions(p: GeneralizedPlant) -> None:
    """Raise PlantError (one line) when ``p`` violates a standard H-infinity assumption."""
    n, nu, ny = p.A.shape[0], p.B2.shape[1], p.C2.shape[0]
    scale = max(float(np.linalg.norm(np.block([[p.A, p.B2], [p.C1, p.D12]]), 2)), 1.0)
    if p.D12.shape[0] < nu or _rank(p.D12, scale) < nu:
        raise PlantError(f"D12 ({p.D12.shape[0]}x{nu}) must have full column rank {nu}: every control must "
                         "reach the performance output directly (add a control weight)")
    scale = max(float(np.linalg.norm(np.block([[p.A, p.B1], [p.C2, p.D21]]), 2)), 1.0)
    if p.D21.shape[1] < ny or _rank(p.D21, scale) < ny:
        raise PlantError(f"D21 ({ny}x{p.D21.shape[1]}) must have full row rank {ny}: every measurement needs "
                         "its own noise input (add a noise weight)")
    a_scale = max(float(np.linalg.norm(p.A, 2)), 1.0)
    for lam in np.linalg.eigvals(p.A):
        if lam.real < -AXIS_RTOL * (1.0 + abs(lam)):
            continue
        pencil = p.A - lam * np.eye(n)
        if _rank(np.hstack([pencil, p.B2]), max(a_scale, np.linalg.norm(p.B2, 2))) < n:
            raise PlantError(f"(A, B2) is not stabilisable: the mode at {_z(lam)} rad/s cannot be moved by u")
        if _rank(np.vstack([pencil, p.C2]), max(a_scale, np.linalg.norm(p.C2, 2))) < n:
            raise PlantError(f"(C2, A) is not detectable: the mode at {_z(lam)} rad/s is not seen in y")
    z12 = _axis_zeros(p.A, p.B2, p.C1, p.D12)
    if z12:
        raise PlantError(f"P12 = (A, B2, C1, D12) has a zero on the imaginary axis at {_z(z12[0])} rad/s: the "
                         "problem is singular (move the weight's pole or zero off the axis)")
    z21 = _axis_zeros(p.A, p.B1, p.C2, p.D21)
    if z21:
        raise PlantError(f"P21 = (A, B1, C2, D21) has a zero on the imaginary axis at {_z(z21[0])} rad/s: the "
                         "problem is singular (move the weight's pole or zero off the axis)")


def _z(v: complex) -> str:
    v = complex(v)
    return f"{v.real:.6g}{v.imag:+.6g}j" if v.imag != 0.0 else f"{v.real:.6g}"


def loop_shift(k: Controller, D22: np.ndarray) -> Controller:
    """``K = K0 (I + D22 K0)^-1`` in state space: K0 acts on ``y - D22 u``, K on y."""
    nu = k.DK.shape[0]
    E = np.eye(nu) + k.DK @ D22
    if np.linalg.cond(E) > 1e12:
        raise PlantError("loop shifting failed: I + DK D22 is singular (an ill-posed loop)")
    Ei = np.linalg.inv(E)
    return Controller(AK=k.AK - k.BK @ D22 @ Ei @ k.CK, BK=k.BK @ (np.eye(D22.shape[0]) - D22 @ Ei @ k.DK),
                      CK=Ei @ k.CK, DK=Ei @ k.DK)


def hinfsyn(P: control.StateSpace, nmeas: int, ncon: int, region: list[dict] | None = None,
            solver: Solver = "clarabel", *, gamma_max: float | None = None, riccati_bound: bool = False
            ) -> tuple[control.StateSpace, control.StateSpace, float, dict[str, Any]]:
    """H-infinity synthesis with closed-loop poles in ``region``; python-control's shape.

    Parameters
    ----------
    P : generalized plant, ``control.StateSpace`` (continuous time, seconds).
    nmeas, ncon : number of measurements (last outputs) and controls (last inputs).
    region : None or a list of region tables (config format), intersected; poles in rad/s.
    solver : "clarabel" (default) or "scs".
    gamma_max : refuse the design (InfeasibleError) when the optimal level exceeds it.
    riccati_bound : also check the result against control.hinfsyn's optimum (slycot SB10AD),
        which must not exceed it; off by default because SB10AD can take seconds.

    Returns
    -------
    K : the controller, ``u = K y`` (StateSpace).
    CL : the closed loop ``T_we`` (StateSpace).
    gamma : the H-infinity bound the controller was recovered at (>= ``info["hinf_norm"]``).
    info : dict with "gamma_optimal" (the LMI optimum), "hinf_norm" (slycot AB13DD of CL),
        "poles" (closed-loop poles, rad/s), "solve_seconds" (all LMI builds and solves, s),
        "total_seconds" (the whole call, s), "solver", "riccati_gamma" (control.hinfsyn's optimum
        without region when ``riccati_bound``, else None), "region" (the LmiRegion or None), "recovery", "conditioning"
        (t, sigma_min(I - RS), cond([[R, I], [I, S]]), time scale [rad/s], balanced) and
        "verification" (synthesis.verify.Verification of the returned K on P).

    Raises
    ------
    PlantError, ConfigError (bad region), InfeasibleError: one-line UserErrors.
    """
    start = time.perf_counter()
    full = partition(P, nmeas, ncon)
    check_assumptions(full)
    lmi_region = reg.from_dicts(region) if region is not None else None
    if solver not in ("clarabel", "scs"):
        raise PlantError(f"solver must be 'clarabel' or 'scs' (got {solver!r})")
    shifted = GeneralizedPlant(A=full.A, B1=full.B1, B2=full.B2, C1=full.C1, C2=full.C2, D11=full.D11,
                               D12=full.D12, D21=full.D21)
    syn = synthesize(shifted, lmi_region, solver, gamma_max=gamma_max, riccati_bound=riccati_bound)
    k, check = syn.controller, syn.verification
    if full.D22 is not None:
        k = loop_shift(k, full.D22)
        check = verify(full, k, lmi_region if lmi_region is not None else reg.HalfPlane(alpha_=0.0),
                       gamma_claimed=syn.gamma, w_scale=syn.time_scale, riccati=check.riccati_gamma)
    K = control.ss(k.AK, k.BK, k.CK, k.DK)
    CL = control.ss(*closed_loop(full, k))
    info = _info(syn, check, lmi_region, solver)
    info["total_seconds"] = time.perf_counter() - start
    return K, CL, syn.gamma, info


def _info(syn: Synthesized, check: Any, region: reg.LmiRegion | None, solver: str) -> dict[str, Any]:
    return {
        "gamma_optimal": syn.gamma_optimal, "hinf_norm": check.hinf_norm, "poles": check.poles,
        "solve_seconds": syn.solve_seconds, "solver": solver, "riccati_gamma": check.riccati_gamma,
        "sweep_norm": check.sweep_norm, "region": region, "recovery": syn.recovery,
        "conditioning": {"t": syn.conditioning_t, "min_sv_I_minus_RS": syn.min_sv_I_minus_RS,
                         "cond_RI": syn.cond_RI, "time_scale_rad_s": syn.time_scale, "balanced": syn.balanced,
                         "rejected": list(syn.rejected)},
        "verification": check,
    }


__all__ = ["PlantError", "hinfsyn", "partition", "check_assumptions", "loop_shift", "riccati_gamma"]
