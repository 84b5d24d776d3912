"""Independent verification of an H-infinity controller against its generalized plant.

Nothing here uses the LMI variables: the closed loop is rebuilt from the plant and the
recovered controller ``(AK, BK, CK, DK)`` (with ``u = K(s) y``, paper eq. 16), and

* its poles, eigenvalues of ``A_cl``, must lie in the pole region;
* ``||T_we||_inf`` is computed by slycot's AB13DD (``control.linfnorm``) and cross-checked by a
  dense frequency sweep; it must not exceed the claimed gamma by more than ``GAMMA_RTOL``;
* the Riccati optimum (``control.hinfsyn``, SB10AD, no pole region) is a lower bound of every
  achievable gamma with a region.

A failed check raises :class:`VerificationError` (an InfeasibleError: one line, exit code 2).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import control
import numpy as np

from pneucascade.errors import InfeasibleError
from .regions import LmiRegion

GAMMA_RTOL = 1e-4   # ||T_we||_inf may exceed the LMI gamma by this fraction (solver tolerance)
SWEEP_RTOL = 1e-3   # the sweep peak and AB13DD agree to this fraction
RICCATI_RTOL = 1e-3  # SB10AD's gamma iteration stops above the optimum; allow this fraction


class VerificationError(InfeasibleError):
    """A synthesised controller fails its independent verification."""


@dataclass(frozen=True)
class GeneralizedPlant:
    """Generalized plant of paper eq. (15): ``y = C2 x + D21 w + D22 u``.

    State x (n), exogenous input w (nw), control u (nu), performance output e (ne),
    measurement y (ny). Matrices in SI units of the signals they connect. ``D22`` None means
    zero (the LMIs assume it; :func:`synthesis.regional.hinfsyn` removes a non-zero one by loop
    shifting).
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    D22: np.ndarray | None = None

    def to_json(self) -> dict:
        keys = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21") + (("D22",) if self.D22 is not None else ())
        return {k: np.asarray(getattr(self, k)).tolist() for k in keys}


@dataclass(frozen=True)
class Controller:
    """State-space controller ``dxK/dt = AK xK + BK y``, ``u = CK xK + DK y`` (paper eq. 16)."""

    AK: np.ndarray
    BK: np.ndarray
    CK: np.ndarray
    DK: np.ndarray


@dataclass(frozen=True)
class Verification:
    """Results of :func:`verify`; frequencies in rad/s."""

    poles: np.ndarray           # closed-loop poles, eigenvalues of A_cl [rad/s]
    region_margin: float        # max over poles of lambda_max(f_D(p)); < 0 means all inside
    hinf_norm: float            # ||T_we||_inf, slycot AB13DD
    peak_frequency: float       # where AB13DD finds it [rad/s]
    sweep_norm: float           # dense frequency sweep of sigma_max(T_we(jw))
    riccati_gamma: float | None  # control.hinfsyn optimum without region; None if SB10AD refuses
    gamma_claimed: float | None


def closed_loop(p: GeneralizedPlant, k: Controller) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A_cl, B_cl, C_cl, D_cl)`` of ``T_we`` for ``u = K(s) y``.

    With a non-zero ``D22`` the loop is solved for u: ``u = (I - DK D22)^-1 (CK xK + DK (C2 x + D21 w))``;
    VerificationError when ``I - DK D22`` is singular (an ill-posed loop).
    """
    if p.D22 is not None and np.any(p.D22 != 0.0):
        return _closed_loop_d22(p, k)
    A_cl = np.block([[p.A + p.B2 @ k.DK @ p.C2, p.B2 @ k.CK], [k.BK @ p.C2, k.AK]])
    B_cl = np.vstack([p.B1 + p.B2 @ k.DK @ p.D21, k.BK @ p.D21])
    C_cl = np.hstack([p.C1 + p.D12 @ k.DK @ p.C2, p.D12 @ k.CK])
    D_cl = p.D11 + p.D12 @ k.DK @ p.D21
    return A_cl, B_cl, C_cl, D_cl


def _closed_loop_d22(p: GeneralizedPlant, k: Controller) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    nu = p.B2.shape[1]
    E = np.eye(nu) - k.DK @ p.D22
    if np.linalg.cond(E) > 1e12:
        raise VerificationError("the loop is ill-posed: I - DK D22 is singular")
    Ei = np.linalg.inv(E)
    # u = Cu [x; xK] + Du w, then y = C2 x + D21 w + D22 u
    Cu = Ei @ np.hstack([k.DK @ p.C2, k.CK])
    Du = Ei @ k.DK @ p.D21
    Cy = np.hstack([p.C2, np.zeros((p.C2.shape[0], k.AK.shape[0]))]) + p.D22 @ Cu
    Dy = p.D21 + p.D22 @ Du
    n = p.A.shape[0]
    A_cl = np.block([[p.A, np.zeros((n, k.AK.shape[0]))], [np.zeros((k.AK.shape[0], n)), k.AK]])
    A_cl = A_cl + np.vstack([p.B2 @ Cu, np.zeros((k.AK.shape[0], A_cl.shape[1]))])
    A_cl = A_cl + np.vstack([np.zeros((n, A_cl.shape[1])), k.BK @ Cy])
    B_cl = np.vstack([p.B1 + p.B2 @ Du, k.BK @ Dy])
    C_cl = np.hstack([p.C1, np.zeros((p.C1.shape[0], k.AK.shape[0]))]) + p.D12 @ Cu
    D_cl = p.D11 + p.D12 @ Du
    return A_cl, B_cl, C_cl, D_cl


def slycot_norm(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> tuple[float, float]:
    """``(||G||_inf, peak frequency [rad/s])`` of a stable continuous system, by slycot AB13DD."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gpeak, fpeak = control.linfnorm(control.ss(A, B, C, D), tol=1e-10)
    return float(gpeak), float(fpeak)


def _sigma_max(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, w: np.ndarray) -> np.ndarray:
    n = A.shape[0]
    jw = (1j * w)[:, None, None] * np.eye(n)[None]
    G = C[None] @ np.linalg.solve(jw - A[None], np.broadcast_to(B, (len(w),) + B.shape)) + D[None]
    return np.linalg.svd(G, compute_uv=False)[:, 0]


def sweep_norm(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, w_scale: float,
               points: int = 3000) -> float:
    """Peak of ``sigma_max(G(jw))`` over a log grid ``w_scale * [1e-5, 1e5]`` rad/s, refined twice
    around the grid maximum, including w = 0 and the feedthrough (w -> inf)."""
    w = np.concatenate([[0.0], w_scale * np.logspace(-5.0, 5.0, points)])
    s = _sigma_max(A, B, C, D, w)
    for _ in range(2):
        i = int(np.argmax(s))
        lo, hi = w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]
        w = np.linspace(lo, hi, 401)
        s = np.maximum(s.max(), _sigma_max(A, B, C, D, w))
    d_inf = float(np.linalg.svd(D, compute_uv=False)[0]) if D.size else 0.0
    return max(float(np.max(s)), d_inf)


def riccati_gamma(p: GeneralizedPlant) -> float | None:
    """The H-infinity optimum without pole region (control.hinfsyn, SB10AD), or None when the
    Riccati method's assumptions fail for this plant."""
    nu, ny = p.B2.shape[1], p.C2.shape[0]
    D22 = np.zeros((ny, nu)) if p.D22 is None else p.D22
    P = control.ss(p.A, np.hstack([p.B1, p.B2]), np.vstack([p.C1, p.C2]),
                   np.block([[p.D11, p.D12], [p.D21, D22]]))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _, _, gam, _ = control.hinfsyn(P, ny, nu)
    except Exception:  # slycot raises its own error classes for failed assumptions
        return None
    gam = float(gam)
    return gam if np.isfinite(gam) and gam > 0 else None


def verify(p: GeneralizedPlant, k: Controller, region: LmiRegion, gamma_claimed: float | None,
           w_scale: float, riccati: float | None) -> Verification:
    """Check the closed loop of ``p`` and ``k``; raise VerificationError naming the failed check.

    ``gamma_claimed`` is the LMI level (None for a published controller: no norm bound to check);
    ``w_scale`` [rad/s] centres the frequency sweep; ``riccati`` is :func:`riccati_gamma`.
    """
    mats = closed_loop(p, k)
    if not all(np.all(np.isfinite(m)) for m in mats):
        raise VerificationError("the recovered controller is not finite; relax the pole region or gamma bound")
    poles = np.linalg.eigvals(mats[0])
    margin = max(region.value(z) for z in poles)
    if np.any(poles.real >= 0.0):
        raise VerificationError(f"closed loop unstable (poles {_fmt(poles)} rad/s); relax the pole region")
    if margin >= 0.0:
        outside = [z for z in poles if region.value(z) >= 0.0]
        raise VerificationError(f"closed-loop pole(s) {_fmt(np.array(outside))} rad/s outside the {region.describe()}; "
                                "relax the region or use solver 'clarabel'")
    norm, peak = slycot_norm(*mats)
    sweep = sweep_norm(*mats, w_scale=w_scale)
    if not abs(sweep - norm) <= SWEEP_RTOL * norm:
        raise VerificationError(f"H-infinity norm check disagrees: AB13DD {norm:.6g} vs sweep {sweep:.6g}")
    if riccati is not None and norm < riccati * (1.0 - RICCATI_RTOL):
        raise VerificationError(f"||T_we||_inf = {norm:.6g} is below the Riccati optimum {riccati:.6g}: "
                                "the norm computation or SB10AD is wrong")
    if gamma_claimed is None:
        pass
    elif norm > gamma_claimed * (1.0 + GAMMA_RTOL):
        raise VerificationError(f"||T_we||_inf = {norm:.6g} exceeds the LMI gamma {gamma_claimed:.6g}; "
                                "relax the pole region or use solver 'clarabel'")
    elif riccati is not None and gamma_claimed < riccati * (1.0 - RICCATI_RTOL):
        raise VerificationError(f"LMI gamma {gamma_claimed:.6g} is below the Riccati optimum {riccati:.6g}: "
                                "the LMI solution is inaccurate; use solver 'clarabel'")
    return Verification(poles=poles, region_margin=float(margin), hinf_norm=norm, peak_frequency=peak,
                        sweep_norm=sweep, riccati_gamma=riccati, gamma_claimed=gamma_claimed)


def _fmt(z: np.ndarray) -> str:
    return ", ".join(f"{v.real:.6g}{v.imag:+.3g}j" if abs(v.imag) > 0 else f"{v.real:.6g}" for v in z)
