"""The jinja2 environment that renders every generated C file, and its one number filter.

Templates live in ``codegen/templates/``, one per output file. The environment uses
``StrictUndefined`` (a missing value is an error, never an empty string) and keeps the
template's own line structure (``trim_blocks``, ``lstrip_blocks``, ``keep_trailing_newline``).
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import jinja2
import numpy as np

TEMPLATES = Path(__file__).resolve().parent / "templates"
PIL = Path(__file__).resolve().parent / "pil"   # M4 start-up, linker script, semihosting (PIL, qemu)

Precision = Literal["float", "double"]


def c_number(value: float, precision: Precision) -> str:
    """A C floating literal that round-trips ``value`` in ``precision``.

    ``%.9g`` with an ``f`` suffix for float, printed from the value already rounded to IEEE
    single (9 significant digits round-trip it, so the compiler gets the nearest float to
    ``value``, not a double rounding of it); ``%.17g`` for double. Always has a decimal point or
    exponent, so C reads it as floating.

    Raises
    ------
    ValueError
        For NaN or Inf (or a value beyond the float range in float): no table may hold one.
    """
    v = float(value)
    if precision == "float" and math.isfinite(v):
        v = float(np.float32(v)) if abs(v) <= float(np.finfo(np.float32).max) else math.inf
    if not math.isfinite(v):
        raise ValueError(f"non-finite coefficient {v!r} cannot be written to C")
    text = f"{v:.9g}" if precision == "float" else f"{v:.17g}"
    if not any(ch in text for ch in ".eE"):
        text += ".0"
    return text + ("f" if precision == "float" else "")


def c_bits(value: float, precision: Precision, width: int) -> str:
    """The IEEE bit pattern, in hex digits (``0x...``, no suffix), of the literal ``c_number(value,
    precision)`` converted to the ``width``-bit type (32: float, 64: double), as the compiler
    converts ``(NAME_real_t)(literal)``: for the integer classification of the input checks."""
    v = float(c_number(value, precision).rstrip("f"))
    if precision == "float":
        v = float(np.float32(v))   # the literal is a float constant: (double)(LITf) widens its float value
    if width == 32:
        return f"0x{int(np.array(v, dtype=np.float32).view(np.uint32)):08X}"
    return f"0x{int(np.array(v, dtype=np.float64).view(np.uint64)):016X}"


@lru_cache(maxsize=8)
def environment(precision: Precision, template_dir: Path = TEMPLATES) -> jinja2.Environment:
    """The template environment for one precision; filter ``c`` formats a number. ``template_dir``
    is codegen/templates/ for the shipped templates (the test harnesses pass their own folder)."""
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(template_dir)),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )
    env.filters["c"] = lambda v: c_number(v, precision)
    env.filters["bits"] = lambda v, width: c_bits(v, precision, width)
    return env


def render(template: str, number_precision: Precision, *, template_dir: Path = TEMPLATES, **context: Any) -> str:
    """Render ``<template_dir>/<template>`` (default codegen/templates/) with ``context``."""
    return environment(number_precision, template_dir).get_template(template).render(**context)
