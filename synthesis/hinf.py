"""Inner pressure (or force) loop: H-infinity output feedback with an LMI pole region.

Sign convention (paper eqs. 15-16): the controller is ``u = K(s) y``. In the inner loop,
``u = u_aux = dy/dt`` [unit of y per s] and the controller acts on the tracking error,
``u_aux = K(s) (y - y_ref)``; K(s) is negative (paper eq. 43). The closed loop is
``G_cl = y / y_ref = -K / (s - K)``, with ``G_cl(0) = 1`` whenever it is stable.

:func:`design_inner` builds the inner-loop plant from the config and synthesises it with the
public :func:`synthesis.regional.hinfsyn` (Chilali-Gahinet LMIs, conditioned recovery,
independent verification: synthesis/conditioning.py, synthesis/verify.py), or takes the
published K(s); then it discretises and verifies the loop.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import control
import numpy as np

from pneucascade.config import Hinf
from pneucascade.errors import InfeasibleError
from . import discretize as disc
from . import regions as reg
from .conditioning import GAMMA_SLACK, REGION_SHRINK, Synthesized, recover, synthesize  # noqa: F401 (re-exported)
from .regional import hinfsyn
from .verify import Controller, GeneralizedPlant, VerificationError, riccati_gamma, verify

def inner_plant(spec: Hinf) -> GeneralizedPlant:
    """Generalized plant of the inner loop: paper eq. (39) with the config's weights.

    ``x = y``; ``w = (b, v)``; ``e = (weight_direct b - weight_performance y, weight_control u)``;
    ``dx/dt = weight_disturbance b + u``; measured ``y + weight_noise v``. With every weight 1
    this is eq. (39) as printed.
    """
    return GeneralizedPlant(
        A=np.zeros((1, 1)),
        B1=np.array([[spec.weight_disturbance, 0.0]]),
        B2=np.ones((1, 1)),
        C1=np.array([[-spec.weight_performance], [0.0]]),
        C2=np.ones((1, 1)),
        D11=np.array([[spec.weight_direct, 0.0], [0.0, 0.0]]),
        D12=np.array([[0.0], [spec.weight_control]]),
        D21=np.array([[0.0, spec.weight_noise]]),
    )


# ----------------------------------------------------------------------------------------------
# The inner loop


@dataclass(frozen=True)
class HinfDesign:
    """The inner-loop controller, continuous and discrete, with its verification.

    Conventions: ``u_aux = K(s) (y - y_ref)``; ``num``, ``den`` of K(s) in descending powers of s;
    ``closed_loop_num``, ``closed_loop_den`` of ``G_cl = y / y_ref`` in descending powers of s
    (unit DC gain); ``discrete_num``, ``discrete_den`` of K(z) in descending powers of z (equal
    length, so also ascending powers of z^-1 read the same way). Poles in rad/s (continuous) and
    in the z-plane (discrete, with the ZOH integrator plant). ``gamma`` is None for a published
    controller (no LMI).
    """

    source: Literal["synthesize", "published"]
    plant: GeneralizedPlant
    region: reg.LmiRegion
    AK: np.ndarray
    BK: np.ndarray
    CK: np.ndarray
    DK: np.ndarray
    num: np.ndarray
    den: np.ndarray
    closed_loop_num: np.ndarray
    closed_loop_den: np.ndarray
    poles: np.ndarray
    sample_time_s: float
    method: disc.Method
    prewarp_rad_s: float
    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: np.ndarray
    discrete_num: np.ndarray
    discrete_den: np.ndarray
    discrete_poles: np.ndarray
    gamma: float | None
    gamma_optimal: float | None
    hinf_norm: float
    sweep_norm: float
    riccati_gamma: float | None
    solver: str
    solve_seconds: float
    conditioning_t: float | None
    min_sv_I_minus_RS: float | None

    def to_json(self) -> dict:
        """Plain data for ``pneucascade synth --json`` (the "hinf" member)."""
        pairs = (lambda z: [[float(v.real), float(v.imag)] for v in np.asarray(z, dtype=complex)])
        return {
            "source": self.source,
            "convention": "u_aux = K(s) (y - y_ref); polynomials in descending powers of s (z)",
            "plant": self.plant.to_json(),
            "region": self.region.to_json(),
            "num": self.num.tolist(), "den": self.den.tolist(),
            "AK": self.AK.tolist(), "BK": self.BK.tolist(), "CK": self.CK.tolist(), "DK": self.DK.tolist(),
            "closed_loop_num": self.closed_loop_num.tolist(), "closed_loop_den": self.closed_loop_den.tolist(),
            "poles": pairs(self.poles),
            "sample_time_s": self.sample_time_s, "method": self.method, "prewarp_rad_s": self.prewarp_rad_s,
            "Ad": self.Ad.tolist(), "Bd": self.Bd.tolist(), "Cd": self.Cd.tolist(), "Dd": self.Dd.tolist(),
            "discrete_num": self.discrete_num.tolist(), "discrete_den": self.discrete_den.tolist(),
            "discrete_poles": pairs(self.discrete_poles),
            "gamma": self.gamma, "gamma_optimal": self.gamma_optimal,
            "hinf_norm": self.hinf_norm, "sweep_norm": self.sweep_norm, "riccati_gamma": self.riccati_gamma,
            "solver": self.solver, "solve_seconds": self.solve_seconds,
            "conditioning_t": self.conditioning_t, "min_sv_I_minus_RS": self.min_sv_I_minus_RS,
        }

    def summary(self) -> str:
        """Readable text for ``pneucascade synth``."""
        def poly(c: np.ndarray, var: str) -> str:
            deg = len(c) - 1
            return " ".join(f"{v:+.6g}{var}^{deg - i}" if deg - i > 1 else (f"{v:+.6g}{var}" if deg - i == 1 else f"{v:+.6g}")
                            for i, v in enumerate(c))

        def zs(z: np.ndarray) -> str:
            return ", ".join(f"{v.real:.5g}{v.imag:+.4g}j" if abs(v.imag) > 1e-12 else f"{v.real:.5g}" for v in z)

        gam = (f"gamma (LMI) {self.gamma:.6g} (optimum {self.gamma_optimal:.6g}), " if self.gamma is not None
               else "published controller, ")
        ric = f"{self.riccati_gamma:.6g}" if self.riccati_gamma is not None else "n/a"
        lines = [
            f"H-infinity inner loop ({self.source}): u_aux = K(s) (y - y_ref)",
            f"  K(s) = ({poly(self.num, 's')}) / ({poly(self.den, 's')})",
            f"  region: {self.region.describe()}",
            f"  closed-loop poles [rad/s]: {zs(self.poles)}",
            f"  {gam}||T_we||inf {self.hinf_norm:.6g} (slycot AB13DD; sweep {self.sweep_norm:.6g}), "
            f"Riccati lower bound {ric}",
            f"  discrete ({self.method}, Ts = {self.sample_time_s * 1e3:.4g} ms, prewarp {self.prewarp_rad_s:.4g} rad/s): "
            f"K(z) = ({poly(self.discrete_num, 'z')}) / ({poly(self.discrete_den, 'z')})",
            f"  discrete closed-loop poles (ZOH plant): {zs(self.discrete_poles)}",
            f"  solver {self.solver}, {self.solve_seconds * 1e3:.3g} ms",
        ]
        return "\n".join(lines)


def plant_ss(p: GeneralizedPlant) -> control.StateSpace:
    """``p`` as one StateSpace, inputs (w, u) and outputs (e, y), D22 = 0."""
    ny, nu = p.C2.shape[0], p.B2.shape[1]
    return control.ss(p.A, np.hstack([p.B1, p.B2]), np.vstack([p.C1, p.C2]),
                      np.block([[p.D11, p.D12], [p.D21, np.zeros((ny, nu))]]))


def region_dicts(spec: Hinf) -> list[dict]:
    """``controller.hinf.region`` as the list of tables :func:`hinfsyn` takes."""
    return [{k: v for k, v in dataclasses.asdict(r).items() if v is not None} for r in spec.region]


def _tf(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """SISO transfer function (num, den) in descending powers, den monic, num padded to len(den)."""
    den = np.real(np.poly(A)) if A.size else np.ones(1)
    num = np.real(np.poly(A - B @ C)) - den + float(D[0, 0]) * den if A.size else float(D[0, 0]) * np.ones(1)
    return num, den


def crossover(num: np.ndarray, den: np.ndarray) -> float:
    """Frequency [rad/s] where the inner loop gain ``|K(jw)/(jw)|`` crosses 1 (the largest such)."""
    w = np.logspace(-3, 7, 4001)
    mag = np.abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w)) / w
    above = np.nonzero(mag >= 1.0)[0]
    if above.size == 0:
        return float(w[0])
    i = int(above[-1])
    if i == len(w) - 1:
        return float(w[-1])
    lo, hi = w[i], w[i + 1]  # refine by bisection on log w
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        if abs(np.polyval(num, 1j * mid) / np.polyval(den, 1j * mid)) / mid >= 1.0:
            lo = mid
        else:
            hi = mid
    return float(math.sqrt(lo * hi))


def design_inner(spec: Hinf, inner_sample_time_s: float) -> HinfDesign:
    """Design, discretise and verify the inner-loop controller of ``spec`` at ``inner_sample_time_s`` [s].

    Raises InfeasibleError (one line, what to relax) when no verified controller exists.
    """
    plant = inner_plant(spec)
    region = reg.from_spec(spec.region)
    if spec.source == "published":
        num = np.trim_zeros(np.asarray(spec.published_num, dtype=float), "f")
        den = np.asarray(spec.published_den, dtype=float)
        num = np.concatenate([np.zeros(len(den) - len(num)), num]) if len(num) else np.zeros(len(den))
        ss = control.tf2ss(control.tf(num, den))
        k = Controller(AK=np.atleast_2d(ss.A), BK=np.atleast_2d(ss.B), CK=np.atleast_2d(ss.C),
                       DK=np.atleast_2d(ss.D))
        w = max(reg.frequency_scale(region), float(np.max(np.abs(np.roots(den)), initial=1.0)))
        try:
            check = verify(plant, k, region, gamma_claimed=None, w_scale=w, riccati=riccati_gamma(plant))
        except VerificationError as err:
            reason = str(err).split(";")[0]
            raise VerificationError(f"published K(s): {reason}; check controller.hinf.published_num, "
                                    "published_den and region") from None
        gamma = gamma_opt = None
        t_cond, min_sv = None, None
        solver, seconds = "none (published)", 0.0
        num, den = num / den[0], den / den[0]
    else:
        try:
            K, _, gamma, info = hinfsyn(plant_ss(plant), 1, 1, region=region_dicts(spec), solver=spec.solver,
                                        gamma_max=spec.gamma_max, riccati_bound=True)
        except InfeasibleError as err:  # name the config keys to relax
            text = str(err).replace("widen the pole region", "widen controller.hinf.region")
            raise type(err)(text.replace("exceeds gamma_max", "exceeds controller.hinf.gamma_max")) from None
        k = Controller(AK=np.asarray(K.A), BK=np.asarray(K.B), CK=np.asarray(K.C), DK=np.asarray(K.D))
        check, gamma_opt = info["verification"], info["gamma_optimal"]
        t_cond, min_sv = info["conditioning"]["t"], info["conditioning"]["min_sv_I_minus_RS"]
        solver, seconds = spec.solver, info["solve_seconds"]
        num, den = _tf(k.AK, k.BK, k.CK, k.DK)

    # Inner loop around the integrator: 1 - K/s = 0  <=>  s den - num = 0.
    cl_den = np.polysub(np.polymul([1.0, 0.0], den), num)
    cl_num = -np.asarray(num, dtype=float)
    cl_num = np.concatenate([np.zeros(len(cl_den) - len(cl_num)), cl_num])
    dc = cl_num[-1] / cl_den[-1] if cl_den[-1] != 0.0 else math.inf
    if not abs(dc - 1.0) <= 1e-9:
        raise VerificationError(f"inner closed loop y/y_ref has DC gain {dc:.6g}, not 1 (K(0) = 0?); "
                                "check controller.hinf")
    int_poles = np.sort_complex(np.roots(cl_den))
    if not np.allclose(int_poles, np.sort_complex(check.poles), rtol=1e-6, atol=1e-6 * float(np.max(np.abs(int_poles)))):
        raise VerificationError("closed-loop poles from the transfer function and from A_cl disagree")

    Ts = inner_sample_time_s
    prewarp = crossover(num, den) if spec.discretization == "tustin" else 0.0
    Ad, Bd, Cd, Dd = disc.discretize(k.AK, k.BK, k.CK, k.DK, Ts, spec.discretization, prewarp)
    dpoles = disc.discrete_closed_loop_poles(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), Ad, Bd, Cd, Dd, Ts)
    if np.any(np.abs(dpoles) >= 1.0):
        raise InfeasibleError(f"the discretised inner loop is unstable at Ts = {Ts:g} s (|z| up to "
                              f"{np.max(np.abs(dpoles)):.4g}); shorten controller.inner_sample_time_s or move the "
                              "pole region closer to the origin")
    dnum, dden = _tf(Ad, Bd, Cd, Dd)
    values = [k.AK, k.BK, k.CK, k.DK, num, den, Ad, Bd, Cd, Dd, dnum, dden, dpoles, check.poles]
    if not all(np.all(np.isfinite(v)) for v in values):
        raise VerificationError("the inner-loop controller is not finite; relax controller.hinf.region")
    return HinfDesign(
        source=spec.source, plant=plant, region=region, AK=k.AK, BK=k.BK, CK=k.CK, DK=k.DK,
        num=num, den=den, closed_loop_num=cl_num, closed_loop_den=cl_den, poles=check.poles,
        sample_time_s=Ts, method=spec.discretization, prewarp_rad_s=prewarp, Ad=Ad, Bd=Bd, Cd=Cd, Dd=Dd,
        discrete_num=dnum, discrete_den=dden, discrete_poles=dpoles, gamma=gamma, gamma_optimal=gamma_opt,
        hinf_norm=check.hinf_norm, sweep_norm=check.sweep_norm, riccati_gamma=check.riccati_gamma,
        solver=solver, solve_seconds=seconds, conditioning_t=t_cond, min_sv_I_minus_RS=min_sv,
    )
