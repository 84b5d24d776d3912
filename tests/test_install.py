"""A fresh venv imports the package after both `pip install .` and `pip install -e .`.

The fresh venv is made without pip's network access: the runtime dependencies are borrowed from
the project venv through a .pth line (appended after the fresh venv's own site-packages, so
the freshly installed pneucascade is the one imported), and the build uses the fresh venv's own
setuptools without build isolation.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from conftest import REPO

STAGES = ("model", "synthesis", "codegen", "cosim")
# repository folder -> its place inside the installed pneucascade/ (pyproject.toml's package-dir)
PACKAGE_DIRS = {"pneucascade": "", "model": "model/", "synthesis": "synthesis/", "codegen": "codegen/",
                "cosim": "cosim/", "identify": "identify/"}
# what only the tests and benchmarks use (tests/support/), as it was once named inside codegen/
TEST_ONLY = {"codegen/replay.py", "codegen/harness.py", "codegen/templates/replay_main.c.j2",
             "codegen/templates/bench_main.c.j2", "codegen/templates/bench_straightforward.c.j2"}


def _shipped_files() -> set[str]:
    """The tracked files of the package folders, as paths inside the installed pneucascade/."""
    out = subprocess.run(["git", "ls-files", "-z", *PACKAGE_DIRS], cwd=REPO, capture_output=True, text=True,
                         check=True).stdout
    files = set()
    for name in filter(None, out.split("\0")):
        folder, _, rest = name.partition("/")
        files.add(PACKAGE_DIRS[folder] + rest)
    return files


def test_test_machinery_lives_outside_the_package() -> None:
    """The files the wheel must not hold exist in tests/support/, and none is tracked in a package folder."""
    for name in TEST_ONLY:
        moved = REPO / "tests" / "support" / Path(name).relative_to("codegen")
        assert moved.is_file(), moved
    assert not TEST_ONLY & _shipped_files()
    # the check can fail: a test-only path under a package folder maps onto a TEST_ONLY name
    assert PACKAGE_DIRS["codegen"] + "replay.py" in TEST_ONLY


def _site_packages(python: Path) -> Path:
    out = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                         capture_output=True, text=True, check=True)
    return Path(out.stdout.strip())


@pytest.mark.slow
@pytest.mark.parametrize("editable", [False, True], ids=["pip-install", "pip-install-e"])
def test_fresh_venv_imports_the_package(tmp_path: Path, editable: bool) -> None:
    src = tmp_path / "src"
    # Install from a clean copy of the tracked sources, as a user's checkout would be.
    files = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, text=True, check=True)
    for name in filter(None, files.stdout.split("\0")):
        if (REPO / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, src / name)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = _site_packages(python)
    (site / "zz_project_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    # the fresh venv's bundled setuptools may predate pyproject's SPDX license string (>= 77): use
    # the project venv's one, through the .pth line
    subprocess.run([str(python), "-m", "pip", "uninstall", "-q", "-y", "setuptools"], check=False,
                   capture_output=True, text=True)
    cmd = [str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--no-index"]
    cmd += ["-e", str(src)] if editable else [str(src)]
    proc = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=tmp_path)
    # a clean install: no setuptools deprecation (license table) and no "Package ... absent from
    # the packages configuration" for the data folders (issue 11, item 17)
    noise = proc.stdout + proc.stderr
    assert "deprecated" not in noise and "absent from" not in noise, noise[-3000:]
    if not editable:  # the data folders and the sub-commands are in the wheel
        pkg = site / "pneucascade"
        for data in ("codegen/templates/source.c.j2", "codegen/pil/startup_m4.c", "cosim/csrc/loop.c",
                     "commands/generate.py"):
            assert (pkg / data).is_file(), data
        # exactly the tracked files of the package folders are installed: no test or benchmark
        # machinery (issue 12, item 4), nothing left out
        installed = {p.relative_to(pkg).as_posix() for p in pkg.rglob("*")
                     if p.is_file() and "__pycache__" not in p.parts}
        assert installed == _shipped_files(), (sorted(installed - _shipped_files()),
                                                sorted(_shipped_files() - installed))
        assert not installed & TEST_ONLY, sorted(installed & TEST_ONLY)

    probe = ("import importlib, pneucascade; "
             "mods = [importlib.import_module('pneucascade.' + s) for s in %r]; "
             "print(pneucascade.__file__); [print(m.__file__) for m in mods]") % (STAGES,)
    out = subprocess.run([str(python), "-c", probe], cwd=tmp_path, capture_output=True, text=True, check=True)
    paths = [Path(p) for p in out.stdout.split()]
    assert len(paths) == 1 + len(STAGES)
    for stage, path in zip(STAGES, paths[1:]):
        if editable:  # the stage folders themselves are imported
            assert path == src / stage / "__init__.py", path
        else:  # a copy in the fresh venv's site-packages, mapped under pneucascade/
            assert path == site / "pneucascade" / stage / "__init__.py", path
    cli = subprocess.run([str(venv / "bin" / "pneucascade"), "--help"], capture_output=True, text=True, check=True)
    assert "synth" in cli.stdout and "generate" in cli.stdout
