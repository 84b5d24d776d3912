"""The tuning ladder: from the paper's own tuning to the shipped default, one change at a time.

Usage: .venv/bin/python benchmarks/tuning_ladder.py [CONFIG]   (default configs/paper_rodless.toml)

Each rung adds one change to the previous one and co-simulates the issue-6 goal scenarios with
the generated C (cosim.run.simulate). The last rung is the shipped config itself. The table is
what docs/cosim.md ("Tuning") quotes; it is a study, not a benchmark, so `make bench` skips it.
"""

from __future__ import annotations

import sys
from pathlib import Path

from pneucascade.config import load_config
from pneucascade.cosim.run import simulate

REPO = Path(__file__).resolve().parent.parent

# The paper's tuning on today's testbed: both loops at 200 Hz, lambda = 5e-6, no feedforward.
PAPER = ("controller.inner_sample_time_s=0.005", "controller.gpc.lambda=5e-6", "controller.friction_feedforward_N=0")
RUNGS = (
    ("paper tuning (200 Hz, lambda 5e-6)", PAPER),
    ("+ inner loop at 1 kHz", ("controller.inner_sample_time_s=0.001", *PAPER[1:])),
    ("+ lambda 1e-8", ("controller.inner_sample_time_s=0.001", "controller.gpc.lambda=1e-8", PAPER[2])),
    ("+ friction feedforward (shipped)", ()),
)
SCENARIOS = ("pulse", "load-step", "chirp", "unmodeled-mass")


def _f(v: float | None, fmt: str = ".3f") -> str:
    return "-" if v is None else ("never" if v == float("inf") else format(v, fmt))


def main(argv: list[str]) -> int:
    path = argv[0] if argv else str(REPO / "configs" / "paper_rodless.toml")
    smc = {sc: simulate(load_config(path), sc, "sliding-mode").metrics.rms_error_deg for sc in ("chirp", "unmodeled-mass")}
    print(f"# {path}; sliding-mode RMS: chirp {smc['chirp']:.3f} deg, unmodeled-mass {smc['unmodeled-mass']:.3f} deg")
    print("| rung | pulse rise [s] | pulse settling [s] | pulse sse [deg] | load-step sse [deg] "
          "| chirp RMS / SMC | unmodeled RMS / SMC | pulse saturation |")
    print("|---|---|---|---|---|---|---|---|")
    for name, overrides in RUNGS:
        cfg = load_config(path, list(overrides))
        m = {sc: simulate(cfg, sc, "cascade").metrics for sc in SCENARIOS}
        p = m["pulse"]
        print(f"| {name} | {_f(p.rise_time_s)} | {_f(p.settling_time_s)} | {_f(p.steady_state_error_deg)} "
              f"| {_f(m['load-step'].steady_state_error_deg)} "
              f"| {m['chirp'].rms_error_deg / smc['chirp']:.2f} | {m['unmodeled-mass'].rms_error_deg / smc['unmodeled-mass']:.2f} "
              f"| {p.saturation_fraction:.1%} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
