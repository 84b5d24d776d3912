"""Cortex-M4 instructions per path of NAME_step (issue 18 item 7: the M4 is the timing reference).

Each shipped config's float build is linked into a bare-metal image (arm-none-eabi-gcc -Os, the
M4 flags, codegen/build.py build_qemu_image) with the main of tests/support/templates/m4_paths_main.c.j2
and run on qemu-system-arm -M mps2-an386 with ``-singlestep -d exec,nochain``: one trace line per
executed instruction, counted from the entry of NAME_step to its return (tests/support/m4_paths.py).
Per path: the worst call (and the mean); "mean" is over the recorded closed loop (the normal
cycle, one GPC call in INNER_RATE_MULTIPLE); the worst/mean ratio is the closed loop's worst call
over that mean. Targets (issue 18): worst <= 400 on every path (the gap paths included), mean <= 250, N = 50.

    .venv/bin/python benchmarks/bench_m4_paths.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from tests.support import harness, m4_paths  # noqa: E402

CONFIGS = ("paper_rodless", "paper_double_acting")
WORST_TARGET = 400
MEAN_TARGET = 250
# the paths of the table first, then the GPC calls after gaps; the goal is on every path (the
# worst NAME_step call, tests/test_codegen_qemu.py)
MAIN_PATHS = ("inner", "gpc", "saturated inner", "saturated gpc", "bad_input", "singular")


def measure(name: str, tmp: Path) -> tuple[int, m4_paths.PathCounts]:
    p = harness.prepare(REPO / "configs" / f"{name}.toml", tmp / "gen")
    return p.spec.horizon, m4_paths.count_paths(p.spec, p.plant, p.gen_dir, tmp / "run")


def run() -> list[dict]:
    rows = []
    how = ("qemu-system-arm -M mps2-an386 -singlestep -d exec,nochain, instructions from the entry of NAME_step "
           "to its return, arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os, "
           "float build")
    for name in CONFIGS:
        with tempfile.TemporaryDirectory(prefix="bench-m4-paths-") as tmp:
            horizon, c = measure(name, Path(tmp))
        for path in (*MAIN_PATHS, *(k for k in m4_paths.PATHS if k not in MAIN_PATHS)):
            v = c.path(path)
            if len(v) == 0:
                raise RuntimeError(f"{name}: the M4 main did not reach the path {path!r}")
            rows.append({"name": f"{name}: M4 instructions, {path} (worst)", "value": int(v.max()), "unit": "instr",
                         "target": f"<= {WORST_TARGET}", "ok": bool(v.max() <= WORST_TARGET),
                         "detail": f"{how}; {m4_paths.PATHS[path]}; {len(v)} calls, mean {v.mean():.1f}; N = {horizon}"})
        cl = c.closed_loop
        rows.append({"name": f"{name}: M4 instructions per NAME_step (mean, closed loop)", "value": round(float(cl.mean()), 1),
                     "unit": "instr", "target": f"<= {MEAN_TARGET}", "ok": bool(cl.mean() <= MEAN_TARGET),
                     "detail": f"{how}; mean over {len(cl)} recorded closed-loop calls (one GPC call in "
                               f"INNER_RATE_MULTIPLE); N = {horizon}"})
        rows.append({"name": f"{name}: M4 worst/mean ratio (closed loop)", "value": round(float(cl.max() / cl.mean()), 2),
                     "unit": "", "target": "", "ok": None,
                     "detail": f"worst closed-loop call {int(cl.max())} over the mean {cl.mean():.1f}"})
    return rows


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']}: {row['value']} {row['unit']} ok={row['ok']}; {row['detail']}")
    sys.exit(0)
