"""The design space of ``pneucascade tune``: SPACE.toml, its checks, and candidates from the unit cube.

Format (docs/campaigns.md)::

    [space]
    "controller.gpc.lambda" = { low = 1e-9, high = 1e-6, scale = "log" }
    "controller.gpc.N2" = { low = 30, high = 80, integer = true }
    "controller.hinf.region[0].radius" = { low = 5.0, high = 40.0 }          # scale "linear"
    "controller.linearization" = { choices = ["paper_fit", "piecewise"] }

A key is a *design key*: a scalar (or array) value under ``controller.`` of the config, addressed
by its dotted TOML path, with ``[i]`` for an element of an array of tables (the LMI regions).
Each range end and each choice is checked against the config schema on its own (the other keys
at the config's values); a value outside the schema's bounds is refused, in one line naming the
key. Cross-key constraints (``Nu <= N2``) are left to the candidates: a candidate that breaks
one is recorded as invalid, with the schema's message, and the search goes on.

A candidate is a point ``u`` of the unit cube ``[0, 1)^d``; :meth:`Dim.value` maps each
coordinate to a value (linear, logarithmic, integer or a choice).
"""

from __future__ import annotations

import math
import re
import tomllib
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pneucascade import schema
from pneucascade.config import Config, config_to_dict
from pneucascade.errors import ConfigError

Scale = Literal["linear", "log", "integer", "choice"]
DESIGN_PREFIX = "controller."
_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


@dataclass(frozen=True)
class Dim:
    """One searched key: ``low``/``high`` (inclusive) for a range, ``choices`` otherwise."""

    key: str
    scale: Scale
    low: float = math.nan
    high: float = math.nan
    choices: tuple[Any, ...] = ()

    def value(self, u: float) -> Any:
        """The value at ``u`` in [0, 1)."""
        u = min(max(float(u), 0.0), math.nextafter(1.0, 0.0))
        if self.scale == "linear":
            return self.low + u * (self.high - self.low)
        if self.scale == "log":
            return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        if self.scale == "integer":
            return int(self.low) + min(int(u * (int(self.high) - int(self.low) + 1)), int(self.high) - int(self.low))
        return self.choices[min(int(u * len(self.choices)), len(self.choices) - 1)]


@dataclass(frozen=True)
class Space:
    """The searched keys, in file order."""

    source: str
    dims: tuple[Dim, ...]

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(d.key for d in self.dims)

    def values(self, u) -> dict[str, Any]:
        return {d.key: d.value(x) for d, x in zip(self.dims, u)}


def parse_key(key: str) -> list[str | int]:
    """``"controller.hinf.region[0].center"`` -> ``["controller", "hinf", "region", 0, "center"]``;
    ValueError on a malformed key."""
    out: list[str | int] = []
    for part in key.split("."):
        m = _PART.match(part)
        if not m:
            raise ValueError(part)
        out.append(m.group(1))
        out.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return out


def _lookup(table: dict, path: list[str | int]) -> Any:
    node: Any = table
    for p in path:
        if isinstance(p, int):
            if not isinstance(node, list) or p >= len(node):
                raise KeyError(p)
        elif not isinstance(node, dict) or p not in node:
            raise KeyError(p)
        node = node[p]
    return node


def with_values(table: dict, values: dict[str, Any]) -> dict:
    """A copy of the plain config ``table`` with each dotted key set to its value."""
    import copy

    table = copy.deepcopy(table)
    for key, value in values.items():
        path = parse_key(key)
        parent = _lookup(table, path[:-1])
        parent[path[-1]] = list(value) if isinstance(value, tuple) else value
    return table


def build_candidate(cfg: Config, values: dict[str, Any], source: str = "candidate") -> Config:
    """``cfg`` with the design ``values`` set, validated again (raises ConfigError)."""
    return schema.build(Config, with_values(config_to_dict(cfg), values), source)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def load_space(path: str | Path, cfg: Config) -> Space:
    """Read and check SPACE.toml against ``cfg``; raises ConfigError (one line) on any mistake."""
    source = str(path)
    try:
        table = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(source, "(file)", "no such space file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(source, "(file)", f"cannot be read ({err.__class__.__name__})") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(source, "(syntax)", f"not valid TOML: {err}") from None
    extra = sorted(set(table) - {"space"})
    if extra:
        raise ConfigError(source, extra[0], "unknown table (SPACE.toml holds only [space])")
    space = table.get("space")
    if not isinstance(space, dict) or not space:
        raise ConfigError(source, "space", "missing or empty: give [space] with at least one design key")
    plain = config_to_dict(cfg)
    dims = [_dim(source, key, spec, cfg, plain) for key, spec in space.items()]
    return Space(source=source, dims=tuple(dims))


def _dim(source: str, key: str, spec: Any, cfg: Config, plain: dict) -> Dim:
    if not key.startswith(DESIGN_PREFIX):
        raise ConfigError(source, key, "is not a design key (design keys are under controller., e.g. "
                          "\"controller.gpc.lambda\"; the plant and the simulation are not searched)")
    try:
        current = _lookup(plain, parse_key(key))
    except (ValueError, KeyError):
        raise ConfigError(source, key, "is not a key of the config (a dotted path under controller., "
                          "with [i] for a region, e.g. \"controller.hinf.region[0].radius\")") from None
    if isinstance(current, dict) or (isinstance(current, list) and current and isinstance(current[0], dict)):
        raise ConfigError(source, key, "is a table, not a value: name one of its keys")
    if not isinstance(spec, dict):
        raise ConfigError(source, key, "must be a table: { low = A, high = B, scale = \"log\" | \"linear\" }, "
                          "{ low = A, high = B, integer = true } or { choices = [...] }")
    if "choices" in spec:
        extra = sorted(set(spec) - {"choices"})
        if extra:
            raise ConfigError(source, f"{key}.{extra[0]}", "not allowed beside choices")
        choices = spec["choices"]
        if not isinstance(choices, list) or not choices:
            raise ConfigError(source, f"{key}.choices", "must be a non-empty array")
        for c in choices:
            _check_value(source, key, c, cfg, f"choice {c!r}")
        return Dim(key=key, scale="choice", choices=tuple(tuple(c) if isinstance(c, list) else c for c in choices))
    allowed = {"low", "high", "scale", "integer"}
    extra = sorted(set(spec) - allowed)
    if extra:
        raise ConfigError(source, f"{key}.{extra[0]}", "unknown field (allowed: low, high, scale, integer, choices)")
    for end in ("low", "high"):
        if end not in spec:
            raise ConfigError(source, f"{key}.{end}", "missing (a range needs low and high)")
        if not _is_number(spec[end]) or not math.isfinite(spec[end]):
            raise ConfigError(source, f"{key}.{end}", f"must be a finite number (got {spec[end]!r})")
    low, high = spec["low"], spec["high"]
    integer = spec.get("integer", False)
    scale = spec.get("scale", "linear")
    if not isinstance(integer, bool):
        raise ConfigError(source, f"{key}.integer", "must be true or false")
    if scale not in ("linear", "log"):
        raise ConfigError(source, f"{key}.scale", f"must be \"linear\" or \"log\" (got {scale!r})")
    # an optional key at None (e.g. controller.hinf.gamma_max): the schema check below decides
    if current is not None and not _is_number(current):
        raise ConfigError(source, key, f"takes {type(current).__name__} values: give {{ choices = [...] }}")
    if isinstance(current, int) and not integer:
        raise ConfigError(source, key, "is an integer key: give integer = true (or choices)")
    if integer:
        if current is not None and not isinstance(current, int):
            raise ConfigError(source, f"{key}.integer", "integer = true needs an integer key (this one is a number)")
        if "scale" in spec:
            raise ConfigError(source, f"{key}.scale", "not allowed with integer = true")
        if not (isinstance(low, int) and isinstance(high, int)):
            raise ConfigError(source, key, "an integer range needs integer low and high")
    if not low < high:
        raise ConfigError(source, key, f"empty range: low = {low!r} must be < high = {high!r}")
    if scale == "log" and low <= 0:
        raise ConfigError(source, f"{key}.low", f"must be > 0 on a log scale (got {low!r})")
    for end, v in (("low", low), ("high", high)):
        _check_value(source, key, int(v) if integer else float(v), cfg, f"{end} = {v!r}")
    return Dim(key=key, scale="integer" if integer else scale, low=float(low), high=float(high))


def _leaf(path: list[str | int]):
    """(type, field metadata) of the config field at ``path`` (a ``parse_key`` result)."""
    import dataclasses
    import typing

    tp: Any = Config
    meta: Any = {}
    for part in path:
        if isinstance(part, int):
            tp = typing.get_args(tp)[0]           # tuple[X, ...] -> X
            continue
        if typing.get_origin(tp) in (types.UnionType, typing.Union):
            tp = [a for a in typing.get_args(tp) if a is not type(None)][0]
        hints = typing.get_type_hints(tp)
        field = next(f for f in dataclasses.fields(tp) if (f.metadata.get("key") or f.name) == part)
        tp, meta = hints[field.name], field.metadata
    return tp, meta


def _check_value(source: str, key: str, value: Any, cfg: Config, what: str) -> None:
    """Refuse ``value`` for ``key`` when the schema's field check (type and bounds) rejects it;
    cross-key constraints (``validate()``) are left to the candidates."""
    tp, meta = _leaf(parse_key(key))
    try:
        v = schema._convert(tp, list(value) if isinstance(value, tuple) else value, source, key)
    except ConfigError as err:
        raise ConfigError(source, key, f"{what} is outside the config schema: {err.message}") from None
    check = meta.get("check")
    msg = check(v) if check is not None and v is not None else None
    if msg:
        raise ConfigError(source, key, f"{what} is outside the config schema: {msg}")
