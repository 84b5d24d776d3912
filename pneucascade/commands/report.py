"""``pneucascade report [CONFIG ...] --out DIR``: every scenario, every controller, one HTML page."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..config import SHIPPED_CONFIGS, configs_dir, load_config
from ..errors import ConfigError


def run(args: Any) -> int:
    paths = args.configs or [str(configs_dir() / f"{n}.toml") for n in SHIPPED_CONFIGS[:2]]
    cfgs = [load_config(p, args.overrides) for p in paths]
    from ..cosim.report import write_report

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", args.out, "is a file; give a folder for index.html and its plots")
    if not out.parent.is_dir():
        raise ConfigError("--out", args.out, "must be inside an existing folder")
    if args.robustness_samples < 0:
        raise ConfigError("--robustness-samples", str(args.robustness_samples), "must be >= 0 (0: no robustness study)")
    index = write_report(cfgs, Path(args.out), robustness_samples=args.robustness_samples)
    print(f"report: {index}")
    return 0
