"""Tune the sliding-mode and PID baselines for each shipped config (see cosim/tuning.py).

Usage: .venv/bin/python benchmarks/tune_baselines.py [CONFIG ...]
Prints the number of trials, the best chirp RMS error and the TOML table to paste into the config.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from pneucascade.config import load_config
from pneucascade.cosim.tuning import tune

REPO = Path(__file__).resolve().parent.parent


def main(argv: list[str]) -> int:
    paths = argv or [str(REPO / "configs" / "paper_rodless.toml"), str(REPO / "configs" / "paper_double_acting.toml")]
    for path in paths:
        cfg = load_config(path)
        for baseline in ("sliding-mode", "pid"):
            t0 = time.perf_counter()
            res = tune(cfg, baseline)
            n_ok = sum(tr.accepted for tr in res.trials)
            print(f"# {cfg.name} {baseline}: {len(res.trials)} trials ({n_ok} accepted), "
                  f"best chirp RMS {res.best_rms_deg:.4f} deg, {time.perf_counter() - t0:.1f} s")
            sec = "sliding_mode" if baseline == "sliding-mode" else "pid"
            print(f"[simulation.{sec}]")
            for k, v in res.best.items():
                print(f"{k} = {str(v).lower() if isinstance(v, bool) else repr(round(v, 6))}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
