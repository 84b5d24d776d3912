"""``pneucascade tune CONFIG --space SPACE.toml [--samples N] [--budget K] [--seed S] [--jobs J | --scheduler ADDRESS] --out DIR``.

A seeded search of controller designs (cosim/tune.py) over the design keys of SPACE.toml
(cosim/space.py), each candidate scored on the goal matrix (cosim/goals.py) on the nominal plant
and on N perturbed testbeds. Every mistake in the arguments or in SPACE.toml is refused, in one
line, before any work. A progress bar goes to stderr.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pneucascade.errors import ConfigError
from .common import check_out_folder, config_from_args, print_json
from .robustness import ProgressBar, check_engine_args

MAX_SAMPLES = 10_000
MAX_BUDGET = 100_000


def run(args: Any) -> int:
    if not 0 <= args.samples <= MAX_SAMPLES:
        raise ConfigError("--samples", str(args.samples), f"must be an integer in [0, {MAX_SAMPLES}]")
    if not 1 <= args.budget <= MAX_BUDGET:
        raise ConfigError("--budget", str(args.budget), f"must be an integer in [1, {MAX_BUDGET}]")
    if args.seed < 0:
        raise ConfigError("--seed", str(args.seed), "must be >= 0")
    check_engine_args(args)
    out = check_out_folder("--out", args.out)
    cfg = config_from_args(args)
    from pneucascade.cosim.space import load_space
    from pneucascade.cosim.tune import run_tune

    space = load_space(args.space, cfg)
    res = run_tune(cfg, space, Path(out), samples=args.samples, budget=args.budget, seed=args.seed,
                   scheduler=args.scheduler, jobs=args.jobs or 0, progress=ProgressBar(f"tune {cfg.name}"))
    files = [str(Path(out) / f) for f in ("results.csv", "pareto.csv", "best.toml")]
    best = res.best
    summary = {"config": cfg.name, "candidates": res.candidates, "resumed": res.resumed, "ok": res.ok,
               "failed": res.candidates - res.ok, "meeting_every_goal": res.meeting_all, "pareto": res.pareto,
               "best": None if best is None else {"candidate": int(best["candidate"]), "key": best["key"],
                                                   "values": {k: best[k] for k in space.keys},
                                                   "misses": [m for m in best["misses"].split(";") if m]},
               "files": files}
    if args.json:
        print_json(summary)
        return 0
    print(f"{cfg.name}: {res.candidates} candidates ({res.resumed} from a previous run), {res.ok} designed and "
          f"simulated, {res.candidates - res.ok} failed; {res.meeting_all} meet every goal; Pareto set {res.pareto}")
    if best is not None:
        vals = ", ".join(f"{k} = {best[k]}" for k in space.keys)
        misses = summary["best"]["misses"]
        print(f"  best: candidate {best['candidate']} ({vals}); "
              + ("meets every goal" if not misses else f"misses {', '.join(misses)}"))
    for f in files:
        print(f"  wrote {f}")
    return 0
