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
    proc = subprocess.run([cppcheck, "--quiet", "--enable=warning,style,performance,portability", "--std=c99",
                           "--error-exitcode=1", f"-I{gen}", str(gen / f"{name}.c"), str(gen / f"{name}_fl.c")],
                          capture_output=True, text=True, check=False, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == "", proc.stderr   # --quiet: any line is a finding
