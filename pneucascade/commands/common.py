"""Helpers shared by the sub-commands."""

from __future__ import annotations

import json
import sys
from typing import Any

from ..config import Config, load_config
from ..jsonsafe import json_safe


def config_from_args(args: Any) -> Config:
    """Load ``args.config`` with ``args.overrides`` applied (raises ConfigError)."""
    return load_config(args.config, args.overrides)


def print_json(obj: Any) -> None:
    """Print one JSON object on stdout."""
    json.dump(json_safe(obj), sys.stdout, indent=2, sort_keys=False, allow_nan=False)
    sys.stdout.write("\n")
