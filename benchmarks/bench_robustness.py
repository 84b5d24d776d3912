"""Wall time of ``pneucascade robustness CONFIG --samples 1000`` on the local cores.

Issue 7: 1000 samples must finish in under 10 minutes on the 2-core project machine. One fresh
process per config, timed from start to exit (imports, design, generation check, compiles of
plant and controller, the 1000 closed-loop pulse runs over every local core, the histogram and
the JSON). Also reported: the fraction of samples meeting the paper's 1 deg goal (an outcome of
the current design, not a performance target: no ok flag).

    .venv/bin/python benchmarks/bench_robustness.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CONFIGS = ("paper_rodless", "paper_double_acting")
SAMPLES = 1000
TARGET_S = 600.0


def run() -> list[dict]:
    rows = []
    for name in CONFIGS:
        with tempfile.TemporaryDirectory(prefix="bench-robustness-") as tmp:
            load0 = f"{os.getloadavg()[0]:.1f}"
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "pneucascade", "robustness", str(REPO / "configs" / f"{name}.toml"),
                                   "--samples", str(SAMPLES), "--json", "--out", tmp], cwd=REPO, check=True,
                                  capture_output=True, text=True)
            wall = time.perf_counter() - t0
            load1 = f"{os.getloadavg()[0]:.1f}"
        s = json.loads(proc.stdout)
        rows.append({"name": f"{name}: robustness, {SAMPLES} samples", "value": round(wall, 1), "unit": "s",
                     "target": f"< {TARGET_S:g}", "ok": wall < TARGET_S,
                     "detail": f"one `pneucascade robustness --samples {SAMPLES}` process, {s['jobs']} workers on "
                               f"{os.cpu_count()} cores; sampling loop {s['wall_seconds']:.1f} s; one wall-clock "
                               f"measurement, ok follows it; load average {load0} -> {load1} (other jobs when above 0)"})
        rows.append({"name": f"{name}: robustness, share meeting the 1 deg goal", "value":
                     round(100 * s["fraction_meeting_goal"], 1), "unit": "%", "target": "", "ok": None,
                     "detail": f"median precision {s['precision_deg']['p50']:.3g} deg, 95th percentile "
                               f"{s['precision_deg']['p95']:.3g} deg, {s['failed_simulations']} failed simulations "
                               "(pulse scenario; cosim/robustness.py)"})
    return rows


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']}: {row['value']} {row['unit']} (target {row['target']}, ok={row['ok']}); {row['detail']}")
