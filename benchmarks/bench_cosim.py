"""Median real-time factor of the `pulse` co-simulation (cascade, generated C, config precision).

Usage: .venv/bin/python benchmarks/bench_cosim.py [CONFIG] [--repeats N]
Counts only the closed loop (plant + sensors + controller), not design or compilation (cached).
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from pneucascade.config import load_config
from pneucascade.cosim.run import simulate

REPO = Path(__file__).resolve().parent.parent


def run() -> list[dict]:
    """benchmarks/run protocol: one row per shipped config (7 runs after a warm-up)."""
    rows = []
    for name in ("paper_rodless", "paper_double_acting"):
        cfg = load_config(REPO / "configs" / f"{name}.toml")
        simulate(cfg, "pulse")
        factors = [simulate(cfg, "pulse").result.realtime_factor for _ in range(7)]
        med = statistics.median(factors)
        rows.append({"name": f"{name}: co-simulation real-time factor (pulse)", "value": round(med, 1), "unit": "x",
                     "target": "> 1", "ok": med > 1.0,
                     "detail": f"median of 7 closed-loop runs (min {min(factors):.0f}x, max {max(factors):.0f}x), "
                               f"{cfg.simulation.plant_substeps} RK4 substeps per sample, generated C via ctypes"})
    return rows


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("config", nargs="?", default=str(REPO / "configs" / "paper_rodless.toml"))
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    cfg = load_config(args.config)
    simulate(cfg, "pulse")  # warm the caches (design, compiled plant and controller)
    factors = [simulate(cfg, "pulse").result.realtime_factor for _ in range(args.repeats)]
    print(f"{cfg.name} pulse: median realtime factor {statistics.median(factors):.0f}x "
          f"(min {min(factors):.0f}x, max {max(factors):.0f}x, {args.repeats} runs, "
          f"{cfg.simulation.plant_substeps} RK4 substeps per {cfg.controller.sample_time_s:g} s sample)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
