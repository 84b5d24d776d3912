"""Median real-time factor of the `pulse` co-simulation (cascade, generated C, config precision),
in the compiled loop (cosim/cloop.py, the default) and, for the ratio, in the Python loop; and the
testbed's cost per RK4 step in instructions (callgrind: repeatable on this noisy machine).

Usage: .venv/bin/python benchmarks/bench_cosim.py [CONFIG] [--repeats N]
Counts only the closed loop (plant + sensors + controller), not design or compilation (cached),
nor the set-up of the run's arrays. Each engine: one warm-up run, then N runs, the median. The
target row is that wall-clock median as measured on this machine (its ok follows it, with the load
average in the detail); the CPU time of the same compiled-loop calls gives a second, labelled row.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from pneucascade.config import load_config
from pneucascade.cosim.run import simulate

REPO = Path(__file__).resolve().parent.parent
TARGET = 1000.0  # issue 15: the pulse co-simulation at least 1000x faster than real time (issue 7 asked 200x)
RK4_STEPS = 34000  # one 8.5 s pulse at h = 0.25 ms

# A C driver that loads the compiled testbed and advances it over a pulse-like run (+-1 V valve
# commands switching every 0.5 s, 8500 samples of 4 RK4 steps), for callgrind.
DRIVER = r"""
#include <dlfcn.h>
#include <stdio.h>
typedef int (*adv_t)(double *, double, const double *, double, int);
int main(int argc, char **argv)
{
    void *lib = dlopen(argv[1], RTLD_NOW);
    adv_t adv;
    double x[16] = {0};
    double p[16] = {0};
    int k, i, n = 0, nx = 0, np = 0;
    if (!lib) { puts(dlerror()); return 1; }
    adv = (adv_t)dlsym(lib, "pc_advance");
    if (sscanf(argv[2], "%d", &n) != 1 || sscanf(argv[3], "%d", &nx) != 1 || sscanf(argv[4], "%d", &np) != 1) return 2;
    for (i = 0; i < nx; ++i) sscanf(argv[5 + i], "%lf", &x[i]);
    for (i = 0; i < np; ++i) sscanf(argv[5 + nx + i], "%lf", &p[i]);
    for (k = 0; k < n; ++k) {      /* n samples of 4 steps; n = 0 measures the start-up alone */
        if (adv(x, (k / 500) % 2 ? 1.0 : -1.0, p, 0.00025, 4)) { printf("blew up at %d\n", k); return 1; }
    }
    printf("%.17g\n", x[0]);
    return 0;
}
"""


def measure(cfg, repeats: int) -> dict:
    """Real-time factors of ``repeats`` pulse runs per engine (after one warm-up each), on the wall
    time of the loop (``SimResult.realtime_factor``). "c_cpu": the compiled loop's simulated time
    over the CPU time of this thread inside the one foreign call (``cosim.cloop.run_compiled``),
    the same runs: a second figure that a shared machine's other jobs disturb less."""
    import time

    from pneucascade.cosim import cloop

    inner, cpu = cloop.run_compiled, []

    def timed(*args, **kw):
        t0 = time.thread_time()
        result = inner(*args, **kw)
        cpu.append(time.thread_time() - t0)
        return result

    out = {}
    cloop.run_compiled = timed
    try:
        for engine in ("c", "python"):
            simulate(cfg, "pulse", engine=engine)   # warm the caches (design, compiled plant and controller)
            out[engine] = []
            cpu.clear()
            for _ in range(repeats):
                run = simulate(cfg, "pulse", engine=engine)
                out[engine].append(run.result.realtime_factor)
            if engine == "c":
                out["c_cpu"] = [run.scenario.duration_s / c for c in cpu]
    finally:
        cloop.run_compiled = inner
    return out


def step_text(cfg) -> str:
    c = cfg.controller
    per_sample = max(1, -(-cfg.simulation.plant_substeps // c.inner_rate_multiple))
    return (f"RK4 h = {1e3 * c.inner_sample_time_s / per_sample:g} ms ({per_sample} substeps per "
            f"{1e3 * c.inner_sample_time_s:g} ms loop sample)")


def rk4_instructions(cfg) -> float | None:
    """Instructions per RK4 step of the compiled testbed (callgrind over 34000 steps, libm included),
    or None without valgrind/gcc."""
    from pneucascade.cosim.plant import compiled_plant, plant_model

    valgrind, gcc = shutil.which("valgrind"), shutil.which("gcc")
    if not (valgrind and gcc):
        return None
    plant, model = compiled_plant(cfg), plant_model(cfg)
    p = np.asarray(model.sim_nominal_parameters, dtype=float)
    x = np.asarray(model.sim_rest_state(cfg, 0.0, p), dtype=float)
    with tempfile.TemporaryDirectory(prefix="bench-rk4-") as tmp:
        (Path(tmp) / "drv.c").write_text(DRIVER)
        subprocess.run([gcc, "-O2", "-o", "drv", "drv.c", "-ldl"], cwd=tmp, check=True)
        state = [str(x.size), str(p.size), *map(repr, x.tolist()), *map(repr, p.tolist())]

        def refs(n_samples: int) -> int:
            out = subprocess.run([valgrind, "--tool=callgrind", "--callgrind-out-file=/dev/null", "./drv",
                                  str(plant.spec.library), str(n_samples), *state],
                                 cwd=tmp, check=True, capture_output=True, text=True)
            return next(int(line.split()[-1].replace(",", "")) for line in out.stderr.splitlines() if "refs:" in line)

        return (refs(RK4_STEPS // 4) - refs(0)) / RK4_STEPS


def testbed_ab(config: Path, rounds: int = 3) -> tuple[list[float], list[float]]:
    """CPU-time real-time factors of the compiled pulse loop, old testbed (before issue 15) and new,
    in interleaved fresh processes (benchmarks/testbed_ab.py): their ratio holds on a loaded machine."""
    import sys

    old, new = [], []
    for _ in range(rounds):
        for mode, out in (("old", old), ("new", new)):
            proc = subprocess.run([sys.executable, str(REPO / "benchmarks" / "testbed_ab.py"), mode, str(config)],
                                  check=True, capture_output=True, text=True)
            out.append(float(proc.stdout.split()[-1]))
    return old, new


def run() -> list[dict]:
    """benchmarks/run protocol: one row per shipped config (7 runs per engine after a warm-up)."""
    rows = []
    for name in ("paper_rodless", "paper_double_acting"):
        cfg = load_config(REPO / "configs" / f"{name}.toml")
        load0 = f"{os.getloadavg()[0]:.1f}"
        f = measure(cfg, 7)
        load1 = f"{os.getloadavg()[0]:.1f}"
        med, med_py = statistics.median(f["c"]), statistics.median(f["python"])
        rows.append({"name": f"{name}: co-simulation real-time factor (pulse)", "value": round(med, 1), "unit": "x",
                     "target": f">= {TARGET:g}", "ok": med >= TARGET,
                     "detail": f"simulated time / wall time of the loop, median of 7 closed-loop runs in the compiled "
                               f"loop (min {min(f['c']):.0f}x, max {max(f['c']):.0f}x), {step_text(cfg)}, generated C "
                               f"{cfg.codegen.precision}; ok follows this wall-clock figure as measured here, not a "
                               f"projection; Python loop median {med_py:.0f}x, ratio {med / med_py:.2f}; load average "
                               f"{load0} -> {load1} on {os.cpu_count()} cores (shared with other jobs when above 0)"})
        c_cpu = statistics.median(f["c_cpu"])
        rows.append({"name": f"{name}: co-simulation real-time factor on CPU time (pulse, compiled loop)",
                     "value": round(c_cpu, 1), "unit": "x", "target": "", "ok": None,
                     "detail": f"a second figure, not the target's measure: simulated time / CPU time of this thread "
                               f"inside the compiled loop's one call (cosim.cloop.run_compiled), the same 7 runs (min "
                               f"{min(f['c_cpu']):.0f}x, max {max(f['c_cpu']):.0f}x); load average {load0} -> {load1}"})
        rows.append({"name": f"{name}: co-simulation speed-up, compiled / Python loop", "value": round(med / med_py, 2),
                     "unit": "x", "target": "", "ok": None,
                     "detail": "ratio of the medians of 7 pulse runs each (same plant, same generated C)"})
        load0 = f"{os.getloadavg()[0]:.1f}"
        old, new = testbed_ab(REPO / "configs" / f"{name}.toml")
        ratio = statistics.median(new) / statistics.median(old)
        rows.append({"name": f"{name}: testbed speed-up over the issue-7 testbed (CPU time, A/B)", "value": round(ratio, 2),
                     "unit": "x", "target": "", "ok": None,
                     "detail": f"compiled pulse loop, simulated time / CPU time, median of 9 runs per process, 3 "
                               f"interleaved processes each (benchmarks/testbed_ab.py): old {', '.join(f'{v:.0f}' for v in old)}x, "
                               f"new {', '.join(f'{v:.0f}' for v in new)}x; from the about 400x of the old testbed on a quiet "
                               f"machine (issue 15) this projects {400 * ratio:.0f}x; load average {load0} -> "
                               f"{os.getloadavg()[0]:.1f}"})
        instr = rk4_instructions(cfg)
        if instr is not None:
            rows.append({"name": f"{name}: testbed instructions per RK4 step", "value": round(instr, 1),
                         "unit": "instr", "target": "", "ok": None,
                         "detail": "callgrind over 34000 steps of the compiled testbed (libm included; the driver's "
                                   "own start-up subtracted), pulse-like +-1 V commands; 7006 (rodless) / 7013 before issue 15 "
                                   "(no CSE, two-branch valve edges, libm fmax/fmin, -O2)"})
    return rows


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("config", nargs="?", default=str(REPO / "configs" / "paper_rodless.toml"))
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    cfg = load_config(args.config)
    f = measure(cfg, args.repeats)
    med, med_py = statistics.median(f["c"]), statistics.median(f["python"])
    print(f"{cfg.name} pulse, {step_text(cfg)}, {args.repeats} runs per engine:")
    print(f"  compiled loop: median realtime factor {med:.0f}x (min {min(f['c']):.0f}x, max {max(f['c']):.0f}x)"
          f"  target >= {TARGET:g}x: {'met' if med >= TARGET else 'NOT met'}")
    print(f"  Python loop:   median realtime factor {med_py:.0f}x (min {min(f['python']):.0f}x, "
          f"max {max(f['python']):.0f}x)")
    print(f"  ratio compiled / Python: {med / med_py:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
