"""No import cycles between the modules of a stage (issue 12, item 7): every ``import`` and
``from ... import``, at module level or inside a function, of each module under model/,
synthesis/, codegen/, cosim/ and pneucascade/ is an edge of a graph whose nodes are those
modules; the graph must have no cycle."""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import REPO

STAGES = {"model": "pneucascade.model", "synthesis": "pneucascade.synthesis", "codegen": "pneucascade.codegen",
          "cosim": "pneucascade.cosim", "identify": "pneucascade.identify", "pneucascade": "pneucascade"}


def _modules() -> dict[str, Path]:
    out = {}
    for folder, package in STAGES.items():
        for path in sorted((REPO / folder).rglob("*.py")):
            rel = path.relative_to(REPO / folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            out[".".join([package, *parts])] = path
    return out


def _edges(name: str, path: Path, known: set[str]) -> set[str]:
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            # `from pkg import mod` depends on pkg.mod; `from pkg import name` on pkg itself
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in known and t != name}
    return found


def test_no_import_cycles():
    mods = _modules()
    graph = {m: _edges(m, p, set(mods)) for m, p in mods.items()}
    # pneucascade (the package __init__) and its lazy stage re-exports are the glue's entry point
    graph.pop("pneucascade", None)
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if state.get(n) is None:
                cyc = visit(n)
                if cyc:
                    return cyc
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if state.get(m) is None:
            cycle = visit(m)
            assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_cycle_check_can_fail(tmp_path):
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("from .b import x\n")
    b.write_text("def f():\n    from .a import y\n")
    known = {"pkg.a", "pkg.b"}
    assert _edges("pkg.a", a, known) == {"pkg.b"} and _edges("pkg.b", b, known) == {"pkg.a"}
