"""Static analysis of the committed generated C with cppcheck (warning, style, performance and
portability checks, C99): an independent reader of the code the compilers accept with -Werror."""

from __future__ import annotations

import subprocess

import pytest

from conftest import REPO, require_tool

SHIPPED = sorted(p.name for p in (REPO / "generated").iterdir() if (p / "manifest.json").is_file())


@pytest.mark.parametrize("name", SHIPPED)
def test_generated_code_passes_cppcheck(name: str) -> None:
    cppcheck = require_tool("cppcheck")
    gen = REPO / "generated" / name
    # One false positive suppressed, in NAME.c only: cppcheck 2.10's cross-function check sizes the
    # pointer array arg[SZ_ARG + 1] of NAME_call_law by the element type (6 x 4 B = 24 B) and then
    # flags the law's arg[4] at 4 x 8 B = 32 B (issue 18 moved casadi_real out of NAME_fl.h, which
    # changed how cppcheck resolves the type; the array has 6 entries and index 4 is in bounds).
    proc = subprocess.run([cppcheck, "--quiet", "--enable=warning,style,performance,portability", "--std=c99",
                           f"--suppress=ctuArrayIndex:{gen / f'{name}.c'}",
                           "--error-exitcode=1", f"-I{gen}", str(gen / f"{name}.c"), str(gen / f"{name}_fl.c")],
                          capture_output=True, text=True, check=False, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == "", proc.stderr   # --quiet: any line is a finding
