"""Skip discipline (issue 17): every skip in the suite honours CI=true, through one helper.

The audit parses every Python file below tests/ and finds each use of a skip marker:
``pytest.skip``, ``pytest.mark.skip``/``skipif``, ``pytest.importorskip``, ``pytest.xfail``/
``pytest.mark.xfail``, ``unittest.skip*`` and ``from pytest import skip``-style imports. The only
place allowed to use one is the body of ``conftest.skip_or_fail``, which fails instead of
skipping when CI=true, and ``conftest.shortfall``, a strict xfail for a goal not yet met (the
test runs everywhere; it fails once the goal is met). Everything else must call ``skip_or_fail`` (directly, or through
``require_tool`` / ``require_module``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import conftest
from conftest import REPO

MARKERS = {"skip", "skipif", "importorskip", "xfail", "skipTest", "skipUnless", "skipIf"}
# (file, enclosing function) that may use a marker: the CI-aware skip, and the strict xfail of a
# goal not yet met (it runs and asserts under CI too, and fails once the goal is met)
ALLOWED = {("conftest.py", "skip_or_fail"), ("conftest.py", "shortfall")}


def _uses(path: Path) -> list[tuple[int, str, str | None]]:
    """(line, marker, enclosing function) of every skip marker in ``path``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found: list[tuple[int, str, str | None]] = []

    def visit(node: ast.AST, func: str | None) -> None:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            func = node.name
        if (isinstance(node, ast.Attribute) and node.attr == "Exception"
                and isinstance(node.value, ast.Attribute) and node.value.attr in MARKERS):
            return   # pytest.skip.Exception: catching a skip (as below), not skipping
        if isinstance(node, ast.Attribute) and node.attr in MARKERS:
            found.append((node.lineno, node.attr, func))
        if isinstance(node, ast.ImportFrom) and node.module in ("pytest", "unittest", "_pytest.outcomes"):
            found.extend((node.lineno, a.name, func) for a in node.names if a.name in MARKERS)
        if isinstance(node, ast.Name) and node.id in MARKERS:   # e.g. a bare skip() after an import
            found.append((node.lineno, node.id, func))
        for child in ast.iter_child_nodes(node):
            visit(child, func)

    visit(tree, None)
    return found


def _suite_files() -> list[Path]:
    return sorted(p for p in (REPO / "tests").rglob("*.py") if "__pycache__" not in p.parts)


def test_every_skip_goes_through_the_ci_aware_helper():
    offenders = []
    for path in _suite_files():
        rel = str(path.relative_to(REPO / "tests"))
        for line, marker, func in _uses(path):
            if (rel, func) not in ALLOWED:
                offenders.append(f"tests/{rel}:{line}: {marker} (in {func or 'module scope'})")
    assert not offenders, "skip markers that ignore CI=true; use conftest.skip_or_fail:\n" + "\n".join(offenders)


def test_the_audit_finds_markers(tmp_path):
    """The audit itself can fail: each kind of marker in a sample file is found."""
    sample = tmp_path / "sample.py"
    sample.write_text(
        "import pytest\nfrom pytest import importorskip\n"
        "pytestmark = pytest.mark.skipif(True, reason='x')\n"
        "@pytest.mark.xfail\ndef test_a():\n    pytest.skip('y')\n"
        "def test_b():\n    pytest.importorskip('z')\n    pytest.xfail('w')\n"
        "def test_c():\n    with pytest.raises(pytest.skip.Exception):\n        pass\n")
    kinds = sorted(m for _, m, _ in _uses(sample))
    assert kinds == ["importorskip", "importorskip", "skip", "skipif", "xfail", "xfail"]
    assert ("test_a" in {f for _, _, f in _uses(sample)}) and (None in {f for _, _, f in _uses(sample)})


def test_the_helper_exists_and_is_the_allowed_place():
    uses = _uses(REPO / "tests" / "conftest.py")
    assert uses and all(("conftest.py", func) in ALLOWED for _, _, func in uses), uses
    # the shortfall mark is a strict xfail: it cannot hide a goal that starts to pass
    mark = conftest.shortfall("measured x, goal y")
    assert mark.name == "xfail" and mark.kwargs.get("strict") is True


def test_helper_fails_under_ci(monkeypatch):
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true and no such tool"):
        conftest.skip_or_fail("no such tool")
    with pytest.raises(pytest.fail.Exception):
        conftest.require_tool("pneucascade-no-such-tool-xyz")
    with pytest.raises(pytest.fail.Exception):
        conftest.require_module("pneucascade_no_such_module_xyz")


def test_helper_skips_outside_ci(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception):
        conftest.skip_or_fail("no such tool")
    with pytest.raises(pytest.skip.Exception):
        conftest.require_tool("pneucascade-no-such-tool-xyz")
    monkeypatch.setenv("CI", "false")
    with pytest.raises(pytest.skip.Exception):
        conftest.require_module("pneucascade_no_such_module_xyz")
