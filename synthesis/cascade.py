"""The cascade position model the GPC is designed on (paper eqs. 40-42), as a CARIMA model.

The inner loop ``dy/dt = u_aux``, ``u_aux = K(s) (y - y_ref)`` (paper sign convention, eq. 43
is negative) closes to ``G_cl = y / y_ref = -K / (s - K) = -num / (s den - num)`` (eq. 41 for
a first-order K). Its DC gain is ``-num(0) / -num(0) = 1`` whenever ``num(0) != 0``: the inner
loop tracks a constant reference exactly; :func:`position_model` checks it numerically.

Units of the GPC model (the paper's numbers imply them, see docs/paper-notes.md): the model
input is the **force** ``F = u_scale * y_ref`` [N] and the model output the **cylinder
position** ``s = y_scale * load`` [m], so ``G_position = G_cl / (M s^2)`` with ``M`` the
equivalent mass at the cylinder [kg] (eqs. 5, 42). ``u_scale`` is the piston area A [m^2 = N/Pa]
when ``y_ref`` is a pressure difference (rodless cylinder) and 1 when it is a force
(double-acting); ``y_scale`` is the pulley radius r [m/rad] for a rotary arm and 1 for a linear
axis. In these units the paper's lambda = 5e-6 [m^2/N^2] carries over.

The ZOH discretisation at the outer sample time gives ``A(z^-1) y(t) = z^-d B(z^-1) u(t-1)``
(eq. 27, C = 1): no pure delay, so d = 0 and ``B = [b0, b1, ...]`` are the coefficients of the
pulse transfer function ``z^-1 B(z^-1) / A(z^-1)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.linalg import expm

from pneucascade.config import Config
from pneucascade.errors import InfeasibleError
from pneucascade.model.mechanics import design_equivalent_mass_kg, load_mass_kg

_DC_TOL = 1e-9


@dataclass(frozen=True)
class CascadeModel:
    """The outer-loop design model.

    Attributes
    ----------
    M:
        Equivalent mass at the cylinder [kg] used in ``G_position = G_cl / (M s^2)``.
    mass_source:
        "config" (``controller.gpc.equivalent_mass_kg``) or "mechanics" (computed from the arm).
    Ts:
        Outer sample time [s].
    inner_num, inner_den:
        ``G_cl(s) = y / y_ref`` (dimensionless), descending powers of s.
    num, den:
        ``G_position(s)`` [m/N], descending powers of s.
    A:
        ``[1, a1, ..., a_na]``, coefficients of z^-1 (eq. 27).
    B:
        ``[b0, ..., b_nb]`` [m/N], coefficients of z^-1 (eq. 27).
    d:
        Pure delay in samples (eq. 27).
    inner_dc_gain:
        ``G_cl(0)``, computed (1 up to rounding).
    y_scale:
        Model output per load-coordinate unit: m/rad (rotary arm) or 1 (linear axis).
    u_scale:
        Model input per inner-reference unit: N/Pa = A (rodless) or 1 (double-acting, y_ref in N).
    load_unit, ref_unit:
        "rad" or "m"; "Pa" or "N": the SI units of the GPC's measured output and of its output
        ``y_ref``.
    inner_source:
        ``HinfDesign.source``: "synthesize" or "published".
    """

    M: float
    mass_source: Literal["config", "mechanics"]
    Ts: float
    inner_num: np.ndarray
    inner_den: np.ndarray
    num: np.ndarray
    den: np.ndarray
    A: np.ndarray
    B: np.ndarray
    d: int
    inner_dc_gain: float
    y_scale: float
    u_scale: float
    load_unit: Literal["rad", "m"]
    ref_unit: Literal["Pa", "N"]
    inner_source: str

    @property
    def units(self) -> dict[str, str]:
        """The units of every quantity of the model, for reports and codegen."""
        return {
            "model_input": "N (force at the cylinder, u = u_scale * y_ref)",
            "model_output": "m (cylinder position, y = y_scale * load coordinate)",
            "M": "kg (equivalent mass at the cylinder)",
            "B": "m/N",
            "load_coordinate": self.load_unit,
            "y_ref": f"{self.ref_unit} ({'pressure difference p1 - p2' if self.ref_unit == 'Pa' else 'force A1 p1 - A2 p2'})",
            "y_scale": f"m per {self.load_unit}",
            "u_scale": f"N per {self.ref_unit}",
            "Ts": "s",
        }

    def to_json(self) -> dict[str, Any]:
        return {
            "M": self.M, "mass_source": self.mass_source, "Ts": self.Ts,
            "inner_num": self.inner_num.tolist(), "inner_den": self.inner_den.tolist(),
            "inner_dc_gain": self.inner_dc_gain, "inner_source": self.inner_source,
            "num": self.num.tolist(), "den": self.den.tolist(),
            "A": self.A.tolist(), "B": self.B.tolist(), "d": self.d,
            "y_scale": self.y_scale, "u_scale": self.u_scale, "units": self.units,
        }

    def summary(self) -> str:
        poles = np.roots(self.inner_den)
        return "\n".join([
            f"cascade model: G_position = G_cl / (M s^2), M = {self.M:.6g} kg ({self.mass_source}), "
            f"inner K(s) {self.inner_source}",
            f"  G_cl(0) = {self.inner_dc_gain:.12g}; inner poles "
            + ", ".join(f"{p.real:.4g}{p.imag:+.4g}j" for p in poles) + " rad/s",
            f"  units: force N -> position m; y = {self.y_scale:.6g} m/{self.load_unit} * load, "
            f"u = {self.u_scale:.6g} N/{self.ref_unit} * y_ref",
            f"  ZOH Ts = {self.Ts * 1e3:g} ms, d = {self.d}",
            "  A(z^-1) = [" + ", ".join(f"{a:.6g}" for a in self.A) + "]",
            "  B(z^-1) = [" + ", ".join(f"{b:.6g}" for b in self.B) + "] m/N",
        ])


def inner_closed_loop(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``G_cl = -K / (s - K)`` for ``dy/dt = u_aux = K(s) (y - y_ref)``.

    Parameters
    ----------
    num, den:
        ``K(s)``, descending powers of s, paper sign convention (eq. 43: negative gain).

    Returns
    -------
    (num_cl, den_cl):
        ``y / y_ref``, descending powers of s, ``den_cl`` monic.
    """
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if num.size == 0 or den.size == 0 or len(num) > len(den):
        raise InfeasibleError("inner controller K(s) must be a proper transfer function with nonzero numerator")
    num_cl = -num
    den_cl = np.polysub(np.polymul([1.0, 0.0], den), num)
    lead = den_cl[0]
    return num_cl / lead, den_cl / lead


def zoh_carima(num: np.ndarray, den: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretisation of a strictly proper ``num(s)/den(s)`` into ``z^-1 B(z^-1) / A(z^-1)``.

    A(z^-1) has the roots ``exp(p Ts)`` of the continuous poles p (exact for repeated poles,
    where the eigenvalues of the discrete state matrix are not); B comes from the discrete
    Markov parameters ``h_k = C Ad^(k-1) Bd``.

    Parameters
    ----------
    num, den:
        Descending powers of s, ``len(num) < len(den)``.
    Ts:
        Sample time [s].

    Returns
    -------
    (A, B):
        ``A = [1, a1, ..., a_n]`` and ``B = [b0, ..., b_(n-1)]``, coefficients of z^-1.
    """
    den = np.asarray(den, dtype=float)
    num = np.asarray(num, dtype=float) / den[0]
    den = den / den[0]
    n = len(den) - 1
    num = np.concatenate([np.zeros(n - len(num)), num])  # n coefficients: s^(n-1) .. s^0
    # controllable canonical form: x' = Ac x + e_n u, y = c x, c = num ascending
    Ac = np.zeros((n, n))
    Ac[:-1, 1:] = np.eye(n - 1)
    Ac[-1, :] = -den[1:][::-1]
    Bc = np.zeros(n)
    Bc[-1] = 1.0
    Cc = num[::-1]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = Ac * Ts
    aug[:n, n] = Bc * Ts
    phi = expm(aug)
    Ad, Bd = phi[:n, :n], phi[:n, n]
    A = np.real(np.poly(np.exp(np.roots(den) * Ts)))
    h = np.empty(n)
    x = Bd.copy()
    for k in range(n):  # h[k] = C Ad^k Bd: response at sample k+1 to a unit pulse at 0
        h[k] = Cc @ x
        x = Ad @ x
    B = np.array([sum(A[i] * h[j - i] for i in range(j + 1)) for j in range(n)])
    return A, B


def _equivalent_mass(cfg: Config, payload_kg: float = 0.0) -> tuple[float, Literal["config", "mechanics"]]:
    """M [kg] at the cylinder with ``payload_kg`` at the tip on top of the design load: a given
    ``controller.gpc.equivalent_mass_kg`` plus the payload's share, or the arm's mechanics."""
    given = cfg.controller.gpc.equivalent_mass_kg
    extra = load_mass_kg(cfg, payload_kg) - load_mass_kg(cfg, 0.0)
    if given is not None:
        return float(given) + float(extra), "config"
    return float(design_equivalent_mass_kg(cfg)) + float(extra), "mechanics"


def position_model(cfg: Config, inner: Any, payload_kg: float = 0.0, viscous_N_s_per_m: float = 0.0) -> CascadeModel:
    """Build ``G_position = G_cl / (M s^2)`` from the inner design and discretise it (ZOH).

    Parameters
    ----------
    cfg:
        The config (arm, cylinder, ``controller.sample_time_s``, optional
        ``controller.gpc.equivalent_mass_kg``).
    inner:
        ``synthesis.hinf.HinfDesign``; only its continuous ``num``, ``den`` (descending s) and
        ``source`` are used.
    payload_kg:
        Mass [kg] at the arm tip on top of ``load.tip_mass_kg`` (the payload the firmware is told
        with NAME_set_payload).
    viscous_N_s_per_m:
        Viscous friction [N s/m] at the cylinder in the model, ``G_cl / (M s^2 + c s)``; 0 (the
        GPC's own design model): the friction is a disturbance the integral action rejects.

    Raises
    ------
    InfeasibleError
        When the inner closed loop is not stable or has no unit DC gain.
    """
    num_cl, den_cl = inner_closed_loop(inner.num, inner.den)
    poles = np.roots(den_cl)
    if not np.all(np.isfinite(poles)) or np.any(poles.real >= 0.0):
        raise InfeasibleError("inner closed loop G_cl = -K/(s - K) is not stable; check the H-infinity design")
    dc = float(np.polyval(num_cl, 0.0) / np.polyval(den_cl, 0.0)) if den_cl[-1] != 0.0 else math.nan
    if not abs(dc - 1.0) < _DC_TOL:
        raise InfeasibleError(f"inner closed loop DC gain is {dc:.6g}, not 1 (K(0) must be nonzero)")
    M, mass_source = _equivalent_mass(cfg, payload_kg)
    num = num_cl / M
    den = np.polymul([1.0, viscous_N_s_per_m / M, 0.0], den_cl)
    Ts = cfg.controller.sample_time_s
    A, B = zoh_carima(num, den, Ts)
    rotary = cfg.arm.type == "rotary"
    rodless = cfg.cylinder.type == "rodless"
    return CascadeModel(
        M=M, mass_source=mass_source, Ts=Ts, inner_num=num_cl, inner_den=den_cl, num=num, den=den,
        A=A, B=B, d=0, inner_dc_gain=dc,
        y_scale=cfg.arm.pulley_radius_m if rotary else 1.0,
        u_scale=cfg.cylinder.area_1_m2 if rodless else 1.0,
        load_unit="rad" if rotary else "m", ref_unit="Pa" if rodless else "N",
        inner_source=str(getattr(inner, "source", "synthesize")),
    )
