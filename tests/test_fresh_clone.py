"""FRESH-CLONE CHECK (issue 11, item 1): ``make demo`` works on a fresh clone.

``build/`` is git-ignored, so a check run in the developer's own tree cannot see a command that
relies on a folder the clone does not have. This test ``git clone``s the repository's committed
HEAD (uncommitted changes are not part of it) into a temporary folder and runs the real
``make demo`` there: a new venv (pip reuses its cache; with a warm cache about 20-60 s), every
shipped config generated, and the report of both paper configs with its robustness study (about
30-60 s with a fresh co-simulation cache). It then checks that build/report/index.html exists
and that the report path is printed exactly once.

It runs in ``make test`` (and so in CI's ``.ci/run``) and takes about one to two minutes.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from conftest import REPO, require_tool, skip_or_fail

# inherited from an outer `make test` or an activated venv, they would leak into the clone's make
_DROP = ("MAKEFLAGS", "MFLAGS", "MAKELEVEL", "MAKEOVERRIDES", "VIRTUAL_ENV", "PYTHONPATH")


@pytest.mark.slow
def test_make_demo_on_a_fresh_clone(tmp_path: Path) -> None:
    git, make = require_tool("git"), require_tool("make")
    if not (REPO / ".git").exists():
        skip_or_fail("not a git checkout: nothing to clone")
    head = subprocess.run([git, "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True,
                          check=True).stdout.strip()
    clone = tmp_path / "clone"
    # safe.directory: CI runs as root on a checkout that another user may own
    subprocess.run([git, "-c", "safe.directory=*", "clone", "-q", "--no-checkout", str(REPO), str(clone)],
                   check=True, capture_output=True, text=True)
    subprocess.run([git, "checkout", "-q", head], cwd=clone, check=True, capture_output=True, text=True)
    assert not (clone / "build").exists() and not (clone / ".venv").exists()

    env = {k: v for k, v in os.environ.items() if k not in _DROP}
    env["PNEUCASCADE_CACHE"] = str(tmp_path / "cache")   # a new user's cold co-simulation cache
    proc = subprocess.run([make, "demo"], cwd=clone, env=env, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, (proc.stdout[-3000:], proc.stderr[-3000:])
    index = clone / "build" / "report" / "index.html"
    assert index.is_file() and index.stat().st_size > 10_000
    assert "<img src='paper_rodless_pulse.png'>" in index.read_text(encoding="utf-8")
    # the report path is printed once (by the report command, not again by the Makefile)
    assert proc.stdout.count("index.html") == 1, proc.stdout[-2000:]
    # the demo regenerates generated/ in the clone: it must match what is committed (the manifest's
    # Cortex-M4 sizes need the cross compiler, which `make test` installs)
    if shutil.which("arm-none-eabi-gcc") is None:
        return
    diff = subprocess.run([git, "status", "--porcelain", "--", "generated"], cwd=clone, capture_output=True,
                          text=True, check=True)
    assert diff.stdout == "", diff.stdout
