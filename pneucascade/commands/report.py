"""``pneucascade report [CONFIG ...] --out DIR``: every scenario, every controller, one HTML page.

DIR is the folder that receives index.html and its PNGs; it and any missing parents are created.
Only those files are written: nothing else in DIR is touched.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..config import SHIPPED_CONFIGS, configs_dir, load_config
from ..errors import ConfigError
from .common import check_out_folder


def run(args: Any) -> int:
    paths = args.configs or [str(configs_dir() / f"{n}.toml") for n in SHIPPED_CONFIGS[:2]]
    cfgs = [load_config(p, args.overrides) for p in paths]
    from ..cosim.report import write_report

    out = check_out_folder("--out", args.out)
    if args.robustness_samples < 0:
        raise ConfigError("--robustness-samples", str(args.robustness_samples), "must be >= 0 (0: no robustness study)")
    try:  # missing parents are created, as mkdir -p would
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError("--out", args.out, f"cannot be created ({err.strerror or err})") from None
    index = write_report(cfgs, Path(args.out), robustness_samples=args.robustness_samples)
    print(f"report: {index}")
    return 0
