#!/usr/bin/env python3
"""Curated mutation suite: each mutation of ``mutations.toml`` must make its tests fail.

Usage (``make mutate`` runs the first)::

    .venv/bin/python tests/mutation/run.py                 # every mutation
    .venv/bin/python tests/mutation/run.py --only ID [...] # some of them
    .venv/bin/python tests/mutation/run.py --check         # the table is well-formed; nothing runs
    .venv/bin/python tests/mutation/run.py --list

How it works:

1. The table is checked against the current tree: every ``old`` text occurs exactly once in its
   file (else it is an error, exit 2, never a "kill"), ``new`` differs, the named tests exist.
2. The repository is copied to a temporary folder: the files ``git ls-files`` lists (tracked,
   plus untracked files that are not ignored), so the copy is the working tree, not HEAD.
3. Imports must come from the copy, not from the venv's editable install of the original tree.
   The trap: with the working folder on sys.path, ``import pneucascade`` finds the copy's
   ``pneucascade/``, but ``pneucascade.model`` is not inside it (pyproject.toml's
   ``package-dir`` maps it to the top-level ``model/``), so the editable finder supplies the
   *original* tree's stage. A shim folder on PYTHONPATH therefore holds a ``sitecustomize.py``
   that puts a finder first on ``sys.meta_path`` mapping ``pneucascade`` and
   ``pneucascade.{model,synthesis,codegen,cosim}`` to the copy, as the editable finder maps
   them to the original. Every Python started from the runner (pytest, and the CLI
   subprocesses the tests start, which inherit PYTHONPATH) imports the copy, whatever its
   working folder. Checked before anything runs (each stage's ``__file__`` and
   ``config.repo_root()`` must resolve inside the copy), and by the table's sanity mutation.
4. Baseline: the union of the named tests must pass on the unmutated copy (a kill of a test
   that already fails would mean nothing).
5. For each mutation: apply its edits (``old`` exactly once, again, in the copy), regenerate the
   committed C when ``regenerate = true`` (``python -m pneucascade generate`` in the copy), run
   its tests with ``pytest -x -p no:cacheprovider`` from the copy, and restore the copy. Exit
   code 1 of pytest is a kill, 0 a survivor, anything else an error.

Output: one line per mutation on stderr, and exactly one summary line on stdout,
``mutate: N mutations, K killed, S survived``. Exit code 0 when every mutation is killed, 1 when
any survived, 2 on an error (malformed table, failing baseline, broken copy).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
TABLE = HERE / "mutations.toml"
# pyproject.toml [tool.setuptools] package-dir: pneucascade.<stage> lives in the top-level <stage>/
STAGES = ("model", "synthesis", "codegen", "cosim")
TIMEOUT_S = 1200


class TableError(Exception):
    """The mutation table does not fit the tree (an error, not a kill)."""


@dataclass(frozen=True)
class Edit:
    file: str
    old: str
    new: str


@dataclass(frozen=True)
class Mutation:
    id: str
    description: str
    edits: tuple[Edit, ...]
    tests: tuple[str, ...]
    regenerate: bool = False


def load_table(path: Path = TABLE) -> list[Mutation]:
    """The mutations of ``path`` (see mutations.toml for the format)."""
    data = tomllib.loads(path.read_text())
    out = []
    for i, m in enumerate(data.get("mutation", [])):
        unknown = set(m) - {"id", "description", "edits", "tests", "regenerate"}
        if unknown:
            raise TableError(f"mutation #{i}: unknown keys {sorted(unknown)}")
        try:
            edits = tuple(Edit(e["file"], e["old"], e["new"]) for e in m["edits"])
            out.append(Mutation(m["id"], m["description"], edits, tuple(m["tests"]), bool(m.get("regenerate", False))))
        except KeyError as err:
            raise TableError(f"mutation #{i} ({m.get('id', '?')}): missing key {err}") from None
    return out


def check_table(mutations: list[Mutation], root: Path = REPO) -> list[str]:
    """Problems of the table against the tree at ``root`` (empty when well-formed)."""
    problems = []
    ids = [m.id for m in mutations]
    for dup in sorted({i for i in ids if ids.count(i) > 1}):
        problems.append(f"duplicate id {dup}")
    for m in mutations:
        if not m.edits or not m.tests:
            problems.append(f"{m.id}: needs at least one edit and one test")
        for e in m.edits:
            path = root / e.file
            if not path.is_file():
                problems.append(f"{m.id}: {e.file} does not exist")
                continue
            n = path.read_text().count(e.old)
            if n != 1:
                problems.append(f"{m.id}: old text occurs {n} times in {e.file} (must be exactly once)")
            if e.old == e.new:
                problems.append(f"{m.id}: new text equals old text in {e.file}")
        for t in m.tests:
            file, _, name = t.partition("::")
            if not (root / file).is_file():
                problems.append(f"{m.id}: test file {file} does not exist")
            elif name and f"def {name.split('[')[0]}(" not in (root / file).read_text():
                problems.append(f"{m.id}: no test {name} in {file}")
    return problems


def repo_files(root: Path = REPO) -> list[str]:
    """Tracked and untracked-but-not-ignored files of the working tree (relative paths)."""
    proc = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                          cwd=root, capture_output=True, check=True)
    return sorted({f for f in proc.stdout.decode().split("\0") if f and (root / f).is_file()})


SHIM = """# written by tests/mutation/run.py: import pneucascade from the mutation copy
import importlib.machinery
import importlib.util
import sys

_ROOT = {root!r}
_MAP = {{"pneucascade": _ROOT + "/pneucascade", **{{f"pneucascade.{{s}}": _ROOT + "/" + s for s in {stages!r}}}}}


class _CopyFinder:
    @classmethod
    def find_spec(cls, name, path=None, target=None):
        folder = _MAP.get(name)
        if folder is None:
            return None
        return importlib.util.spec_from_file_location(name, folder + "/__init__.py",
                                                      submodule_search_locations=[folder])


sys.meta_path.insert(0, _CopyFinder)
"""


def make_copy(dest: Path, root: Path = REPO) -> Path:
    """Copy the working tree's files to ``dest/repo``; write ``dest/shim``; return the copy."""
    copy = dest / "repo"
    for rel in repo_files(root):
        target = copy / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / rel, target)
    shim = dest / "shim"
    shim.mkdir()
    (shim / "sitecustomize.py").write_text(SHIM.format(root=str(copy.resolve()), stages=STAGES))
    return copy


def environment(dest: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(dest / "shim")
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env.pop("PYTEST_ADDOPTS", None)
    return env


IMPORT_PROBE = ("import pathlib, pneucascade, pneucascade.config, " + ", ".join(f"pneucascade.{s}" for s in STAGES)
                + "\nmods = [pneucascade, pneucascade.config, " + ", ".join(f"pneucascade.{s}" for s in STAGES) + "]"
                + "\nprint('\\n'.join(str(pathlib.Path(m.__file__).resolve()) for m in mods))"
                + "\nprint(pneucascade.config.repo_root().resolve())")


def check_imports(copy: Path, env: dict[str, str]) -> None:
    """Every stage, and config.repo_root(), must resolve inside the copy."""
    proc = subprocess.run([sys.executable, "-c", IMPORT_PROBE], cwd=copy, env=env, capture_output=True, text=True,
                          check=False)
    if proc.returncode != 0:
        raise TableError(f"the copy does not import: {proc.stderr.strip().splitlines()[-1:]}")
    base = copy.resolve()
    for line in proc.stdout.split():
        if not Path(line).is_relative_to(base):
            raise TableError(f"import resolved outside the copy: {line} (expected under {base})")


def run_pytest(copy: Path, env: dict[str, str], tests: tuple[str, ...] | list[str], stop_first: bool
               ) -> tuple[int, str]:
    """(pytest exit code, its first FAILED/ERROR line); exit code -1 on a timeout."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-rfE", "-p", "no:cacheprovider", "-o", "addopts=",
           *(["-x"] if stop_first else []), *tests]
    try:
        proc = subprocess.run(cmd, cwd=copy, env=env, capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        return -1, f"timeout after {TIMEOUT_S} s"
    if proc.returncode not in (0, 1):
        sys.stderr.write(proc.stdout[-3000:] + proc.stderr[-3000:])
    first = next((ln for ln in proc.stdout.splitlines() if ln.startswith(("FAILED", "ERROR"))), "")
    return proc.returncode, first[:160]


def regenerate(copy: Path, env: dict[str, str]) -> None:
    proc = subprocess.run([sys.executable, "-m", "pneucascade", "generate"], cwd=copy, env=env,
                          capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    if proc.returncode != 0:
        raise TableError(f"pneucascade generate failed in the copy: {proc.stderr.strip()[-500:]}")


def apply(copy: Path, m: Mutation) -> dict[str, str]:
    """Apply ``m``'s edits to the copy; return the original texts for :func:`restore`."""
    saved: dict[str, str] = {}
    for e in m.edits:
        path = copy / e.file
        text = saved.get(e.file, path.read_text())
        saved.setdefault(e.file, text)
        current = path.read_text()
        if current.count(e.old) != 1:
            raise TableError(f"{m.id}: old text occurs {current.count(e.old)} times in the copy's {e.file}")
        path.write_text(current.replace(e.old, e.new, 1))
    return saved


def restore(copy: Path, saved: dict[str, str], regenerated: bool, root: Path = REPO) -> None:
    for rel, text in saved.items():
        (copy / rel).write_text(text)
    if regenerated:   # put the committed generated/ back exactly
        shutil.rmtree(copy / "generated")
        for rel in repo_files(root):
            if rel.startswith("generated/"):
                (copy / rel).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(root / rel, copy / rel)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="+", metavar="ID", help="run only these mutations")
    ap.add_argument("--check", action="store_true", help="check the table against the tree; run nothing")
    ap.add_argument("--list", action="store_true", help="list the mutations")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run of the named tests")
    args = ap.parse_args(argv)
    try:
        mutations = load_table()
        problems = check_table(mutations)
        if problems:
            raise TableError("mutation table does not fit the tree:\n  " + "\n  ".join(problems))
        if args.list:
            for m in mutations:
                print(f"{m.id}: {m.description} [{', '.join(m.tests)}]")
            return 0
        if args.check:
            print(f"mutation table: {len(mutations)} mutations, well-formed")
            return 0
        if args.only:
            unknown = set(args.only) - {m.id for m in mutations}
            if unknown:
                raise TableError(f"unknown mutation ids: {sorted(unknown)}")
            mutations = [m for m in mutations if m.id in args.only]
        t_start = time.monotonic()
        with tempfile.TemporaryDirectory(prefix="pneucascade-mutate-") as tmp:
            dest = Path(tmp)
            copy = make_copy(dest)
            env = environment(dest)
            check_imports(copy, env)
            if not args.no_baseline:
                union = sorted({t for m in mutations for t in m.tests})
                t0 = time.monotonic()
                rc, first = run_pytest(copy, env, union, stop_first=False)
                if rc != 0:
                    raise TableError(f"baseline: the named tests fail (pytest exit {rc}) on the unmutated copy: {first}")
                print(f"baseline: {len(union)} test targets pass unmutated ({time.monotonic() - t0:.0f} s)",
                      file=sys.stderr, flush=True)
            killed, survived = 0, []
            for m in mutations:
                t0 = time.monotonic()
                saved = apply(copy, m)
                try:
                    if m.regenerate:
                        regenerate(copy, env)
                    rc, first = run_pytest(copy, env, m.tests, stop_first=True)
                finally:
                    restore(copy, saved, m.regenerate)
                if rc == 1:
                    killed += 1
                    verdict = "killed"
                elif rc == 0:
                    survived.append(m.id)
                    verdict = "SURVIVED"
                else:
                    raise TableError(f"{m.id}: pytest exit {rc} (timeout, collection or usage error), not a kill")
                print(f"  {verdict:8s} {m.id} ({time.monotonic() - t0:.0f} s): {m.description}", file=sys.stderr,
                      flush=True)
                if first:
                    print(f"           {first}", file=sys.stderr, flush=True)
        print(f"time: {time.monotonic() - t_start:.0f} s in all", file=sys.stderr)
        if survived:
            print(f"survivors: {', '.join(survived)}", file=sys.stderr)
    except TableError as err:
        print(f"mutate: error: {err}", file=sys.stderr)
        return 2
    print(f"mutate: {len(mutations)} mutations, {killed} killed, {len(survived)} survived")
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
