"""Wall time a user waits for: ``pneucascade generate CONFIG --out TMP`` and ``pneucascade synth
CONFIG`` per shipped config (median of RUNS runs, each a fresh process: imports, model,
synthesis with verification, rendering, the host and Cortex-M4 compiles of the manifest), and
the in-process synthesis pipeline (``synthesis.pipeline.synthesize``: H-infinity + cascade
model + GPC, verified; median of RUNS after a warm-up).

Wall times on the shared 2-core machine are noisy: medians, with min and max in the detail.

    .venv/bin/python benchmarks/bench_generate.py
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CONFIGS = ("paper_rodless", "paper_double_acting")
RUNS = 5
GENERATE_TARGET_S = 10.0
SYNTH_TARGET_S = 5.0


def _cli_times(args: list[str]) -> list[float]:
    times = []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "pneucascade", *args], cwd=REPO, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return times


def _row(name: str, times: list[float], target: float, what: str) -> dict:
    med = statistics.median(times)
    return {"name": name, "value": round(med, 3), "unit": "s", "target": f"< {target:g}", "ok": med < target,
            "detail": f"median of {len(times)} {what} (min {min(times):.3f} s, max {max(times):.3f} s)"}


def run() -> list[dict]:
    from pneucascade.config import load_config
    from pneucascade.synthesis.pipeline import synthesize

    rows = []
    for name in CONFIGS:
        config = REPO / "configs" / f"{name}.toml"
        with tempfile.TemporaryDirectory(prefix="bench-generate-") as tmp:
            rows.append(_row(f"{name}: pneucascade generate", _cli_times(["generate", str(config), "--out", tmp]),
                             GENERATE_TARGET_S, "fresh processes of `pneucascade generate CONFIG --out TMP`"))
        rows.append(_row(f"{name}: pneucascade synth", _cli_times(["synth", str(config)]), SYNTH_TARGET_S,
                         "fresh processes of `pneucascade synth CONFIG`"))
        cfg = load_config(config)
        synthesize(cfg)  # warm-up: imports, cvxpy canonicalisation caches
        times = []
        for _ in range(RUNS):
            t0 = time.perf_counter()
            synthesize(cfg)
            times.append(time.perf_counter() - t0)
        rows.append(_row(f"{name}: synthesis pipeline (in process)", times, SYNTH_TARGET_S,
                         "synthesis.pipeline.synthesize(cfg) calls after a warm-up"))
    return rows


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']}: {row['value']} {row['unit']} (target {row['target']}, ok={row['ok']}); {row['detail']}")
