"""The generated C compiles warning-free (gcc, clang; float, double), is prefixed, needs no
libc, cross-builds for the Cortex-M4F without double-precision helpers (and for other Arm targets,
with the VLDM preview only where its guard says), and drops into Make, CMake and C++ projects. References: the compilers' return codes under -Werror, nm(1) symbol
tables, arm-none-eabi-size(1)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from pneucascade.codegen import build
from tests.support import harness

from conftest import CONFIGS, REPO, require_tool

SHIPPED = sorted(p.name for p in (REPO / "generated").iterdir() if (p / "manifest.json").is_file())


@pytest.fixture(scope="module")
def double_dirs(tmp_path_factory):
    """Both cylinder configs generated with precision = "double"."""
    out = tmp_path_factory.mktemp("double")
    return {n: harness.prepare(CONFIGS / f"{n}.toml", out, ("codegen.precision=double",)).gen_dir
            for n in ("paper_rodless", "paper_double_acting")}


def _compile(gen_dir: Path, tmp: Path, cc: str, precision: str) -> list[Path]:
    require_tool(cc)
    try:
        return build.compile_objects(gen_dir, tmp / f"{cc}-{precision}", cc=cc, precision=precision)
    except subprocess.CalledProcessError as err:  # the warning text is the useful failure message
        pytest.fail(f"{cc} {precision}: {err.stderr}")


def test_shipped_configs_are_generated():
    assert {"paper_rodless", "paper_double_acting"} <= set(SHIPPED)


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("precision", ["float", "double"])
@pytest.mark.parametrize("name", SHIPPED)
def test_strict_warnings_committed(name, precision, cc, tmp_path):
    """Float-generated code, compiled as generated and with the precision macro overridden."""
    objs = _compile(REPO / "generated" / name, tmp_path, cc, precision)
    assert all(o.stat().st_size > 0 for o in objs)


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("name", ["paper_rodless", "paper_double_acting"])
def test_strict_warnings_double_generated(name, cc, double_dirs, tmp_path):
    _compile(double_dirs[name], tmp_path, cc, "double")


@pytest.mark.parametrize("name", SHIPPED)
def test_symbols_prefixed_and_no_libc(name, tmp_path):
    objs = _compile(REPO / "generated" / name, tmp_path, "gcc", "float")
    defined = build.defined_symbols(objs)
    assert defined and all(s.startswith(name + "_") for s in defined), defined
    manifest = json.loads((REPO / "generated" / name / "manifest.json").read_text())
    assert manifest["symbols"] == defined
    undefined = build.undefined_symbols(objs, nm="nm")
    # no heap, no stdio, no libm: at most the compiler's own block helpers
    assert set(undefined) <= {"memset", "memcpy"}, undefined


def test_m4_float_build_has_no_double_arithmetic(tmp_path):
    require_tool(build.ARM_GCC)
    for name in SHIPPED:
        objs = build.build_m4_objects(REPO / "generated" / name, tmp_path / name)
        undefined = build.undefined_symbols(objs)
        assert not [s for s in undefined if s.startswith("__aeabi_d") or s == "__aeabi_f2d"], undefined
        sizes = build.object_sizes(objs)
        manifest = json.loads((REPO / "generated" / name / "manifest.json").read_text())
        m4 = manifest["sizes"]["cortex_m4_float"]
        assert (m4["text"], m4["data"], m4["bss"]) == (sizes["text"], sizes["data"], sizes["bss"])
        assert sizes["text"] < 6 * 1024 and sizes["data"] + sizes["bss"] < 1024  # issue 5 targets


def test_m4_double_sanity_check_catches_doubles(double_dirs, tmp_path):
    """The nm check can fail: the double build of the same code does call __aeabi_d* helpers."""
    require_tool(build.ARM_GCC)
    objs = build.compile_objects(double_dirs["paper_rodless"], tmp_path, cc=build.ARM_GCC, precision="double",
                                 flags=build.M4_FLAGS)
    assert any(s.startswith("__aeabi_d") for s in build.undefined_symbols(objs))


def test_header_in_cplusplus(tmp_path):
    """extern "C": a C++ caller links against the C objects."""
    gxx = require_tool("g++")
    gen = REPO / "generated" / "paper_rodless"
    objs = _compile(gen, tmp_path, "gcc", "float")
    main = tmp_path / "main.cpp"
    main.write_text('#include "paper_rodless.h"\n'
                    "int main() { paper_rodless_t c; paper_rodless_in_t in = {}; paper_rodless_out_t out;\n"
                    "  paper_rodless_init(&c); in.p1 = in.p2 = 4e5f; paper_rodless_step(&c, &in, &out);\n"
                    "  return out.status == PAPER_RODLESS_STATUS_GPC_RAN ? 0 : 1; }\n")  # the first call runs the GPC
    exe = tmp_path / "cxx"
    subprocess.run([gxx, "-std=c++11", "-Wall", "-Wextra", "-Werror", "-I", str(gen), str(main),
                    *map(str, objs), "-o", str(exe)], check=True, cwd=tmp_path)
    assert subprocess.run([str(exe)], cwd=tmp_path).returncode == 0


def test_makefile_fragment_and_cmake(tmp_path):
    gen = REPO / "generated" / "paper_double_acting"
    make = require_tool("make")
    (tmp_path / "Makefile").write_text(
        f"include {gen}/paper_double_acting.mk\n"
        "CFLAGS += -std=c99 -Wall -Wextra -Werror -I$(paper_double_acting_INC) $(paper_double_acting_CFLAGS)\n"
        "OBJS := $(notdir $(paper_double_acting_SRCS:.c=.o))\nvpath %.c $(paper_double_acting_DIR)\n"
        "lib.a: $(OBJS)\n\tar rcs $@ $^\n")
    subprocess.run([make, "-s"], cwd=tmp_path, check=True, capture_output=True)
    assert (tmp_path / "paper_double_acting.o").is_file() and (tmp_path / "paper_double_acting_fl.o").is_file()
    assert (tmp_path / "lib.a").stat().st_size > 0
    cmake = require_tool("cmake")
    proj = tmp_path / "cm"
    proj.mkdir()
    (proj / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(fw C)\n"
        f"add_subdirectory({gen} ctl)\nadd_executable(fw main.c)\n"
        "target_link_libraries(fw PRIVATE paper_double_acting)\n")
    (proj / "main.c").write_text('#include "paper_double_acting.h"\nint main(void) { paper_double_acting_t c;\n'
                                 "  paper_double_acting_init(&c); return (int)c.phase; }\n")
    subprocess.run([cmake, "-S", str(proj), "-B", str(proj / "b")], check=True, capture_output=True)
    subprocess.run([cmake, "--build", str(proj / "b")], check=True, capture_output=True)
    assert subprocess.run([str(proj / "b" / "fw")]).returncode == 0


# (flags, precision, whether NAME_PREVIEW_VLDM must be on): the guard's rule, from the Arm C Language
# Extensions' macros (__thumb2__; bit 2 of __ARM_FP = single-precision VFP), not from the template
VLDM_TARGETS = [
    (("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"), "float", True),
    (("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"), "double", False),
    (("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft"), "float", False),
    (("-mcpu=cortex-m0", "-mthumb"), "float", False),
]


@pytest.mark.parametrize("flags, precision, vldm", VLDM_TARGETS)
def test_the_vldm_preview_is_taken_only_where_its_guard_says(flags, precision, vldm, tmp_path):
    """NAME_preview's inline assembly (VLDM/VSUB/VMLA) is compiled in only for a Thumb-2 float build
    with a single-precision VFP; every other Arm build keeps the C sum. Each build compiles under the
    strict flags (-Werror), and the macro's value is read back from the preprocessor (-dM)."""
    gcc = require_tool(build.ARM_GCC)
    gen = REPO / "generated" / "paper_rodless"
    try:
        build.compile_objects(gen, tmp_path, cc=build.ARM_GCC, precision=precision, flags=(*flags, "-Os"))
    except subprocess.CalledProcessError as err:
        pytest.fail(f"{flags} {precision}: {err.stderr}")
    macros = subprocess.run([gcc, "-std=c99", *flags, build.precision_define(gen, precision), "-I", str(gen),
                             "-E", "-dM", str(gen / "paper_rodless.c")], capture_output=True, text=True, check=True)
    assert f"#define PAPER_RODLESS_PREVIEW_VLDM {int(vldm)}" in macros.stdout.splitlines()


def test_the_vldm_preview_compiles_as_cplusplus(tmp_path):
    """The M4F build of NAME.c with the inline assembly, compiled as C++ under -Werror."""
    gxx = require_tool("arm-none-eabi-g++")
    gen = REPO / "generated" / "paper_rodless"
    strict = [f for f in build.STRICT_FLAGS if not f.startswith("-std=")]
    out = subprocess.run([gxx, "-x", "c++", "-std=c++11", *strict, *build.M4_FLAGS, "-I", str(gen), "-c",
                          str(gen / "paper_rodless.c"), "-o", str(tmp_path / "a.o")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
