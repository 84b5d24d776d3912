"""Feedback linearization (paper eqs. 9-11), derived from the design ODE by Lie derivatives.

The design ODE is affine in the input: ``xdot = f(x) + g(x) u``. For an output ``y = h(x)``,
``dy/dt = L_f h + L_g h u`` with ``L_f h = dh/dx f`` and ``L_g h = dh/dx g``. When ``L_g h != 0``
the law ``u = (u_aux - L_f h) / L_g h`` gives ``dy/dt = u_aux`` (eq. 11). Here ``f1 = L_f h`` (the
drift) and ``f2 = L_g h`` (the gain) are computed by CasADi differentiation of ``design_ode``,
never typed in, for

* ``"pressure_difference"``: ``h = p1 - p2`` [Pa] (rodless cylinder, paper eq. 9-10);
* ``"force"``: ``h = A1 p1 - A2 p2`` [N] (double-acting cylinder, the paper's "or force").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

Output = Literal["pressure_difference", "force"]


def output_expression(kind: Output, x: ca.SX, a1: float, a2: float) -> ca.SX:
    """The linearized output h(x) for state ``x = [s, sdot, p1, p2]``."""
    if kind == "pressure_difference":
        return x[2] - x[3]
    return a1 * x[2] - a2 * x[3]


def drift_and_input_fields(design_ode: ca.Function) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``(x, f, g)`` with ``design_ode(x, u) = f(x) + g(x) u``.

    Raises ``ValueError`` if ``design_ode`` is not affine in ``u`` (structurally).
    """
    x = ca.SX.sym("x", design_ode.size1_in(0))
    u = ca.SX.sym("u")
    xdot = design_ode(x, u)
    g = ca.jacobian(xdot, u)
    if ca.depends_on(g, u):
        raise ValueError("design_ode is not affine in u")
    f = ca.substitute(xdot, u, ca.SX(0))
    return x, f, g


def lie(h: ca.SX, x: ca.SX, field: ca.SX) -> ca.SX:
    """Lie derivative ``L_field h = (dh/dx) field``."""
    return ca.mtimes(ca.jacobian(h, x), field)


@dataclass(frozen=True)
class Linearization:
    """The law (10) and its parts as SX functions (inputs scalars, SI units).

    ``law(s, sdot, p1, p2, u_aux) -> u`` [V rel. neutral], u_aux in [y-unit/s];
    ``gain(s, p1, p2) -> f2`` [y-unit/(s V)]; ``drift(s, sdot, p1, p2) -> f1`` [y-unit/s];
    y-unit is Pa for "pressure_difference", N for "force".
    """

    output: Output
    law: ca.Function
    gain: ca.Function
    drift: ca.Function
    law_gain: ca.Function | None = None   # (s, sdot, p1, p2, u_aux) -> f2 of the branch the law uses


def derive(design_ode: ca.Function, output: Output, a1: float, a2: float) -> Linearization:
    """Derive f1, f2 and the law from ``design_ode`` (state ``[s, sdot, p1, p2]``)."""
    x, f, g = drift_and_input_fields(design_ode)
    h = output_expression(output, x, a1, a2)
    f1, f2 = lie(h, x, f), lie(h, x, g)
    if ca.depends_on(f2, x[1]):
        raise ValueError("the gain f2 depends on the velocity; expected f2(s, p1, p2)")
    names = ("s", "sdot", "p1", "p2")
    sc = [ca.SX.sym(n) for n in names]
    u_aux = ca.SX.sym("u_aux")
    sub = lambda e: ca.substitute(e, x, ca.vertcat(*sc))  # noqa: E731
    f1s, f2s = sub(f1), sub(f2)
    u = (u_aux - f1s) / f2s
    law = ca.Function("feedback_linearization", [*sc, u_aux], [u], [*names, "u_aux"], ["u"])
    gain = ca.Function("gain", [sc[0], sc[2], sc[3]], [f2s], ["s", "p1", "p2"], ["f2"])
    drift = ca.Function("drift", sc, [f1s], list(names), ["f1"])
    return Linearization(output=output, law=law, gain=gain, drift=drift)


def derive_piecewise(ode_plus: ca.Function, ode_minus: ca.Function, output: Output, a1: float, a2: float
                     ) -> Linearization:
    """The exact inversion of a valve whose flow is affine in u on each side of neutral.

    ``dy/dt = f1 + f2+ u`` for ``u >= 0`` and ``f1 + f2- u`` for ``u <= 0`` (both from
    :func:`derive` on the branch ODEs; f1 is the same, the flows at u = 0). With both gains
    positive, ``u`` has the sign of ``u_aux - f1``, which picks the branch:
    ``u = (u_aux - f1) / f2+`` if ``u_aux >= f1`` else ``(u_aux - f1) / f2-``. ``gain`` is the
    smaller of the two (the conservative one), ``law_gain`` the one the law divides by.
    """
    plus, minus = derive(ode_plus, output, a1, a2), derive(ode_minus, output, a1, a2)
    names = ("s", "sdot", "p1", "p2")
    sc = [ca.SX.sym(n) for n in names]
    u_aux = ca.SX.sym("u_aux")
    f1 = plus.drift(*sc)
    g_plus, g_minus = plus.gain(sc[0], sc[2], sc[3]), minus.gain(sc[0], sc[2], sc[3])
    up = u_aux - f1 >= 0
    g = ca.if_else(up, g_plus, g_minus)
    law = ca.Function("feedback_linearization", [*sc, u_aux], [(u_aux - f1) / g], [*names, "u_aux"], ["u"])
    law_gain = ca.Function("law_gain", [*sc, u_aux], [g], [*names, "u_aux"], ["f2"])
    gain = ca.Function("gain", [sc[0], sc[2], sc[3]], [ca.fmin(g_plus, g_minus)], ["s", "p1", "p2"], ["f2"])
    drift = ca.Function("drift", sc, [f1], list(names), ["f1"])
    return Linearization(output=output, law=law, gain=gain, drift=drift, law_gain=law_gain)


# ----------------------------------------------------------------------------------------------
# Checks (used by the tests; each returns data so a test can assert on it and see it fail)


@dataclass(frozen=True)
class ClosedLoopCheck:
    """Residual ``r = dy/dt(x, law(x, u_aux)) - u_aux`` of a law substituted into the model.

    Symbolic part: ``dy/dt`` is first shown affine in ``u`` (its second derivative in ``u`` has
    no structural non-zero), so ``dy/dt = a(x) + b(x) u`` exactly with ``a = dy/dt(x, 0)`` and
    ``b = d(dy/dt)/du`` taken from the model. The residual ``a + b law - u_aux`` is then passed
    through common-subexpression elimination and rebuilt, which lets CasADi's construction rules
    (``b * (c / b) = c``, ``a + (w - a) = w``, ``w - w = 0``) cancel what cancels exactly.
    ``structurally_zero``: the result depends on none of ``s, sdot, p1, p2, u_aux``.
    Numeric part, on the grid, with the law substituted directly into ``design_ode``:
    ``max_abs_residual`` [y-unit/s] and ``max_rel_residual`` (divided by the largest |u_aux|,
    |f1| on the grid).
    """

    affine_in_u: bool
    structurally_zero: bool
    structural_nonzeros: int
    max_abs_residual: float
    max_rel_residual: float


def closed_loop_residual(design_ode: ca.Function, law: ca.Function, output: Output, a1: float, a2: float
                         ) -> tuple[ca.SX, ca.SX]:
    """``(z, r)``: symbols ``z = [s, sdot, p1, p2, u_aux]`` and the residual
    ``dh/dx design_ode(x, law(z)) - u_aux`` with the law substituted directly (no splitting)."""
    z = ca.SX.sym("z", 5)
    x = z[:4]
    u = law(z[0], z[1], z[2], z[3], z[4])
    h = output_expression(output, x, a1, a2)
    ydot = ca.mtimes(ca.jacobian(h, x), design_ode(x, u))
    return z, ydot - z[4]


def structural_residual(design_ode: ca.Function, law: ca.Function, output: Output, a1: float, a2: float
                        ) -> tuple[bool, ca.SX, ca.SX]:
    """``(affine, z, r)``: the affine-split residual after CSE and rebuilding (see ClosedLoopCheck)."""
    z = ca.SX.sym("z", 5)
    x = z[:4]
    u = ca.SX.sym("u")
    h = output_expression(output, x, a1, a2)
    ydot = ca.mtimes(ca.jacobian(h, x), design_ode(x, u))
    b = ca.jacobian(ydot, u)
    affine = ca.jacobian(b, u).nnz() == 0
    a = ca.substitute(ydot, u, ca.SX(0))
    r = ca.cse(a + b * law(z[0], z[1], z[2], z[3], z[4]) - z[4])
    r = ca.Function("residual", [z], [r])(z)  # rebuild: construction-time simplification
    return affine, z, r


def check_closed_loop(design_ode: ca.Function, law: ca.Function, output: Output, a1: float, a2: float,
                      grid: np.ndarray, drift: ca.Function) -> ClosedLoopCheck:
    """Substitute ``law`` into ``design_ode`` and test the residual symbolically and on ``grid``.

    ``grid`` has shape (N, 5): rows ``[s, sdot, p1, p2, u_aux]``.
    """
    affine, zs, rs = structural_residual(design_ode, law, output, a1, a2)
    nnz = ca.jacobian(rs, zs).nnz()
    structural = affine and nnz == 0 and not ca.depends_on(rs, zs)
    z, r = closed_loop_residual(design_ode, law, output, a1, a2)
    fr = ca.Function("r", [z], [r]).map(grid.shape[0])
    res = np.abs(np.asarray(fr(grid.T)).ravel())
    f1 = np.abs(np.asarray(drift.map(grid.shape[0])(*grid[:, :4].T)).ravel())
    scale = max(float(np.max(np.abs(grid[:, 4]))), float(np.max(f1)), 1.0)
    return ClosedLoopCheck(affine_in_u=bool(affine), structurally_zero=bool(structural),
                           structural_nonzeros=int(nnz), max_abs_residual=float(np.max(res)),
                           max_rel_residual=float(np.max(res)) / scale)


def lie_chain(design_ode: ca.Function, h_of_x, depth: int) -> list[ca.Function]:
    """``[L_g h, L_g L_f h, ..., L_g L_f^(depth-1) h]`` as SX functions of the state x.

    ``h_of_x`` maps the SX state to the output expression. The relative degree is the index
    (1-based) of the first entry that is not identically zero; an entry with no structural
    non-zero (``fn.nnz_out(0) == 0``) is zero for every state.
    """
    x, f, g = drift_and_input_fields(design_ode)
    out, h = [], h_of_x(x)
    for k in range(depth):
        out.append(ca.Function(f"LgLf{k}h", [x], [lie(h, x, g)]))
        h = lie(h, x, f)
    return out
