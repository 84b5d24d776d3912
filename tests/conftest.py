"""Shared test fixtures.

* ``require_tool(name)``: skip when an external tool is missing, or fail when CI=true (CI must
  have every tool the suite needs; `make test` installs them).
* ``run_cli(*args)``: run ``python -m pneucascade`` in a subprocess, as a user would.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "configs"
IN_CI = os.environ.get("CI", "").lower() == "true"


def require_tool(name: str) -> str:
    """Return the path of executable ``name``; skip (or fail under CI=true) when it is missing."""
    path = shutil.which(name)
    if path is None:
        msg = f"{name} is not installed (make test installs it when run as root)"
        if IN_CI:
            pytest.fail(f"CI=true and {msg}")
        pytest.skip(msg)
    return path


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
