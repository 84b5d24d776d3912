"""The generated C compiles warning-free (gcc, clang; float, double), is prefixed, needs no
libc, cross-builds for the Cortex-M4F without double-precision helpers, and drops into Make,
CMake and C++ projects. References: the compilers' return codes under -Werror, nm(1) symbol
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
