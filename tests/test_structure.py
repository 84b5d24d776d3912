"""The package's structure rules (issue 12): one place for each job, checked by reading the sources.

* Item 5: no module of the shipped package is longer than about 400 lines.
* Item 1: one step-response implementation, pneucascade/step_response.py; the synthesis's linear
  simulation and the co-simulation's metrics call it and compute no crossing of their own.
* Item 2: one compiler wrapper, codegen/build.py: no other package module runs a process
  (``subprocess``, ``os.system``, ``os.popen``) or looks a tool up (``shutil.which``).
* Item 3: one cache, codegen/cache.py: no other module names its location
  (``PNEUCASCADE_CACHE``) or defines a cache folder of its own; only the wrapper and the cache
  module write into it.
* Item 8: typed hand-offs: no dataclass field of the package is annotated a bare ``Any``, and
  ``Synthesis``'s fields resolve to the stages' own classes.
* Item 7 (no import cycle) is tests/test_import_cycles.py.
* Item 6: one import style. A module imports another folder's code absolutely
  (``from pneucascade.config import ...``), never by climbing out of its own folder
  (``from ..config import ...``); it imports a module of its own folder relatively
  (``from .gpc import ...``), never as ``pneucascade.<stage>.gpc``.

Each rule has a companion test that feeds it a deliberately bad file, so the check can fail.
"""

from __future__ import annotations

import ast
import re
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


STEP_RESPONSE = REPO / "pneucascade" / "step_response.py"


def _defined_functions(path: Path) -> set[str]:
    return {n.name for n in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}


def _step_metric_problems(paths: list[Path]) -> list[str]:
    """Modules other than pneucascade/step_response.py that compute a 10/90 % crossing or a band
    exit themselves, or define an ``edge_metrics`` that does not call ``step_response``."""
    bad = []
    for path in paths:
        if path == STEP_RESPONSE:
            continue
        text = path.read_text(encoding="utf-8")
        if re.search(r">=?\s*0\.9\b|\b0\.9\s*\)", text) or {"first_crossing", "last_exit", "_crossing"} & _defined_functions(path):
            bad.append(f"{path.name}: computes a step-response crossing itself")
        if "edge_metrics" in _defined_functions(path) and "step_response(" not in text:
            bad.append(f"{path.name}: edge_metrics does not call pneucascade.step_response")
    return bad


def test_one_step_response_implementation():
    assert not _step_metric_problems(sorted(_package_modules())), _step_metric_problems(sorted(_package_modules()))
    users = [p for p in _package_modules() if "from pneucascade.step_response import" in p.read_text(encoding="utf-8")]
    assert {p.relative_to(REPO).as_posix() for p in users} >= {"synthesis/linear_sim.py", "cosim/metrics.py"}


def test_the_step_response_check_can_fail(tmp_path):
    copy = tmp_path / "linear_sim.py"
    copy.write_text("def edge_metrics(t, y):\n    above90 = np.nonzero(seg >= 0.9)[0]\n")
    assert len(_step_metric_problems([copy])) == 2


COMPILER_WRAPPER = REPO / "codegen" / "build.py"
CACHE = REPO / "codegen" / "cache.py"


def _process_problems(paths: list[Path]) -> list[str]:
    """Modules other than the compiler wrapper that start a process or look up a tool."""
    bad = []
    for path in paths:
        if path == COMPILER_WRAPPER:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import) and any(a.name == "subprocess" for a in node.names) or \
                    isinstance(node, ast.ImportFrom) and node.module == "subprocess":
                bad.append(f"{path.name}:{node.lineno}: imports subprocess")
            elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and \
                    (node.value.id, node.attr) in {("shutil", "which"), ("os", "system"), ("os", "popen")}:
                bad.append(f"{path.name}:{node.lineno}: {node.value.id}.{node.attr}")
    return bad


def test_one_compiler_wrapper():
    problems = _process_problems(sorted(_package_modules()))
    assert not problems, problems


def test_the_compiler_wrapper_check_can_fail(tmp_path):
    mod = tmp_path / "plant.py"
    mod.write_text("import shutil\nimport subprocess\ncc = shutil.which('gcc')\nsubprocess.run([cc])\n")
    assert len(_process_problems([mod])) == 2


def _cache_problems(paths: list[Path]) -> list[str]:
    bad = []
    for path in paths:
        if path == CACHE:
            continue
        text = path.read_text(encoding="utf-8")
        if "PNEUCASCADE_CACHE" in text or "pneucascade-cache" in text or "def cache_dir" in text:
            bad.append(f"{path.name}: a cache location of its own")
        if "cache_dir()" in text and path != COMPILER_WRAPPER:
            bad.append(f"{path.name}: writes into the cache itself (go through codegen.cache or codegen.build)")
    return bad


def test_one_cache():
    problems = _cache_problems(sorted(_package_modules()))
    assert not problems, problems
    # the documented location is the one the code uses
    doc = (REPO / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert "PNEUCASCADE_CACHE" in doc and "pneucascade-cache-" in doc and "codegen/cache.py" in doc


def test_the_cache_check_can_fail(tmp_path):
    mod = tmp_path / "plant.py"
    mod.write_text("def cache_dir():\n    return os.environ.get('PNEUCASCADE_CACHE')\nout = cache_dir() / 'x.so'\n")
    assert len(_cache_problems([mod])) == 2


def _any_fields(path: Path) -> list[str]:
    """Fields of the dataclasses in ``path`` typed as a bare ``Any`` (or ``Any | None``): a
    stand-in for a real type. A container of ``Any`` (``tuple[Any, ...]``, the heterogeneous TOML
    values of a search space) says what it is and passes."""
    bad = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ClassDef) and any("dataclass" in ast.unparse(d) for d in node.decorator_list):
            for item in node.body:
                if isinstance(item, ast.AnnAssign) and \
                        re.fullmatch(r"(Any|Optional\[Any\]|Any \| None|None \| Any)", ast.unparse(item.annotation)):
                    bad.append(f"{path.name}:{item.lineno}: {node.name}.{ast.unparse(item.target)}")
    return bad


def test_hand_offs_are_typed():
    bad = [b for p in sorted(_package_modules()) for b in _any_fields(p)]
    assert not bad, bad
    import typing

    from pneucascade.synthesis.cascade import CascadeModel
    from pneucascade.synthesis.gpc import GpcDesign
    from pneucascade.synthesis.hinf import HinfDesign
    from pneucascade.synthesis.pipeline import Synthesis

    hints = typing.get_type_hints(Synthesis, localns={"HinfDesign": HinfDesign, "CascadeModel": CascadeModel,
                                                      "GpcDesign": GpcDesign})
    assert hints["hinf"] is HinfDesign and hints["cascade"] is CascadeModel and hints["gpc"] is GpcDesign
    assert hints["gpc_payload"] == tuple[GpcDesign, ...]


def test_the_typed_hand_off_check_can_fail(tmp_path):
    mod = tmp_path / "pipeline.py"
    mod.write_text("@dataclass(frozen=True)\nclass S:\n    hinf: Any  # HinfDesign\n    n: int\n"
                   "    gpc: Any | None = None\n    values: tuple[Any, ...] = ()\n")
    assert _any_fields(mod) == ["pipeline.py:3: S.hinf", "pipeline.py:5: S.gpc"]
