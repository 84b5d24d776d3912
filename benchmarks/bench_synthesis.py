"""Wall time of one inner-loop H-infinity synthesis with its verification (median of 20 runs).

One run is ``synthesis.hinf.design_inner`` on the shipped config: two LMI solves (optimum and
conditioning re-solve, cvxpy build included), recovery, independent verification (AB13DD norm,
frequency sweep, SB10AD Riccati bound), Tustin discretisation. Imports and the first (warm-up)
run are excluded. Target (issue 3): under 0.5 s on the 2-core project machine.

Run alone: ``.venv/bin/python benchmarks/bench_synthesis.py``, or with ``benchmarks/run synthesis``.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

RUNS = 20
TARGET_S = 0.5


def _times(config: Path, solver: str) -> tuple[list[float], float]:
    from pneucascade.config import load_config
    from pneucascade.synthesis.hinf import design_inner

    cfg = load_config(config, [f'controller.hinf.solver="{solver}"'])
    spec, ts = cfg.controller.hinf, cfg.controller.inner_sample_time_s
    design_inner(spec, ts)  # warm-up
    times, lmi = [], []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        d = design_inner(spec, ts)
        times.append(time.perf_counter() - t0)
        lmi.append(d.solve_seconds)
    return times, statistics.median(lmi)


def run() -> list[dict]:
    config = Path(__file__).resolve().parent.parent / "configs" / "paper_rodless.toml"
    times, lmi = _times(config, "clarabel")
    med = statistics.median(times)
    return [{"name": "hinf synthesis + verification (clarabel)", "value": round(med, 4), "unit": "s",
             "target": f"< {TARGET_S}", "ok": med < TARGET_S,
             "detail": f"median of {RUNS} design_inner runs on paper_rodless.toml (min {min(times):.4f} s, "
                       f"max {max(times):.4f} s; LMI build+solve median {lmi:.4f} s)"}]


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']}: {row['value']} {row['unit']} (target {row['target']}, ok={row['ok']}); {row['detail']}")
