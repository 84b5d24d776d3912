"""Helpers shared by the sub-commands."""

from __future__ import annotations

import json
import math
import sys
from typing import Any

from ..config import Config, load_config


def config_from_args(args: Any) -> Config:
    """Load ``args.config`` with ``args.overrides`` applied (raises ConfigError)."""
    return load_config(args.config, args.overrides)


def _clean(obj: Any) -> Any:
    """Make numpy values JSON-safe; non-finite floats become None."""
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def print_json(obj: Any) -> None:
    """Print one JSON object on stdout."""
    json.dump(_clean(obj), sys.stdout, indent=2, sort_keys=False, allow_nan=False)
    sys.stdout.write("\n")
