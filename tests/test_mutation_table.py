"""The mutation suite's table fits the tree (cheap; part of `make test`). `make mutate` runs it.

Each ``old`` text must occur exactly once in its file, so that a change to a mutated line shows
up here, in the ordinary suite, rather than as a confusing error of `make mutate`.
"""

from __future__ import annotations

import importlib.util
import sys
import tomllib

import pytest

import pneucascade

from conftest import REPO, require_tool

_spec = importlib.util.spec_from_file_location("mutation_run", REPO / "tests" / "mutation" / "run.py")
run = importlib.util.module_from_spec(_spec)
sys.modules["mutation_run"] = run
_spec.loader.exec_module(run)

# the audit's table (issue 17) and the other required classes
REQUIRED = {"verify-gamma-slack", "verify-sweep-agreement-off", "verify-riccati-bound-off",
            "hinf-anti-windup-hold-removed", "saturation-fraction-and", "sliding-mode-drops-drift",
            "limit-cycle-doubled", "rms-is-mean-abs", "committed-c-valve-halved", "law-half-drift",
            "gpc-gain-scaled", "verify-region-check-off", "bad-input-position-one-sided"}


def test_table_is_well_formed_against_the_tree():
    mutations = run.load_table()
    assert run.check_table(mutations) == []
    real = [m for m in mutations if not m.id.startswith("sanity-")]
    assert len(real) >= 15, len(real)
    assert REQUIRED <= {m.id for m in mutations}
    anti = next(m for m in mutations if m.id == "hinf-anti-windup-hold-removed")
    assert anti.regenerate and {e.file for e in anti.edits} == {"codegen/templates/source.c.j2", "codegen/reference.py"}


def test_check_table_reports_missing_and_repeated_text(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\nx = 1\ny = 2\n")
    (tmp_path / "t.py").write_text("def test_a():\n    pass\n")
    bad = [run.Mutation("twice", "", (run.Edit("a.py", "x = 1", "x = 3"),), ("t.py",)),
           run.Mutation("none", "", (run.Edit("a.py", "z = 1", "z = 3"),), ("t.py::test_a",)),
           run.Mutation("same", "", (run.Edit("a.py", "y = 2", "y = 2"),), ("t.py::test_b",)),
           run.Mutation("ok", "", (run.Edit("a.py", "y = 2", "y = 5"),), ("t.py::test_a",))]
    problems = run.check_table(bad, tmp_path)
    assert any("twice" in p and "2 times" in p for p in problems)
    assert any("none" in p and "0 times" in p for p in problems)
    assert any("same" in p and "equals" in p for p in problems)
    assert any("same" in p and "no test test_b" in p for p in problems)
    assert not any(p.startswith("ok") for p in problems)


def test_package_version_matches_pyproject():
    """Also the runner's sanity mutation: it changes the copy's __version__, so this fails only
    when the copy is what gets imported."""
    version = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]
    assert pneucascade.__version__ == version


@pytest.mark.slow
def test_copy_imports_from_itself(tmp_path):
    """The runner's copy and shim: every stage resolves inside the copy, not the editable install."""
    require_tool("git")   # the copy is what git ls-files lists
    copy = run.make_copy(tmp_path)
    env = run.environment(tmp_path)
    run.check_imports(copy, env)   # raises TableError otherwise
    assert (copy / "generated").is_dir() and (copy / "tests" / "mutation" / "mutations.toml").is_file()
    # and the probe would notice the original tree: without the shim, it resolves to REPO
    env.pop("PYTHONPATH")
    with pytest.raises(run.TableError, match="outside the copy"):
        run.check_imports(copy, env)
