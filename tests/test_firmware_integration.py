"""Issue 18: the generated C in real firmware builds.

* item 1: NAME.c refuses -ffast-math and -ffinite-math-only with #error (host gcc and clang, and
  arm-none-eabi-gcc for the Cortex-M4): under them its NaN guards would be compiled away;
* item 5: NAME_fl.h defines no casadi_real/casadi_int (two configs' headers and another
  CasADi-style header in one translation unit keep their own types); a library of one precision
  linked with a caller of the other fails to link, with and without --gc-sections; the header's
  VERSION, CONFIG_HASH, TS_US, HORIZON and INNER_RATE_MULTIPLE macros;
* item 8: a closed loop with the encoder quantised never stores a subnormal in NAME_t;
* item 9: a Makefile project that uses only the NAME_* variables of NAME.mk builds both configs
  into one -Werror image, linked with --gc-sections; CMake in-tree and out-of-tree, with the
  precision define propagated to the user of the target.

Expected values come from the config files (periods, horizon, version, the config hash in the
manifest), from the compilers' and linkers' return codes and messages, and from IEEE single
(numpy.finfo(float32).tiny, the smallest normal float).
"""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pneucascade import __version__
from pneucascade.codegen import build
from pneucascade.config import load_config

from conftest import CONFIGS, REPO, require_tool

GEN = REPO / "generated"
NAMES = ("paper_rodless", "paper_double_acting")
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wshadow", "-Wdouble-promotion", "-Wconversion", "-Werror"]


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)


# --- item 1: fast math refused


@pytest.mark.parametrize("flag", ["-ffast-math", "-ffinite-math-only"])
@pytest.mark.parametrize("cc", ["gcc", "clang", "arm-none-eabi-gcc"])
def test_fast_math_is_refused_at_compile_time(cc: str, flag: str, tmp_path: Path) -> None:
    exe = require_tool(cc)
    target = list(build.M4_FLAGS) if cc.startswith("arm") else ["-O2"]
    src = GEN / "paper_rodless" / "paper_rodless.c"
    base = [exe, *STRICT, *target, "-I", str(src.parent), "-c", str(src), "-o", str(tmp_path / "a.o")]
    assert _run(base, tmp_path).returncode == 0          # the control: the same build without the flag
    res = _run(base[:1] + [flag] + base[1:], tmp_path)
    assert res.returncode != 0, f"{cc} {flag} compiled NAME.c"
    assert "do not build with -ffast-math or -ffinite-math-only" in res.stderr, res.stderr


# --- item 5: header hygiene, ABI, macros

OTHER_CASADI_H = """\
/* another CasADi-generated header, as CasADi writes them: double and long long by default */
#ifndef OTHER_H
#define OTHER_H
#ifndef casadi_real
#define casadi_real double
#endif
#ifndef casadi_int
#define casadi_int long long int
#endif
int other_fun(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);
#endif
"""

BOTH_MAIN_C = """\
#include "paper_rodless.h"
#include "paper_rodless_fl.h"
#include "paper_double_acting.h"
#include "paper_double_acting_fl.h"
#if defined(casadi_real) || defined(casadi_int)
#error "a generated header leaked casadi_real/casadi_int"
#endif
#include "other_casadi.h"
/* the other header's types are its own (C99: a negative array size fails) */
typedef char other_real_is_double[sizeof(casadi_real) == sizeof(double) ? 1 : -1];
typedef char other_int_is_long_long[sizeof(casadi_int) == sizeof(long long int) ? 1 : -1];
int other_fun(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem)
{
    (void)iw; (void)w; (void)mem;
    *res[0] = *arg[0];
    return 0;
}

int main(void)
{
    static paper_rodless_t a;
    static paper_double_acting_t b;
    paper_rodless_in_t ia = {0};
    paper_double_acting_in_t ib = {0};
    paper_rodless_out_t oa;
    paper_double_acting_out_t ob;
    const paper_rodless_real_t x[5] = {0.0f, 0.0f, 4e5f, 3e5f, 0.0f};
    const paper_rodless_real_t *arg[5];
    paper_rodless_real_t u = 0.0f, f2 = 0.0f, *res[2];
    double d = 1.5, e = 0.0, *dres[1];
    const double *darg[1];
    unsigned i;
    for (i = 0u; i < 5u; ++i) {
        arg[i] = &x[i];
    }
    res[0] = &u;
    res[1] = &f2;
    darg[0] = &d;
    dres[0] = &e;
    paper_rodless_init(&a);
    paper_double_acting_init(&b);
    ia.p1 = ia.p2 = 4e5f;
    ib.p1 = ib.p2 = 4e5f;
    paper_rodless_step(&a, &ia, &oa);
    paper_double_acting_step(&b, &ib, &ob);
    (void)paper_rodless_law_and_gain(arg, res, 0, 0, 0);
    (void)other_fun(darg, dres, 0, 0, 0);
    /* the first call after init runs the GPC and flags nothing else */
    return oa.status == PAPER_RODLESS_STATUS_GPC_RAN && ob.status == PAPER_DOUBLE_ACTING_STATUS_GPC_RAN &&
           f2 > 0.0f && e == 1.5 ? 0 : 1;
}
"""


def _objects(name: str, out: Path, cc: str, precision: str, flags: tuple[str, ...]) -> list[Path]:
    return build.compile_objects(GEN / name, out, cc=cc, precision=precision, flags=flags)


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_two_configs_and_another_casadi_header_in_one_unit(cc: str, tmp_path: Path) -> None:
    require_tool(cc)
    (tmp_path / "other_casadi.h").write_text(OTHER_CASADI_H)
    (tmp_path / "main.c").write_text(BOTH_MAIN_C)
    objs = [o for n in NAMES for o in _objects(n, tmp_path / n, cc, "float", ("-O2", "-ffunction-sections",
                                                                              "-fdata-sections"))]
    exe = tmp_path / "both"
    res = _run([cc, *STRICT, "-Wno-missing-field-initializers", "-O2", "-I", str(tmp_path),
                *(f"-I{GEN / n}" for n in NAMES), str(tmp_path / "main.c"), *map(str, objs),
                "-Wl,--gc-sections", "-o", str(exe)], tmp_path)
    assert res.returncode == 0, res.stderr
    assert subprocess.run([str(exe)], cwd=tmp_path).returncode == 0
    # the headers themselves: no casadi_real/casadi_int anywhere in NAME_fl.h
    for n in NAMES:
        text = (GEN / n / f"{n}_fl.h").read_text()
        code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)       # declarations only, comments dropped
        assert not re.search(r"\bcasadi_(real|int)\b", code) and "#define casadi" not in code


ABI_MAIN_C = """\
#include "paper_rodless.h"
int main(void)
{
    static paper_rodless_t c;
    static paper_rodless_in_t in;   /* static: no memset on bare metal */
    static paper_rodless_out_t out;
    paper_rodless_init(&c);
    paper_rodless_reset(&c, (paper_rodless_real_t)0.1);
    in.p1 = in.p2 = (paper_rodless_real_t)4e5;
    paper_rodless_step(&c, &in, &out);
    return (int)out.status;
}
"""


@pytest.mark.parametrize("gc", [False, True])
@pytest.mark.parametrize("target", ["host", "m4"])
def test_mixed_precision_fails_to_link(target: str, gc: bool, tmp_path: Path) -> None:
    """A double library with a float caller (and the reverse) is a link error; the same
    precision links. Without the check, NAME_t's size differs between the two sides silently."""
    cc = require_tool("gcc" if target == "host" else "arm-none-eabi-gcc")
    flags = ("-O2",) if target == "host" else (*build.M4_FLAGS,)
    flags = (*flags, "-ffunction-sections", "-fdata-sections")
    link = ["-Wl,--gc-sections"] if gc else []
    if target == "m4":   # bare metal: no start files; main is the entry; libgcc for helpers
        link += ["-nostdlib", "-Wl,-e,main", "-lgcc"]
    main = tmp_path / "main.c"
    main.write_text(ABI_MAIN_C)
    for lib_p in ("float", "double"):
        objs = _objects("paper_rodless", tmp_path / f"lib-{lib_p}", Path(cc).name, lib_p, flags)
        for caller_p in ("float", "double"):
            define = f"-DPAPER_RODLESS_USE_DOUBLE={1 if caller_p == 'double' else 0}"
            exe = tmp_path / f"{lib_p}-{caller_p}.elf"
            res = _run([cc, *STRICT, "-Wno-missing-field-initializers", *flags, define,
                        f"-I{GEN / 'paper_rodless'}", str(main), *map(str, objs), *link, "-o", str(exe)], tmp_path)
            if lib_p == caller_p:
                assert res.returncode == 0, res.stderr
            else:
                assert res.returncode != 0, f"a {lib_p} library linked with a {caller_p} caller"
                assert f"paper_rodless_init_{caller_p}" in res.stderr, res.stderr


def test_header_macros(tmp_path: Path) -> None:
    """VERSION and CONFIG_HASH as strings, TS_US in whole microseconds, HORIZON and
    INNER_RATE_MULTIPLE as unsigned int, from the config (C11 _Generic for the types)."""
    cc = require_tool("gcc")
    src = tmp_path / "m.c"
    lines = ['#include <stdio.h>']
    for n in NAMES:
        u = n.upper()
        lines.append(f'#include "{n}.h"')
        lines.append(f"_Static_assert(_Generic({u}_HORIZON, unsigned int: 1, default: 0), \"HORIZON unsigned\");")
        lines.append(f"_Static_assert(_Generic({u}_INNER_RATE_MULTIPLE, unsigned int: 1, default: 0), \"m unsigned\");")
        lines.append(f"_Static_assert(_Generic({u}_TS_US, unsigned int: 1, default: 0), \"TS_US unsigned\");")
    lines.append("int main(void) {")
    for n in NAMES:
        u = n.upper()
        lines.append(f'    printf("%s %s %u %u %u\\n", {u}_VERSION, {u}_CONFIG_HASH, {u}_TS_US, {u}_HORIZON, '
                     f'{u}_INNER_RATE_MULTIPLE);')
    lines.append("    return 0; }")
    src.write_text("\n".join(lines) + "\n")
    exe = tmp_path / "m"
    res = _run([cc, "-std=c11", "-Wall", "-Wextra", "-Werror", *(f"-I{GEN / n}" for n in NAMES), str(src), "-o",
                str(exe)], tmp_path)
    assert res.returncode == 0, res.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split("\n")
    for n, line in zip(NAMES, out):
        cfg = load_config(CONFIGS / f"{n}.toml")
        manifest = json.loads((GEN / n / "manifest.json").read_text())
        ctl = cfg.controller
        expected = [__version__, manifest["config_hash"], str(round(ctl.inner_sample_time_s * 1e6)),
                    str(ctl.gpc.N2), str(round(ctl.sample_time_s / ctl.inner_sample_time_s))]
        assert line.split() == expected, (n, line)


# --- item 9: build fragments


MK_MAIN_C = BOTH_MAIN_C


def test_makefile_variables_build_both_configs(tmp_path: Path) -> None:
    make = require_tool("make")
    require_tool("gcc")
    (tmp_path / "other_casadi.h").write_text(OTHER_CASADI_H)
    (tmp_path / "main.c").write_text(MK_MAIN_C)
    # a CubeMX-like Makefile: its own C_SOURCES / C_INCLUDES / CFLAGS; SRCS must stay untouched
    (tmp_path / "Makefile").write_text(
        f"include {GEN}/paper_rodless/paper_rodless.mk\n"
        f"include {GEN}/paper_double_acting/paper_double_acting.mk\n"
        "C_SOURCES = main.c $(paper_rodless_SRCS) $(paper_double_acting_SRCS)\n"
        "C_INCLUDES = -I. -I$(paper_rodless_INC) -I$(paper_double_acting_INC)\n"
        "CFLAGS = -std=c99 -O2 -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Werror "
        "-Wno-missing-field-initializers $(C_INCLUDES) $(paper_rodless_CFLAGS) $(paper_double_acting_CFLAGS)\n"
        "fw: $(C_SOURCES)\n\t$(CC) $(CFLAGS) $^ -Wl,--gc-sections -o $@\n"
        "vars:\n\t@echo 'SRCS=[$(SRCS)]'\n")
    res = _run([make, "-s", "vars"], tmp_path)
    assert res.returncode == 0 and "SRCS=[]" in res.stdout, res.stdout + res.stderr
    res = _run([make, "-s", "fw", "CC=gcc"], tmp_path)
    assert res.returncode == 0, res.stderr
    assert subprocess.run([str(tmp_path / "fw")], cwd=tmp_path).returncode == 0
    # --gc-sections dropped the CasADi exports that nothing calls
    syms = _run(["nm", str(tmp_path / "fw")], tmp_path).stdout
    assert "paper_rodless_law_and_gain" in syms and "paper_double_acting_feedback_linearization_n_in" not in syms


CM_MAIN_C = """\
#include "paper_double_acting.h"
int main(void)
{
    static paper_double_acting_t c;
    paper_double_acting_init(&c);
    return (int)sizeof(paper_double_acting_real_t);
}
"""


@pytest.mark.parametrize("where", ["out-of-tree", "in-tree"])
@pytest.mark.parametrize("double", [False, True])
def test_cmake_target(where: str, double: bool, tmp_path: Path) -> None:
    """add_subdirectory in the project's tree, or from outside it with a binary dir (as the
    generated CMakeLists.txt says); the precision define reaches the user of the target."""
    cmake = require_tool("cmake")
    require_tool("gcc")
    proj = tmp_path / "fw"
    proj.mkdir()
    gen = GEN / "paper_double_acting"
    if where == "in-tree":
        shutil.copytree(gen, proj / "paper_double_acting")
        sub = "add_subdirectory(paper_double_acting)"
    else:
        sub = f"add_subdirectory({gen} paper_double_acting)"
    (proj / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(fw C)\n"
        f"{sub}\nadd_executable(fw main.c)\n"
        "target_link_libraries(fw PRIVATE paper_double_acting)\n"
        "target_link_options(fw PRIVATE -Wl,--gc-sections)\n")
    (proj / "main.c").write_text(CM_MAIN_C)
    define = f"-DPAPER_DOUBLE_ACTING_USE_DOUBLE={'ON' if double else 'OFF'}"
    res = _run([cmake, "-S", str(proj), "-B", str(proj / "b"), define], tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    res = _run([cmake, "--build", str(proj / "b")], tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert subprocess.run([str(proj / "b" / "fw")]).returncode == (8 if double else 4)


# --- item 8: no subnormal is ever stored


def test_quantised_encoder_run_stores_no_subnormal(tmp_path: Path) -> None:
    """Closed loop (the design model, RK4) of the float C controller with the encoder quantised
    to the config's resolution and noise-free pressures: a move and its settling, then the arm
    held by stiction (from call 1500: its position and speed frozen, the chamber pressures
    still integrated), so that the encoder stays on one count and the velocity estimate decays
    geometrically (x VEL_A per call) towards the subnormal range. After every call, no real in NAME_t is subnormal
    (0 < |x| < FLT_MIN). The run is one that needs the flush: the velocity filter's own
    recurrence (config cutoff, Tustin), run in float32 without a flush on the same encoder
    readings, does produce subnormals."""
    from pneucascade.codegen.ctypes_binding import Controller
    from pneucascade.model import build_plant

    require_tool("gcc")
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    plant = build_plant(cfg)
    gen = GEN / "paper_rodless"
    ctl = Controller.from_dir(gen, build.build_shared_library(gen, "float", tmp_path), "float")
    q = cfg.sensors.encoder_resolution
    ts = cfg.controller.inner_sample_time_s
    p_mid = 0.5 * (plant.p_supply + plant.p_atm)
    x = np.array([0.0, 0.0, p_mid, p_mid])
    f = plant.design_ode
    ode = lambda x, u: np.asarray(f(x, u), dtype=float).ravel()  # noqa: E731
    h = ts / 4
    tiny = float(np.finfo(np.float32).tiny)
    reals = [name for name, _ in ctl.state._fields_ if name not in ("saturation", "phase")]
    readings, subnormal_calls, zeroed = [], [], 0
    ctl.init()
    for k in range(3000):
        setpoint = 0.1 if 20 <= k < 600 else 0.0
        theta = q * round(x[0] / cfg.arm.pulley_radius_m / q)     # x[0]: s [m]; the encoder counts
        readings.append(theta)
        v_before = float(ctl.state.velocity)
        volts, _, _, _ = ctl.step(theta, x[2], x[3], setpoint)
        for name in reals:
            vals = np.atleast_1d(np.asarray(getattr(ctl.state, name), dtype=np.float64))
            if np.any((vals != 0.0) & (np.abs(vals) < tiny)):
                subnormal_calls.append((k, name))
        if v_before != 0.0 and float(ctl.state.velocity) == 0.0:
            zeroed += 1
        u = volts - cfg.valve.neutral_voltage_V
        held = x[:2].copy()
        for _ in range(4):
            k1 = ode(x, u)
            k2 = ode(x + h / 2 * k1, u)
            k3 = ode(x + h / 2 * k2, u)
            k4 = ode(x + h * k3, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if k >= 1500:   # stiction: the arm does not move
            x[:2] = (held[0], 0.0)
    assert not subnormal_calls, subnormal_calls[:10]
    # the independent recurrence, float32, no flush: v(k) = a v(k-1) + b (s(k) - s(k-1))
    wc = 2 * math.pi * cfg.controller.velocity_cutoff_Hz
    a = np.float32((2 - wc * ts) / (2 + wc * ts))
    b = np.float32(2 * wc / (2 + wc * ts))
    r = np.float32(cfg.arm.pulley_radius_m)
    v, s_prev, raw_subnormal = np.float32(0.0), np.float32(0.0), 0
    with np.errstate(under="ignore"):
        for theta in readings:
            s = np.float32(r * np.float32(theta))
            v = np.float32(a * v + b * np.float32(s - s_prev))
            s_prev = s
            raw_subnormal += int(v != 0.0 and abs(float(v)) < tiny)
    assert raw_subnormal > 0, "the run never needed the flush"
    assert zeroed > 0


# --- item 4: the config key


@pytest.mark.parametrize("value", ["-0.01", "0.51", "nan"])
def test_reference_margin_is_schema_validated(value: str) -> None:
    from pneucascade.errors import ConfigError

    with pytest.raises(ConfigError, match="reference_margin"):
        load_config(CONFIGS / "paper_rodless.toml", [f"codegen.reference_margin={value}"])


def test_reference_margin_sets_the_limit() -> None:
    """UNAME_REF_LIMIT = (1 - margin) * stroke/2 / pulley radius [rad], in the generated header."""
    for name in NAMES:
        cfg = load_config(CONFIGS / f"{name}.toml")
        header = (GEN / name / f"{name}.h").read_text()
        m = re.search(rf"#define {name.upper()}_REF_LIMIT \(\({name}_real_t\)([0-9.e+-]+)f\)", header)
        assert m, name
        want = (1 - cfg.codegen.reference_margin) * cfg.cylinder.stroke_m / 2 / cfg.arm.pulley_radius_m
        assert float(m.group(1)) == pytest.approx(want, rel=1e-7)
