"""Campaign throughput (issue 15): robustness samples/s on the local cores, a 100 x 20 `tune`, and
the Dask overhead against the local pool.

* robustness: ``run_robustness(cfg, N, jobs=2)`` after a warm-up (the design, the generated C and
  the compiled testbed are built once, before the clock), N = 200 pulse samples; median of 3.
  The target row is the wall-clock throughput measured on the machine it runs on (its ok follows
  that figure); a second row gives the CPU-time throughput (2 cores / CPU seconds per sample),
  which is what the same code gives on 2 idle cores, clearly labelled as such.
* Dask overhead: the same 200 samples on a ``LocalCluster`` of 2 worker processes x 1 thread,
  started here and warmed by a first campaign (each worker builds its context once), against the
  local pool of 2 processes, the runs interleaved (local, Dask, local, ...) so both see the same
  load; the ratio of the median wall times (> 1: Dask is slower), and of the CPU times (this
  process and the cluster's processes, psutil, against this process and the pool's workers).
* tune: ``pneucascade tune`` of the shipped rodless config over the example space of
  docs/campaigns.md, 100 candidates x 20 samples, 2 local processes, one fresh campaign folder,
  timed from start to the written files (in-process: imports excluded); its CPU time over 2
  cores as a second row.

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


def _tree_cpu() -> float:
    """CPU seconds [s] of this process and of its live children (a LocalCluster's nannies and
    workers), user + system (psutil, a dependency of distributed)."""
    import psutil

    me = psutil.Process()
    total = sum(me.cpu_times()[:2])
    for child in me.children(recursive=True):
        try:
            total += sum(child.cpu_times()[:2])
        except psutil.NoSuchProcess:
            pass
    return total


def robustness_rows(cfg, samples: int = SAMPLES, repeats: int = 3) -> list[dict]:
    """The local pool and a LocalCluster, ``repeats`` runs each, interleaved (local, Dask, local, ...)
    so that both see the same load on a shared machine."""
    import distributed

    from pneucascade.cosim.robustness import run_robustness

    run_robustness(cfg, 4, seed=1, jobs=2)                  # warm: context built in this process
    local, cpu, dask, dask_cpu = [], [], [], []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cl:
        addr = cl.scheduler_address
        run_robustness(cfg, 8, seed=1, scheduler=addr)          # warm the workers' contexts
        load0 = _load()
        for r in range(repeats):
            t0, c0 = time.perf_counter(), _cpu()
            run_robustness(cfg, samples, seed=100 + r, jobs=2)
            local.append(time.perf_counter() - t0)
            cpu.append(_cpu() - c0)
            t0, c0 = time.perf_counter(), _tree_cpu()
            run_robustness(cfg, samples, seed=100 + r, scheduler=addr)
            dask.append(time.perf_counter() - t0)
            dask_cpu.append(_tree_cpu() - c0)
        load1 = _load()
    rate = samples / statistics.median(local)
    cpu_per_sample = statistics.median(cpu) / samples
    rows = [{"name": "paper_rodless: robustness throughput, 2 local processes (wall clock)", "value": round(rate, 1),
             "unit": "samples/s", "target": f">= {ROBUST_TARGET:g}", "ok": rate >= ROBUST_TARGET,
             "detail": f"{samples} pulse samples per run / median wall time of {repeats} runs "
                       f"({', '.join(f'{t:.2f}' for t in local)} s), context built before the clock; ok follows this "
                       f"wall-clock figure as measured here, not a projection; load average {load0} -> {load1} on "
                       f"{os.cpu_count()} cores (shared with other jobs when above 0)"},
            {"name": "paper_rodless: robustness throughput from CPU time (2 cores / CPU per sample)",
             "value": round(2 / cpu_per_sample, 1), "unit": "samples/s", "target": "", "ok": None,
             "detail": f"a second figure, not the target's measure: median CPU time per sample "
                       f"{1e3 * cpu_per_sample:.2f} ms (this process and the pool workers, user + system, "
                       f"resource.getrusage), i.e. what 2 otherwise idle cores would give; runs of {samples} samples, "
                       f"load average {load0} -> {load1}"}]
    ratio = statistics.median(dask) / statistics.median(local)
    cpu_ratio = statistics.median(dask_cpu) / statistics.median(cpu)
    rows.append({"name": "paper_rodless: Dask overhead, LocalCluster / local pool wall time", "value": round(ratio, 3),
                 "unit": "x", "target": "", "ok": None,
                 "detail": f"{samples} samples, 2 worker processes x 1 thread vs a pool of 2 processes, runs "
                           f"interleaved; medians {statistics.median(dask):.2f} s vs {statistics.median(local):.2f} s "
                           f"(Dask runs {', '.join(f'{t:.2f}' for t in dask)} s); load average {load0} -> {load1}"})
    rows.append({"name": "paper_rodless: Dask overhead, LocalCluster / local pool CPU time", "value": round(cpu_ratio, 3),
                 "unit": "x", "target": "", "ok": None,
                 "detail": f"the same runs: CPU time of this process and the cluster's processes (psutil) against this "
                           f"process and the pool's workers; medians {statistics.median(dask_cpu):.2f} s vs "
                           f"{statistics.median(cpu):.2f} s"})
    return rows


def example_space() -> str:
    text = (REPO / "docs" / "campaigns.md").read_text()
    return re.findall(r"```toml\n(.*?)```", text, re.S)[0]


def tune_rows(cfg, budget: int = 100, samples: int = 20) -> list[dict]:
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
    detail = (f"example space of docs/campaigns.md, seed 0: {res.ok} candidates designed and simulated, "
              f"{res.candidates - res.ok} failed, {res.meeting_all} meet every goal, Pareto set {res.pareto}")
    return [{"name": f"paper_rodless: tune, {budget} candidates x {samples} samples, 2 local processes (wall clock)",
             "value": round(wall, 1), "unit": "s", "target": f"< {TUNE_TARGET_S:g}", "ok": wall < TUNE_TARGET_S,
             "detail": f"{detail}; one run, wall time from start to the written files (imports excluded); ok follows "
                       f"this wall-clock figure as measured here, not a projection; load average {load0} -> {load1} "
                       f"on {os.cpu_count()} cores (shared with other jobs when above 0)"},
            {"name": f"paper_rodless: tune, {budget} x {samples}, CPU time / 2 cores", "value": round(cpu / 2, 1),
             "unit": "s", "target": "", "ok": None,
             "detail": f"a second figure, not the target's measure: CPU time {cpu:.1f} s of this process and the pool "
                       f"workers (user + system) over 2 cores, i.e. the wall time 2 otherwise idle cores would need; "
                       f"load average {load0} -> {load1}"}]


def run(quick: bool = False) -> list[dict]:
    from pneucascade.config import load_config

    cfg = load_config(REPO / "configs" / "paper_rodless.toml")
    if quick:
        return robustness_rows(cfg, 40, 1) + tune_rows(cfg, 4, 2)
    return robustness_rows(cfg) + tune_rows(cfg)


if __name__ == "__main__":
    for row in run(quick="--quick" in sys.argv):
        print(f"{row['name']}: {row['value']} {row['unit']} (target {row['target']}, ok={row['ok']}); {row['detail']}")
