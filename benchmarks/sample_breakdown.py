"""CPU time of one robustness sample, part by part (paper_rodless, pulse), in this process.

Each part is timed with ``time.thread_time`` around the function that does it (wrapped here, the
code itself untouched); "the rest" is the sample's total less the parts. Used for the before/after
table of docs/campaigns.md ("Speed"); not a benchmarks/run module (no target, no row).

    .venv/bin/python benchmarks/sample_breakdown.py [N_SAMPLES]
"""

from __future__ import annotations

import collections
import sys
import time
from pathlib import Path

from pneucascade.config import load_config
from pneucascade.cosim import cloop, loop, metrics, robustness, sensors
from pneucascade.model import cylinder

REPO = Path(__file__).resolve().parent.parent


def main(n: int = 200) -> dict[str, float]:
    cfg = load_config(REPO / "configs" / "paper_rodless.toml")
    robustness.context(cfg, "pulse")
    acc: collections.Counter = collections.Counter()

    def wrap(owner, name: str, label: str) -> None:
        inner = getattr(owner, name)

        def timed(*args, **kw):
            t0 = time.thread_time()
            out = inner(*args, **kw)
            acc[label] += time.thread_time() - t0
            return out

        setattr(owner, name, timed)

    wrap(cylinder, "sim_rest_state", "rest-state bisection")
    wrap(loop, "balanced_rest_state", "rest-state balance")
    wrap(cloop, "run_compiled", "compiled loop (one C call)")
    wrap(metrics, "compute_metrics", "metrics")
    wrap(robustness, "precision_deg", "precision")
    wrap(sensors.SensorModel, "pressure_noise", "pressure noise")
    samples = robustness.draw_samples(n, 4)
    for s in samples[:5]:                       # warm
        robustness.sample_task((cfg, "pulse", s))
    acc.clear()
    t0 = time.thread_time()
    for s in samples:
        robustness.sample_task((cfg, "pulse", s))
    total = (time.thread_time() - t0) / n
    parts = {k: v / n for k, v in acc.items()}
    parts["the rest (arrays, SimResult, records, config lookup)"] = total - sum(parts.values())
    parts["total per sample"] = total
    return parts


if __name__ == "__main__":
    for label, seconds in main(int(sys.argv[1]) if len(sys.argv) > 1 else 200).items():
        print(f"  {label:55s} {1e3 * seconds:6.2f} ms")
