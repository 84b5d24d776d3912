"""``pneucascade report [CONFIG ...] --out DIR``: every scenario, every controller, one HTML page.

DIR is the folder that receives index.html and its PNGs (NAME_*.png); it and any missing parents
are created. Only those files are written: nothing else in DIR is touched, and an index.html that
is not a previous pneucascade report is refused (exit 2) rather than overwritten.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pneucascade.config import SHIPPED_CONFIGS, configs_dir, load_config
from pneucascade.errors import ConfigError
from .common import check_out_folder


def _is_a_report(index: Path) -> bool:
    from pneucascade.cosim.report import GENERATOR_META

    try:
        return index.is_file() and GENERATOR_META in index.read_text(encoding="utf-8", errors="replace")[:2000]
    except OSError:
        return False


def run(args: Any) -> int:
    paths = args.configs or [str(configs_dir() / f"{n}.toml") for n in SHIPPED_CONFIGS[:2]]
    cfgs = [load_config(p, args.overrides) for p in paths]
    from pneucascade.cosim.report import write_report

    out = check_out_folder("--out", args.out)
    index = out / "index.html"
    if index.exists() and not _is_a_report(index):
        raise ConfigError("--out", args.out, "holds an index.html that is not a pneucascade report; give another "
                          "folder (nothing was written)")
    if args.robustness_samples < 0:
        raise ConfigError("--robustness-samples", str(args.robustness_samples), "must be >= 0 (0: no robustness study)")
    try:  # missing parents are created, as mkdir -p would
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError("--out", args.out, f"cannot be created ({err.strerror or err})") from None
    index = write_report(cfgs, out, robustness_samples=args.robustness_samples)
    print(f"report: {index}")
    return 0
