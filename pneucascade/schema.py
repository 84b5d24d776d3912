"""Declarative validation of nested frozen dataclasses from TOML tables.

A config section is a frozen dataclass. Each field carries its check in its metadata, built
with the helpers below (:func:`positive`, :func:`between`, ...). :func:`build` walks the
dataclass tree, rejects unknown and missing keys and wrong types, runs every field check and
then the section's own cross-field ``validate()`` method, and returns the typed object.

Supported field types: ``float`` (TOML integers are accepted), ``int``, ``bool``, ``str``,
``Literal[...]`` of strings, ``tuple[float, ...]``, a nested dataclass, ``tuple[Dataclass, ...]``
(an array of tables) and ``X | None`` for an optional value (which must then have a default).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable
from typing import Any, Literal, get_args, get_origin

from .errors import ConfigError

Check = Callable[[Any], str | None]


def spec(unit: str = "", check: Check | None = None, key: str | None = None, doc: str = "") -> dict:
    """Field metadata: its SI unit, an optional value check and an optional TOML key alias."""
    return {"unit": unit, "check": check, "key": key, "doc": doc}


def _fmt(x: Any) -> str:
    return repr(x) if isinstance(x, str) else f"{x:g}" if isinstance(x, float) else str(x)


def positive(unit: str = "", **kw: Any) -> dict:
    """A finite value > 0."""
    return spec(unit, lambda v: None if v > 0 else f"must be > 0 {unit}".rstrip(), **kw)


def nonnegative(unit: str = "", **kw: Any) -> dict:
    """A finite value >= 0."""
    return spec(unit, lambda v: None if v >= 0 else f"must be >= 0 {unit}".rstrip(), **kw)


def between(lo: float, hi: float, unit: str = "", *, lo_open: bool = False, hi_open: bool = False,
            **kw: Any) -> dict:
    """A value in the interval [lo, hi]; either end may be open."""
    lb, rb = ("(" if lo_open else "["), (")" if hi_open else "]")

    def check(v: float) -> str | None:
        ok_lo = v > lo if lo_open else v >= lo
        ok_hi = v < hi if hi_open else v <= hi
        return None if ok_lo and ok_hi else f"must be in {lb}{_fmt(lo)}, {_fmt(hi)}{rb} {unit}".rstrip()

    return spec(unit, check, **kw)


def at_least(lo: float, unit: str = "", **kw: Any) -> dict:
    """A value >= lo."""
    return spec(unit, lambda v: None if v >= lo else f"must be >= {_fmt(lo)} {unit}".rstrip(), **kw)


def _key_of(f: dataclasses.Field) -> str:
    return f.metadata.get("key") or f.name


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if dataclasses.is_dataclass(tp):
        return "a table"
    if origin is tuple:
        inner = get_args(tp)[0]
        return "an array of tables" if dataclasses.is_dataclass(inner) else "an array of numbers"
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(tp, str(tp))


def _convert(tp: Any, value: Any, source: str, key: str) -> Any:
    """Check ``value`` against type ``tp`` and convert it (int -> float, list -> tuple)."""
    origin = get_origin(tp)
    if origin in (types.UnionType, typing.Union):
        inner = [a for a in get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(inner[0], value, source, key)
    wrong = ConfigError(source, key, f"must be {_type_name(tp)} (got {_fmt(value)})"
                        if not isinstance(value, (dict, list)) else f"must be {_type_name(tp)}")
    if origin is Literal:
        if not isinstance(value, str) or value not in get_args(tp):
            raise ConfigError(source, key, f"must be {_type_name(tp)} (got {_fmt(value)})")
        return value
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise wrong
        return build(tp, value, source, key)
    if origin is tuple:
        inner = get_args(tp)[0]
        if not isinstance(value, list):
            raise wrong
        return tuple(_convert(inner, v, source, f"{key}[{i}]") for i, v in enumerate(value))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise wrong
        if not math.isfinite(value):
            raise ConfigError(source, key, f"must be a finite number (got {_fmt(value)})")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong
        return value
    if tp is bool or tp is str:
        if not isinstance(value, tp):
            raise wrong
        return value
    raise TypeError(f"unsupported config field type {tp!r} at {key}")  # programming error


def build(cls: type, table: dict, source: str, prefix: str = "") -> Any:
    """Validate the TOML ``table`` against dataclass ``cls`` and return an instance."""
    hints = typing.get_type_hints(cls)
    fields = {_key_of(f): f for f in dataclasses.fields(cls)}
    dotted = (lambda k: f"{prefix}.{k}" if prefix else k)
    for k in table:
        if k not in fields:
            allowed = ", ".join(sorted(fields))
            raise ConfigError(source, dotted(k), f"unknown key (allowed here: {allowed})")
    kwargs = {}
    for k, f in fields.items():
        if k not in table:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(source, dotted(k), f"missing key ({_type_name(hints[f.name])} required)")
            continue
        value = _convert(hints[f.name], table[k], source, dotted(k))
        check = f.metadata.get("check")
        if check is not None and value is not None:
            msg = check(value)
            if msg:
                raise ConfigError(source, dotted(k), f"{msg} (got {_fmt(value)})")
        kwargs[f.name] = value
    obj = cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if validate is not None:
        problem = validate()
        if problem:
            k, msg = problem
            raise ConfigError(source, dotted(k), msg)
    return obj


def to_plain(obj: Any) -> Any:
    """A dataclass tree as plain dicts/lists keyed by TOML names (for JSON and hashing)."""
    if dataclasses.is_dataclass(obj):
        return {_key_of(f): to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple):
        return [to_plain(v) for v in obj]
    return obj
