"""Helpers shared by the sub-commands."""

from __future__ import annotations

import json
import sys
from typing import Any

from pathlib import Path

from pneucascade.config import Config, load_config
from pneucascade.errors import ConfigError
from pneucascade.jsonsafe import json_safe


def config_from_args(args: Any) -> Config:
    """Load ``args.config`` with ``args.overrides`` applied (raises ConfigError)."""
    return load_config(args.config, args.overrides)


def print_json(obj: Any) -> None:
    """Print one JSON object on stdout."""
    json.dump(json_safe(obj), sys.stdout, indent=2, sort_keys=False, allow_nan=False)
    sys.stdout.write("\n")


def check_out_folder(option: str, path: str | Path) -> Path:
    """Check, before any work, that ``path`` can become a folder: it is one already, or its
    nearest existing ancestor is a folder (missing parents are created when writing).
    Raises ConfigError naming ``option``."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ConfigError(option, str(path), "is an existing file; give a folder")
    anc = out.absolute()
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise ConfigError(option, str(path), f"cannot be created: {anc} is a file")
    return out
