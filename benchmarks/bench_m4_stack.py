"""Cortex-M4F worst-case stack of NAME_step, from GCC's -fstack-usage / -fcallgraph-info=su.

Each committed generated/NAME (float build) is compiled with arm-none-eabi-gcc and the project's
M4 flags (codegen/build.py M4_FLAGS, -Os). GCC writes every function's frame size (.su, all
"static": no alloca, no VLA) and the call graph with those sizes (.ci). The worst case is the
largest sum of frames along a call path from NAME_step (the graph is acyclic: no recursion).
Text, data and bss of the same objects come with them (arm-none-eabi-size).

    .venv/bin/python benchmarks/bench_m4_stack.py
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CONFIGS = ("paper_rodless", "paper_double_acting")
STACK_TARGET_BYTES = 1024   # a comfortable share of a small M4's main stack


def parse_callgraph(ci_files: list[Path]) -> tuple[dict[str, int], dict[str, set[str]], set[str]]:
    """(frame bytes per function, callees per function, functions whose frame is not static)."""
    frames: dict[str, int] = {}
    edges: dict[str, set[str]] = {}
    dynamic: set[str] = set()
    node = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"')
    edge = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
    for ci in ci_files:
        for line in ci.read_text().splitlines():
            m = node.search(line)
            if m:
                size = re.search(r"\\n(\d+) bytes \(([a-z,]+)\)", m.group(2))
                if size:
                    frames[m.group(1)] = int(size.group(1))
                    if size.group(2) != "static":
                        dynamic.add(m.group(1))
                continue
            m = edge.search(line)
            if m:
                edges.setdefault(m.group(1), set()).add(m.group(2))
    return frames, edges, dynamic


def worst_path(root: str, frames: dict[str, int], edges: dict[str, set[str]]) -> tuple[int, list[str]]:
    """Largest sum of frames on a call path from ``root``; raises on recursion or an unknown callee."""
    memo: dict[str, tuple[int, list[str]]] = {}

    def visit(f: str, stack: tuple[str, ...]) -> tuple[int, list[str]]:
        if f in stack:
            raise ValueError(f"recursion through {f}: the stack is unbounded")
        if f in memo:
            return memo[f]
        if f not in frames:
            raise ValueError(f"{f} has no stack-usage record (an external call?)")
        best = (0, [])
        for g in sorted(edges.get(f, ())):
            best = max(best, visit(g, stack + (f,)), key=lambda t: t[0])
        memo[f] = (frames[f] + best[0], [f, *best[1]])
        return memo[f]

    return visit(root, ())


def measure(name: str, tmp: Path) -> dict:
    from pneucascade.codegen import build

    gen = REPO / "generated" / name
    objs = []
    for src in build.sources(gen):
        obj = tmp / (src.stem + ".o")
        subprocess.run([build.tool(build.ARM_GCC), "-std=c99", *build.M4_FLAGS, "-ffunction-sections",
                        "-fdata-sections", "-fstack-usage", "-fcallgraph-info=su", build.precision_define(gen, "float"),
                        "-I", str(gen), "-c", str(src), "-o", str(obj)], cwd=tmp, check=True,
                       capture_output=True, text=True)
        objs.append(obj)
    frames, edges, dynamic = parse_callgraph(sorted(tmp.glob("*.ci")))
    total, path = worst_path(f"{name}_step", frames, edges)
    sizes = build.object_sizes(objs)
    return {"stack": total, "path": path, "dynamic": sorted(dynamic), **sizes}


def run() -> list[dict]:
    rows = []
    for name in CONFIGS:
        with tempfile.TemporaryDirectory(prefix="bench-m4-") as tmp:
            r = measure(name, Path(tmp))
        flags = "arm-none-eabi-gcc -mcpu=cortex-m4 -mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os"
        rows.append({"name": f"{name}: M4 worst-case stack of NAME_step", "value": r["stack"], "unit": "B",
                     "target": f"<= {STACK_TARGET_BYTES}", "ok": r["stack"] <= STACK_TARGET_BYTES and not r["dynamic"],
                     "detail": f"-fstack-usage + -fcallgraph-info=su, {flags}; path " + " -> ".join(r["path"])
                               + (f"; non-static frames: {r['dynamic']}" if r["dynamic"] else "; every frame static")})
        for part in ("text", "data", "bss"):
            rows.append({"name": f"{name}: M4 {part}", "value": r[part], "unit": "B", "target": "", "ok": None,
                         "detail": f"arm-none-eabi-size of NAME.o + NAME_fl.o, {flags} -ffunction-sections"})
    return rows


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']}: {row['value']} {row['unit']} ok={row['ok']}; {row['detail']}")
    sys.exit(0)
