"""Median real-time factor of the `pulse` co-simulation (cascade, generated C, config precision),
in the compiled loop (cosim/cloop.py, the default) and, for the ratio, in the Python loop.

Usage: .venv/bin/python benchmarks/bench_cosim.py [CONFIG] [--repeats N]
Counts only the closed loop (plant + sensors + controller), not design or compilation (cached),
nor the set-up of the run's arrays. Each engine: one warm-up run, then N runs, the median.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from pneucascade.config import load_config
from pneucascade.cosim.run import simulate

REPO = Path(__file__).resolve().parent.parent
TARGET = 200.0   # issue: the pulse co-simulation at least 200x faster than real time


def measure(cfg, repeats: int) -> dict:
    """Real-time factors of ``repeats`` pulse runs per engine (after one warm-up each)."""
    out = {}
    for engine in ("c", "python"):
        simulate(cfg, "pulse", engine=engine)   # warm the caches (design, compiled plant and controller)
        out[engine] = [simulate(cfg, "pulse", engine=engine).result.realtime_factor for _ in range(repeats)]
    return out


def step_text(cfg) -> str:
    c = cfg.controller
    per_sample = max(1, -(-cfg.simulation.plant_substeps // c.inner_rate_multiple))
    return (f"RK4 h = {1e3 * c.inner_sample_time_s / per_sample:g} ms ({per_sample} substeps per "
            f"{1e3 * c.inner_sample_time_s:g} ms loop sample)")


def run() -> list[dict]:
    """benchmarks/run protocol: one row per shipped config (7 runs per engine after a warm-up)."""
    rows = []
    for name in ("paper_rodless", "paper_double_acting"):
        cfg = load_config(REPO / "configs" / f"{name}.toml")
        f = measure(cfg, 7)
        med, med_py = statistics.median(f["c"]), statistics.median(f["python"])
        rows.append({"name": f"{name}: co-simulation real-time factor (pulse)", "value": round(med, 1), "unit": "x",
                     "target": f">= {TARGET:g}", "ok": med >= TARGET,
                     "detail": f"median of 7 closed-loop runs in the compiled loop (min {min(f['c']):.0f}x, max "
                               f"{max(f['c']):.0f}x), {step_text(cfg)}, generated C {cfg.codegen.precision}; "
                               f"Python loop median {med_py:.0f}x, ratio {med / med_py:.2f}"})
        rows.append({"name": f"{name}: co-simulation speed-up, compiled / Python loop", "value": round(med / med_py, 2),
                     "unit": "x", "target": "", "ok": None,
                     "detail": "ratio of the medians of 7 pulse runs each (same plant, same generated C)"})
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
