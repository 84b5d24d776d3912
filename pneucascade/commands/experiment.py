"""``pneucascade experiment CONFIG --kind valve|motion|closed-loop --out PLAN.csv [--duration-s T]``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from pneucascade.errors import ConfigError
from .common import config_from_args


def run(args: Any) -> int:
    from pneucascade.identify.experiments import KINDS, plan_text
    from pneucascade.identify.writer import write_atomic

    if args.kind not in KINDS:
        raise ConfigError("--kind", args.kind, f"must be one of {', '.join(KINDS)}")
    out = Path(args.out)
    if out.is_dir() or not out.parent.is_dir():
        raise ConfigError("--out", args.out, "must be a CSV file name in an existing folder")
    if out.exists():
        head = out.read_text(encoding="utf-8", errors="replace").splitlines()[:1]
        if head != ["# format: pneucascade-plan 1"]:
            raise ConfigError("--out", args.out, "exists and is not a plan pneucascade wrote; give a new name")
    duration = None
    if args.duration_s is not None:
        try:
            duration = float(args.duration_s)
        except ValueError:
            duration = math.nan
        if not (math.isfinite(duration) and 1.0 <= duration <= 600.0):
            raise ConfigError("--duration-s", args.duration_s, "must be a number of seconds in [1, 600]")
        if args.kind == "valve":
            raise ConfigError("--duration-s", args.duration_s, "applies to --kind motion and closed-loop only")
    cfg = config_from_args(args)
    write_atomic(out, plan_text(cfg, args.kind, duration))
    print(f"{cfg.name}: {args.kind} plan written to {out}")
    return 0
