"""``pneucascade identify CONFIG LOG.csv [LOG.csv ...] --out NEW.toml [--json] [--plot DIR]``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from pneucascade.errors import ConfigError
from .common import check_out_folder, config_from_args, print_json

MARK = "identified from"


def run(args: Any) -> int:
    cfg = config_from_args(args)
    out = Path(args.out)
    if out.is_dir() or not out.parent.is_dir() or out.suffix.lower() != ".toml":
        raise ConfigError("--out", args.out, "must be a .toml file name in an existing folder")
    if out.exists() and out.resolve() == Path(args.config).resolve():
        raise ConfigError("--out", args.out, "must not be CONFIG itself: NEW.toml is a new file")
    if out.exists() and MARK not in out.read_text(encoding="utf-8", errors="replace"):
        raise ConfigError("--out", args.out, "exists and is not a config pneucascade identify wrote; give a new name")
    if args.plot:
        check_out_folder("--plot", args.plot)
    from pneucascade.identify.estimate import identify
    from pneucascade.identify.logs import read_log
    from pneucascade.identify.writer import new_config_text, replacements, write_atomic

    logs = [read_log(p, cfg) for p in args.logs]          # every log is checked before any work
    ident = identify(cfg, logs)
    text = new_config_text(Path(args.config).read_text(encoding="utf-8"), replacements(cfg, ident))
    import tomllib

    from pneucascade import schema
    from pneucascade.config import Config

    try:                                                     # NEW.toml must load, before it is written
        schema.build(Config, tomllib.loads(text), str(out))
    except ConfigError as err:
        raise ConfigError(str(out), err.key, f"the identified value is not allowed: {err.message}") from None
    written = write_atomic(out, text)
    plots = []
    if args.plot:
        from pneucascade.identify.plots import plot_identification

        plots = plot_identification(cfg, logs, ident, args.plot)
    if args.json:
        print_json(to_json(ident, written, plots))
    else:
        print(f"{cfg.name}: identified from {len(logs)} log(s), written to {written}")
        for e in ident.estimates:
            if e.determined:
                print(f"  {e.key:<40} {e.value:.6g} {e.unit} (std {e.std:.3g})")
            else:
                print(f"  {e.key:<40} kept {e.value:.6g} {e.unit}: {e.note}")
        v = ident.validation
        if "rms_position" in v:
            deg = f" = {v['rms_position_deg']:.3f} deg" if "rms_position_deg" in v else ""
            print(f"  validation: free run on {Path(v['log']).name} rows {v['rows'][0]}-{v['rows'][1]}: "
                  f"RMS position {v['rms_position']:.4g}{deg}")
        for p in plots:
            print(f"  plot {p}")
    return 0


def to_json(ident, written: Path, plots: list) -> dict:
    est = {e.key: {"value": e.value, "std": None if not math.isfinite(e.std) else e.std, "unit": e.unit,
                   "determined": e.determined, "sources": list(e.sources), **({"note": e.note} if e.note else {})}
           for e in ident.estimates}
    return {"estimates": est, "fit": ident.fit, "validation": ident.validation, "out": str(written),
            "plots": [str(p) for p in plots]}
