"""The feedback-linearization law through CasADi's CodeGenerator (SX code, static work arrays).

``casadi_sources(name, plant)`` emits two functions into one C file:

* ``NAME_feedback_linearization(s, sdot, p1, p2, u_aux) -> u``: the model's ``law`` as it is
  (V rel. neutral, unsaturated), the public entry point;
* ``NAME_law_and_gain(s, sdot, p1, p2, u_aux) -> (u, f2)``: the same law together with the
  gain f2 it divides by (``law_gain``; for the piecewise law, that of the branch it takes), with common subexpressions shared (``casadi.cse``; about 60 % of the
  instructions of calling law and gain apart).

CasADi writes a body for each; :func:`law_as_call` replaces that of
``NAME_feedback_linearization`` by a call of ``NAME_law_and_gain``'s body with the f2 pointer
null (the same u, bit for bit), so the law is in ``NAME_fl.c`` once (Cortex-M4 text 1386 -> 912 B
for the double-acting config; its API functions and SZ_* sizes stay CasADi's).

NAME_step does not call the exported ``NAME_law_and_gain`` across files: a second generation of
the same function (``static_aux``, nothing else added) gives CasADi's body of it, which
:func:`static_law` renames to the ``static`` function ``NAME_law_and_gain_sx`` that
``NAME.c`` carries. In one translation unit gcc inlines it into NAME_step, so CasADi's calling
convention (the arg/res pointer arrays and the null check of each of them) folds away and the
law's intermediates stay in registers: 81-86 fewer instructions per NAME_step on x86-64 gcc -O2
(docs/benchmarks.md). Both generations emit the same statements for
the same expression graph (a test compares them), so the exported function still tests what
NAME_step runs.

Options: no ``with_mem`` (it pulls in malloc), no export attributes, ``casadi_real`` left to the
including header (NAME_real_t), ``casadi_int`` = int, and no ``<math.h>`` of CasADi's own: the
wrapper template includes it, mapped to the float functions, only when a libm call appears.

CasADi writes every constant as a double literal, some of them inline (``a1=(2.*a1);`` for
twice, ``(1./a1)`` for inv), which makes a float build compute in double. :func:`cast_literals`
rewrites each floating literal of the SX statements ``aNN=...;`` into ``((casadi_real)LIT)``:
a compile-time conversion, so the float build does single-precision arithmetic only (a test
checks the Cortex-M4 objects with nm) and no -Wconversion warning remains to silence.
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca

# libm functions CasADi's SX code generation can call (casadi/core/casadi_calculus.hpp op names).
_LIBM = ("sqrt", "pow", "exp", "log", "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh",
         "cosh", "tanh", "fabs", "floor", "ceil", "fmin", "fmax", "fmod", "erf", "log1p", "expm1",
         "copysign", "hypot", "asinh", "acosh", "atanh", "log10")


_STATEMENT = re.compile(r"^\s+a\d+=.*;$")
_FLOAT_LITERAL = re.compile(r"(?<![\w.])(?:\d+\.\d*|\.\d+)(?:[eE][+-]?\d+)?(?![\w.])|(?<![\w.])\d+[eE][+-]?\d+(?![\w.])")


def cast_literals(source: str) -> str:
    """Wrap every floating literal of CasADi's SX statements in ``((casadi_real)...)``."""
    lines = []
    for line in source.split("\n"):
        if _STATEMENT.match(line):
            line = _FLOAT_LITERAL.sub(lambda m: f"((casadi_real){m.group(0)})", line)
        lines.append(line)
    return "\n".join(lines)


@dataclass(frozen=True)
class CasadiSources:
    """The CasADi output, as text, and what the wrapper needs to know about it."""

    source: str        # the .c body
    header: str        # the declarations and SZ_* macros
    static_law: str    # CasADi's body of NAME_law_and_gain as static NAME_law_and_gain_sx (and static helpers)
    libm: tuple[str, ...]  # libm functions the body calls
    casadi_version: str


def _renamed(fn: ca.Function, name: str) -> ca.Function:
    """``fn`` under ``name``, its outputs through common-subexpression elimination."""
    sx_in = fn.sx_in()
    return ca.Function(name, sx_in, [ca.cse(e) for e in fn.call(sx_in)], fn.name_in(), fn.name_out())


def law_and_gain(plant: Any, name: str = "law_and_gain") -> ca.Function:
    """``(s, sdot, p1, p2, u_aux) -> (u, f2)`` from the model's ``law`` and ``gain``, CSE'd.

    The Python reference evaluates this same function, so both run one expression graph."""
    x = plant.law.sx_in()
    u = plant.law.call(x)[0]
    f2 = plant.law_gain.call(x)[0]
    both = ca.cse(ca.vertcat(u, f2))
    return ca.Function(name, x, [both[0], both[1]], plant.law.name_in(), ["u", "f2"])


def law_as_call(source: str, law_name: str, both_name: str) -> str:
    """``source`` with the body CasADi wrote for ``law_name`` (``-> u``) replaced by a call of
    the body of ``both_name`` (``-> (u, f2)``, defined before it) with the f2 result pointer
    null, which CasADi's code skips. Both bodies compute u by the same operations on the same
    expression graph (``law_and_gain`` CSEs the very ``law``), so the result has the same bits;
    the law is in ``NAME_fl.c`` once: about 480 B less Cortex-M4 text. The signature, the API
    functions and the SZ_* sizes stay CasADi's (SZ_RES of ``law_name`` is 1: the two-pointer
    array is local).

    Raises
    ------
    ValueError
        When the text does not have the expected shape.
    """
    def body(fn: str) -> re.Match[str]:
        m = re.search(rf"^/\* {re.escape(fn)}:[^\n]*\*/\nstatic int (casadi_f\d+)\(([^\n]*?)\) {{\n.*?^}}$", source, re.M | re.S)
        if m is None:
            raise ValueError(f"unexpected CasADi output: no static body of {fn}")
        return m
    def sizes(fn: str) -> dict[str, int]:
        m = re.search(rf"^int {re.escape(fn)}_work\(.*?\n}}$", source, re.M | re.S)
        found = dict(re.findall(r"if \((sz_\w+)\) \*\1 = (\d+);", m.group(0))) if m else {}
        if set(found) != {"sz_arg", "sz_res", "sz_iw", "sz_w"}:
            raise ValueError(f"unexpected CasADi output: no work sizes of {fn}")
        return {k: int(v) for k, v in found.items()}

    law, both = body(law_name), body(both_name)
    if both.start() > law.start():
        raise ValueError(f"unexpected CasADi output: {both_name} not before {law_name}")
    # the call hands the law's arg, iw and w arrays, which callers size by the law's own
    # NAME_work figures, to the other body: they must be large enough for it
    need, have = sizes(both_name), sizes(law_name)
    if any(need[k] > have[k] for k in ("sz_arg", "sz_iw", "sz_w")):
        raise ValueError(f"{law_name}'s work sizes {have} are smaller than {both_name}'s {need}")
    call = (f"static int {law.group(1)}({law.group(2)}) {{\n"
            f"  /* {both_name} without its second output: the same u, bit for bit (pneucascade) */\n"
            "  casadi_real* res2[2];\n  res2[0] = res[0];\n  res2[1] = 0;\n"
            f"  return {both.group(1)}(arg, res2, iw, w, mem);\n}}")
    head = source[law.start():law.start(1) - len("static int ")]
    return source[:law.start()] + head + call + source[law.end():]


_AUX_START = "/* Add prefix to internal symbols */"
_AUX_END = "/* Configuration this file was compiled with */"
_KNOWN = {"casadi_real", "casadi_int"}


def static_law(source: str, fn_name: str, static_name: str) -> str:
    """CasADi's body of ``fn_name`` in ``source`` (a generation of that one function with
    ``static_aux``) as the static function ``static_name``, preceded by the static helpers it
    uses (``casadi_sq``, ...), without CasADi's prefix macros, its non-static configuration
    functions and its sparsity patterns (unused there).

    Raises
    ------
    ValueError
        When the text does not have the expected shape, or the body refers to a CasADi name
        that the extract does not define.
    """
    lines = source.split("\n")
    try:
        a, b = lines.index(_AUX_START), lines.index(_AUX_END)
    except ValueError as err:
        raise ValueError("unexpected CasADi output: no prefix/configuration section") from err
    aux = "\n".join(line for line in lines[a + 1:b] if not line.startswith("#define casadi_")).strip()
    m = re.search(rf"^/\* {re.escape(fn_name)}:.*\*/\nstatic int (casadi_f\d+)\(.*?^}}$", source, re.M | re.S)
    if m is None:
        raise ValueError(f"unexpected CasADi output: no static body of {fn_name}")
    body = re.sub(rf"\b{m.group(1)}\b", static_name, m.group(0))
    text = (aux + "\n\n" if aux else "") + body + "\n"
    defined = set(re.findall(r"^static \w+ (casadi_\w+)\(", aux, re.M))
    unknown = set(re.findall(r"\bcasadi_\w+", text)) - _KNOWN - defined
    exported = [line for line in aux.split("\n") if re.match(r"[A-Za-z_]", line) and not line.startswith("static ")]
    if unknown or exported:
        raise ValueError(f"unexpected CasADi output for {fn_name}: undefined {sorted(unknown)}, "
                         f"non-static {exported}")
    return text


_MACRO_BLOCK = re.compile(r"^#ifndef (casadi_real|casadi_int)\n#define \1 [^\n]*\n#endif\n\n?", re.M)


def public_header(header: str, name: str) -> str:
    """CasADi's header with its ``casadi_real`` / ``casadi_int`` macros resolved: the types
    written out (``NAME_real_t``, ``int``) and the ``#ifndef casadi_real / #define`` blocks
    dropped, so that ``NAME_fl.h`` defines neither macro for its includers (another
    CasADi-generated header in the same firmware keeps its own). ``NAME_fl.c`` and ``NAME.c``
    define them for themselves.

    Raises
    ------
    ValueError
        When a ``casadi_real`` or ``casadi_int`` remains (an unexpected header shape).
    """
    text = _MACRO_BLOCK.sub("", header)
    text = re.sub(r"\bcasadi_real\b", f"{name}_real_t", text)
    text = re.sub(r"\bcasadi_int\b", "int", text)
    if re.search(r"\bcasadi_(real|int)\b", text) or "#define casadi" in text:
        raise ValueError("unexpected CasADi header: casadi_real/casadi_int left")
    return text


def casadi_sources(name: str, plant: Any) -> CasadiSources:
    """Generate ``NAME_fl.c`` content with CasADi and return it as text.

    Parameters
    ----------
    name:
        The C prefix; CasADi derives its internal prefix ``NAME_fl_`` from the file name.
    plant:
        ``model.PlantModel`` (its SX functions ``law`` and ``gain``).
    """
    law = _renamed(plant.law, f"{name}_feedback_linearization")
    both = law_and_gain(plant, f"{name}_law_and_gain")
    with tempfile.TemporaryDirectory(prefix="pneucascade-casadi-") as tmp:
        opts = {"with_header": True, "with_export": False, "with_mem": False, "include_math": False,
                "casadi_real": f"{name}_real_t", "casadi_int": "int"}
        cg = ca.CodeGenerator(f"{name}_fl.c", opts)
        cg.add(both)
        cg.add(law)
        cg.generate(str(Path(tmp)) + "/")
        source = law_as_call(cast_literals((Path(tmp) / f"{name}_fl.c").read_text()), law.name(), both.name())
        header = public_header((Path(tmp) / f"{name}_fl.h").read_text(), name)
        # the same function alone, helpers static, for the copy that NAME.c inlines
        cg = ca.CodeGenerator(f"{name}_law.c", {**opts, "with_header": False, "static_aux": True})
        cg.add(both)
        cg.generate(str(Path(tmp)) + "/")
        inlined = static_law(cast_literals((Path(tmp) / f"{name}_law.c").read_text()), f"{name}_law_and_gain",
                             f"{name}_law_and_gain_sx")
    calls = tuple(f for f in _LIBM if re.search(rf"\b{f}\s*\(", source))
    return CasadiSources(source=source.rstrip() + "\n", header=header.rstrip() + "\n", static_law=inlined,
                         libm=calls, casadi_version=ca.__version__)
