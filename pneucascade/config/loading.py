"""Loading a config: read the TOML file, apply ``--set`` overrides, validate against the tables
(:func:`pneucascade.schema.build`), blame an error on the override that caused it; the resolved
config as plain data and its hash; where the shipped configs live.
"""

from __future__ import annotations

import copy
import hashlib
import json
import tomllib
from pathlib import Path
from typing import Any

from pneucascade import schema
from pneucascade.errors import ConfigError

from .root import Config



def _parse_override(text: str) -> tuple[list[str], Any]:
    if "=" not in text:
        raise ConfigError("--set", text, "must be dotted.key=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    path = key.split(".")
    if not key or any(not p for p in path):
        raise ConfigError("--set", key or text, "must be dotted.key=value")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word is a string: --set cylinder.type=rodless
    return path, value


def apply_overrides(table: dict, overrides: list[str], source: str) -> dict:
    """Return a copy of the raw TOML ``table`` with ``dotted.key=value`` overrides applied."""
    table = copy.deepcopy(table)
    for text in overrides:
        path, value = _parse_override(text)
        node = table
        for i, part in enumerate(path[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise ConfigError(f"--set {text}", ".".join(path[: i + 1]), "is not a table; cannot set a key below it")
            node = child
        node[path[-1]] = value
    return table


def load_config(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Config:
    """Read, override and validate a config file.

    Raises
    ------
    ConfigError
        With a one-line message naming the file, the key and what is allowed.
    """
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(source, "(file)", "no such config file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(source, "(file)", f"cannot be read ({err.__class__.__name__})") from None
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(source, "(syntax)", f"not valid TOML: {err}") from None
    table = apply_overrides(table, list(overrides), source)
    try:
        return schema.build(Config, table, source)
    except ConfigError as err:
        raise _blame_override(err, list(overrides)) from None


def _blame_override(err: ConfigError, overrides: list[str]) -> ConfigError:
    """``err`` with its source changed to the ``--set`` that caused it.

    An error at the key an override set (or below it) names ``--set KEY=VALUE``; an error at a
    sibling key of an override (a cross-field check such as min < neutral < max) names the file
    "with --set KEY=VALUE". Other errors keep the file as their source. The last override of a
    key wins, as when applying them.
    """
    for text in reversed(overrides):
        key = ".".join(_parse_override(text)[0])
        if err.key == key or err.key.startswith((key + ".", key + "[")):
            return ConfigError(f"--set {text}", err.key, err.message)
    for text in reversed(overrides):
        path = _parse_override(text)[0]
        if err.key.rsplit(".", 1)[0] == ".".join(path[:-1]) and len(path) > 1:
            return ConfigError(f"{err.source} with --set {text}", err.key, err.message)
    return err


def config_to_dict(cfg: Config) -> dict:
    """The resolved config as plain data, keyed by TOML names."""
    return schema.to_plain(cfg)


def config_hash(cfg: Config) -> str:
    """SHA-256 of the canonical JSON of the resolved config (stamped into generated code)."""
    d = config_to_dict(cfg)
    # --- issue 13 (identification): begin. An unset optional [plant] key (None) is not hashed, so
    # adding one (plant.blocked_position_m) leaves every existing config's hash as it was.
    d["plant"] = {k: v for k, v in d["plant"].items() if v is not None}
    # --- issue 13 (identification): end
    blob = json.dumps(d, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def design_config(cfg: Config) -> dict:
    """The part of the resolved config the controller design depends on (all but [plant], [simulation])."""
    d = config_to_dict(cfg)
    d.pop("plant", None)
    d.pop("simulation", None)
    return d


SHIPPED_CONFIGS = ("paper_rodless", "paper_double_acting", "paper_published")


def repo_root() -> Path:
    """The repository checkout: next to the package in an editable install, else the cwd."""
    here = Path(__file__).resolve().parents[2]  # pneucascade/config/loading.py
    return here if (here / "configs").is_dir() else Path.cwd()


def configs_dir() -> Path:
    """The folder of shipped configs (the repository's configs/)."""
    return repo_root() / "configs"
