"""Shared test fixtures.

* ``skip_or_fail(reason)``: the one way a test skips. It skips, or fails when CI=true (CI must
  have every tool and module the suite needs; `make test` installs them). Every other skip in
  the suite goes through it: ``tests/test_skip_discipline.py`` greps the suite and checks.
* ``require_tool(name)``: skip_or_fail when an external tool is missing.
* ``require_module(name)``: skip_or_fail when a Python module cannot be imported.
* ``run_cli(*args)``: run ``python -m pneucascade`` in a subprocess, as a user would.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import pneucascade  # noqa: F401  (first: pins the vector kernels before numpy loads, see its docstring)

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "configs"
IN_CI = os.environ.get("CI", "").lower() == "true"


def in_ci() -> bool:
    """True when CI=true (read at call time, so a test can set it)."""
    return os.environ.get("CI", "").lower() == "true"


def skip_or_fail(reason: str) -> None:
    """Skip the calling test with ``reason``; under CI=true fail instead (never returns)."""
    if in_ci():
        pytest.fail(f"CI=true and {reason}", pytrace=False)
    pytest.skip(reason)


def shortfall(reason: str):
    """Mark a goal test whose goal the shipped design does not meet yet, with the measured value
    and the reason in ``reason``: a strict xfail, so the test still runs and asserts the goal, and
    turns into a failure the day the goal is met (then the mark must go). Never a skip."""
    return pytest.mark.xfail(strict=True, reason=reason)


def require_tool(name: str) -> str:
    """Return the path of executable ``name``; skip (or fail under CI=true) when it is missing."""
    path = shutil.which(name)
    if path is None:
        skip_or_fail(f"{name} is not installed (make test installs it when run as root)")
    return path


def require_module(name: str) -> None:
    """Skip (or fail under CI=true) when Python module ``name`` cannot be found."""
    try:
        found = importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:   # a missing parent package
        found = False
    if not found:
        skip_or_fail(f"Python module {name} is not importable (make venv installs it)")


def run_cli(*args: str, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run the CLI like a user; returns the completed process (text mode)."""
    return subprocess.run([sys.executable, "-m", "pneucascade", *map(str, args)], cwd=cwd or REPO,
                          capture_output=True, text=True, timeout=timeout, check=False)


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture
def tool():
    return require_tool
