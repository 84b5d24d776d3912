"""The package's structure rules (issue 12): one place for each job, checked by reading the sources.

* Item 5: no module of the shipped package is longer than about 400 lines.
* Item 6: one import style. A module imports another folder's code absolutely
  (``from pneucascade.config import ...``), never by climbing out of its own folder
  (``from ..config import ...``); it imports a module of its own folder relatively
  (``from .gpc import ...``), never as ``pneucascade.<stage>.gpc``.

Each rule has a companion test that feeds it a deliberately bad file, so the check can fail.
"""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import REPO

# repository folder -> the package it installs as (pyproject.toml's package-dir)
PACKAGES = {"model": "pneucascade.model", "synthesis": "pneucascade.synthesis", "codegen": "pneucascade.codegen",
            "cosim": "pneucascade.cosim", "identify": "pneucascade.identify", "pneucascade": "pneucascade"}
MAX_LINES = 400


def _package_modules() -> dict[Path, str]:
    """Every .py file of the shipped package -> the dotted name of the package (folder) it is in."""
    out = {}
    for folder, package in PACKAGES.items():
        for path in sorted((REPO / folder).rglob("*.py")):
            parts = path.relative_to(REPO / folder).parent.parts
            out[path] = ".".join([package, *parts])
    return out


def _too_long(paths: list[Path], limit: int = MAX_LINES) -> list[str]:
    return [f"{p.relative_to(p.parents[1])}: {n} lines" for p in paths
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > limit]


def _import_style_problems(path: Path, package: str, siblings: set[str]) -> list[str]:
    """Imports of ``path`` (in ``package``, beside modules ``siblings``) that break item 6."""
    bad = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not isinstance(node, ast.ImportFrom):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
        elif node.level >= 2:
            bad.append(f"{path.name}:{node.lineno}: 'from {'.' * node.level}{node.module or ''} import' "
                       "climbs out of its folder; import it as pneucascade.<...>")
            continue
        elif node.level == 1:
            continue
        else:
            names = [node.module or ""] + [f"{node.module}.{a.name}" for a in node.names]
        for name in names:
            head, _, leaf = name.rpartition(".")
            if head == package and leaf in siblings:
                bad.append(f"{path.name}:{node.lineno}: '{name}' is a sibling module: import it relatively")
                break
    return bad


def test_no_module_is_over_400_lines():
    assert not _too_long(sorted(_package_modules())), _too_long(sorted(_package_modules()))


def test_the_length_check_can_fail(tmp_path):
    (tmp_path / "pkg").mkdir()
    long = tmp_path / "pkg" / "long.py"
    long.write_text("x = 1\n" * (MAX_LINES + 1))
    short = tmp_path / "pkg" / "short.py"
    short.write_text("x = 1\n" * MAX_LINES)
    assert _too_long([long, short]) == [f"pkg/long.py: {MAX_LINES + 1} lines"]


def test_one_import_style():
    problems = []
    for path, package in _package_modules().items():
        siblings = {p.stem for p in path.parent.glob("*.py")} | {p.name for p in path.parent.iterdir()
                                                                 if (p / "__init__.py").is_file()}
        problems += [f"{path.relative_to(REPO)}: {b}" for b in _import_style_problems(path, package, siblings)]
    assert not problems, "\n".join(problems)


def test_the_import_style_check_can_fail(tmp_path):
    mod = tmp_path / "a.py"
    mod.write_text("from ..config import Config\n"
                   "from pneucascade.synthesis.gpc import FixedLaw\n"
                   "from pneucascade.synthesis import gpc\n"
                   "import pneucascade.synthesis.gpc\n"
                   "from .gpc import GpcDesign\n"
                   "from pneucascade.config import Gpc\n")
    problems = _import_style_problems(mod, "pneucascade.synthesis", {"a", "gpc"})
    assert [p.split(":")[1] for p in problems] == ["1", "2", "3", "4"], problems
