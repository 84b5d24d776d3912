"""CasADi's float output calls the double libm functions (sqrt, pow, ...); the NAME_fl.c wrapper
maps them to the float versions. The shipped laws are polynomial and call none, so this test
uses a STAND-IN law (test only, never generated into generated/) whose expression has a sqrt
and a non-integer power, and checks the Cortex-M4 float object: no __aeabi_d* helper, and
sqrtf/powf instead of sqrt/pow (reference: arm-none-eabi-nm)."""

from __future__ import annotations

import subprocess
from dataclasses import dataclass

import casadi as ca
import pytest

from pneucascade.codegen import build
from pneucascade.codegen.casadi_law import casadi_sources
from pneucascade.codegen.render import render

from conftest import require_tool


@dataclass(frozen=True)
class _StandInPlant:
    """Stand-in with only the SX functions casadi_sources() reads."""

    law: ca.Function
    gain: ca.Function
    law_gain: ca.Function


def _stand_in() -> _StandInPlant:
    s, sd, p1, p2, ua = (ca.SX.sym(n) for n in ("s", "sdot", "p1", "p2", "u_aux"))
    f2 = ca.sqrt(p1 / 1e5) + (p2 / 1e5) ** 1.5 + 1.0 + s * s
    u = (ua - 2.0 * sd) / f2
    law = ca.Function("law", [s, sd, p1, p2, ua], [u], ["s", "sdot", "p1", "p2", "u_aux"], ["u"])
    gain = ca.Function("gain", [s, p1, p2], [f2], ["s", "p1", "p2"], ["f2"])
    law_gain = ca.Function("law_gain", [s, sd, p1, p2, ua], [f2], ["s", "sdot", "p1", "p2", "u_aux"], ["f2"])
    return _StandInPlant(law, gain, law_gain)


def test_libm_calls_map_to_float(tmp_path):
    require_tool(build.ARM_GCC)
    name = "standin"
    src = casadi_sources(name, _stand_in())
    assert {"sqrt", "pow"} <= set(src.libm)
    ctx = dict(name=name, uname=name.upper(), version="test", config_hash="0" * 64, casadi_version=src.casadi_version,
               casadi_source=src.source, casadi_header=src.header, libm=list(src.libm), ref_unit="Pa")
    (tmp_path / f"{name}_fl.c").write_text(render("fl.c.j2", "float", **ctx))
    (tmp_path / f"{name}_fl.h").write_text(render("fl.h.j2", "float", **ctx))
    (tmp_path / f"{name}.h").write_text(f"#ifndef STANDIN_USE_DOUBLE\n#define STANDIN_USE_DOUBLE 0\n#endif\n"
                                        f"#if STANDIN_USE_DOUBLE\ntypedef double {name}_real_t;\n#else\n"
                                        f"typedef float {name}_real_t;\n#endif\n")
    obj = tmp_path / "fl.o"
    cmd = [build.tool(build.ARM_GCC), *build.STRICT_FLAGS, *build.M4_FLAGS, "-I", str(tmp_path), "-c",
           str(tmp_path / f"{name}_fl.c"), "-o", str(obj)]
    subprocess.run(cmd, check=True, cwd=tmp_path)
    undefined = build.undefined_symbols([obj])
    assert not [s for s in undefined if s.startswith("__aeabi_d") or s == "__aeabi_f2d"], undefined
    assert "sqrtf" in undefined and "powf" in undefined and "sqrt" not in undefined and "pow" not in undefined
    # and the double build of the same file keeps the double functions
    subprocess.run([*cmd[:-3], "-DSTANDIN_USE_DOUBLE=1", "-c", str(tmp_path / f"{name}_fl.c"), "-o", str(obj)],
                   check=True, cwd=tmp_path)
    assert "sqrt" in build.undefined_symbols([obj])


def test_cast_literals_rewrites_only_floating_literals():
    from pneucascade.codegen.casadi_law import cast_literals

    src = "\n".join([
        "  a1=(2.*a1);", "  a2=1.0000000000000001e-05;", "  a3=(a1/700000.);", "  a4=arg[0]? arg[0][0] : 0;",
        "  a5=(1./a4);", "  a6=1e5;", "static const casadi_int casadi_s0[3] = {1, 1, 1};", "  *major = 3;",
        "/* CasADi 3.8.2 */"])
    out = cast_literals(src).split("\n")
    # expected text written by hand from C's grammar of floating constants (C99 6.4.4.2)
    assert out[0] == "  a1=(((casadi_real)2.)*a1);"
    assert out[1] == "  a2=((casadi_real)1.0000000000000001e-05);"
    assert out[2] == "  a3=(a1/((casadi_real)700000.));"
    assert out[3] == "  a4=arg[0]? arg[0][0] : 0;"
    assert out[4] == "  a5=(((casadi_real)1.)/a4);"
    assert out[5] == "  a6=((casadi_real)1e5);"
    assert out[6:] == src.split("\n")[6:]
