"""Campaign throughput (issue 15): robustness samples/s on the local cores, a 100 x 20 `tune`, and
the Dask overhead against the local pool.

* robustness: ``run_robustness(cfg, N, jobs=2)`` after a warm-up (the design, the generated C and
  the compiled testbed are built once, before the clock), N = 200 pulse samples; median of 3.
* Dask overhead: the same 200 samples on a ``LocalCluster`` of 2 worker processes x 1 thread,
  started here and warmed by a first campaign (each worker builds its context once), against the
  local pool of 2 processes; the ratio of the median wall times (> 1: Dask is slower).
* tune: ``pneucascade tune`` of the shipped rodless config over the example space of
  docs/campaigns.md, 100 candidates x 20 samples, 2 local processes, one fresh campaign folder,
  timed from start to the written files (in-process: imports excluded).

The machine is shared: each row carries the 1-minute load average before and after.

    .venv/bin/python benchmarks/bench_campaign.py [--quick]
"""

from __future__ import annotations

import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SAMPLES = 200
ROBUST_TARGET = 100.0     # samples/s on 2 cores (issue 15)
TUNE_TARGET_S = 600.0     # 100 candidates x 20 samples in under 10 min (issue 15)


def _load() -> str:
    return f"{os.getloadavg()[0]:.1f}"


def _cpu() -> float:
    """CPU seconds [s] of this process and its finished children (the local pool's workers)."""
    import resource

    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def robustness_rows(cfg, samples: int = SAMPLES, repeats: int = 3) -> list[dict]:
    import distributed

    from pneucascade.cosim.robustness import run_robustness

    run_robustness(cfg, 4, seed=1, jobs=2)                  # warm: context built in this process
    load0 = _load()
    local, cpu = [], []
    for r in range(repeats):
        t0, c0 = time.perf_counter(), _cpu()
        run_robustness(cfg, samples, seed=100 + r, jobs=2)
        local.append(time.perf_counter() - t0)
        cpu.append(_cpu() - c0)
    load1 = _load()
    rate = samples / statistics.median(local)
    cpu_per_sample = statistics.median(cpu) / samples
    rows = [{"name": "paper_rodless: robustness throughput, 2 local processes", "value": round(rate, 1),
             "unit": "samples/s", "target": f">= {ROBUST_TARGET:g}", "ok": rate >= ROBUST_TARGET,
             "detail": f"{samples} pulse samples per run, median of {repeats} runs ({', '.join(f'{t:.2f}' for t in local)}"
                       f" s), context built before the clock; CPU time {1e3 * cpu_per_sample:.1f} ms per sample "
                       f"(pool workers included), i.e. {2 / cpu_per_sample:.0f} samples/s on 2 idle cores; load average "
                       f"{load0} -> {load1} on {os.cpu_count()} cores shared with other jobs"}]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cl:
        addr = cl.scheduler_address
        run_robustness(cfg, 8, seed=1, scheduler=addr)          # warm the workers' contexts
        load0 = _load()
        dask = []
        for r in range(repeats):
            t0 = time.perf_counter()
            run_robustness(cfg, samples, seed=100 + r, scheduler=addr)
            dask.append(time.perf_counter() - t0)
        load1 = _load()
    ratio = statistics.median(dask) / statistics.median(local)
    rows.append({"name": "paper_rodless: Dask overhead, LocalCluster / local pool wall time", "value": round(ratio, 3),
                 "unit": "x", "target": "", "ok": None,
                 "detail": f"{samples} samples, 2 worker processes x 1 thread vs a pool of 2 processes; medians "
                           f"{statistics.median(dask):.2f} s vs {statistics.median(local):.2f} s "
                           f"(Dask runs {', '.join(f'{t:.2f}' for t in dask)} s); load average {load0} -> {load1}"})
    return rows


def example_space() -> str:
    text = (REPO / "docs" / "campaigns.md").read_text()
    return re.findall(r"```toml\n(.*?)```", text, re.S)[0]


def tune_row(cfg, budget: int = 100, samples: int = 20) -> dict:
    from pneucascade.cosim.space import load_space
    from pneucascade.cosim.tune import run_tune

    with tempfile.TemporaryDirectory(prefix="bench-tune-") as tmp:
        space_path = Path(tmp) / "space.toml"
        space_path.write_text(example_space())
        space = load_space(space_path, cfg)
        load0 = _load()
        t0, c0 = time.perf_counter(), _cpu()
        res = run_tune(cfg, space, Path(tmp) / "run", samples=samples, budget=budget, seed=0, jobs=2)
        wall, cpu = time.perf_counter() - t0, _cpu() - c0
        load1 = _load()
    return {"name": f"paper_rodless: tune, {budget} candidates x {samples} samples, 2 local processes",
            "value": round(wall, 1), "unit": "s", "target": f"< {TUNE_TARGET_S:g}", "ok": wall < TUNE_TARGET_S,
            "detail": f"example space of docs/campaigns.md, seed 0: {res.ok} candidates designed and simulated, "
                      f"{res.candidates - res.ok} failed, {res.meeting_all} meet every goal, Pareto set {res.pareto}; "
                      f"one run; CPU time {cpu:.0f} s (pool workers included), i.e. {cpu / 2:.0f} s on 2 idle cores; "
                      f"load average {load0} -> {load1} on {os.cpu_count()} cores shared with other jobs"}


def run(quick: bool = False) -> list[dict]:
    from pneucascade.config import load_config

    cfg = load_config(REPO / "configs" / "paper_rodless.toml")
    if quick:
        return robustness_rows(cfg, 40, 1) + [tune_row(cfg, 4, 2)]
    return robustness_rows(cfg) + [tune_row(cfg)]


if __name__ == "__main__":
    for row in run(quick="--quick" in sys.argv):
        print(f"{row['name']}: {row['value']} {row['unit']} (target {row['target']}, ok={row['ok']}); {row['detail']}")
