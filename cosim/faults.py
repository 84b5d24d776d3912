"""Faults injected into the closed loop (issue 16): what ``simulate … --fault SPEC`` does.

A fault acts on the testbed and the sensor models only, never on the controller's design.
``SPEC`` is ``KIND@START_S[+DURATION_S][:VALUE]``, for example ``p1-dropout@1.2+0.05`` (p1 reads
NaN from 1.2 s for 50 ms). Times in seconds from the start of the run; the window is the samples
``k`` with ``START <= k Ts < START + DURATION``. Kinds:

* ``p1-dropout``, ``p2-dropout``: the pressure reading is NaN;
* ``p1-stuck``, ``p2-stuck``: the reading stays at its last value before the window;
* ``encoder-dropout``: the position reading is NaN;
* ``encoder-glitch``: one sample (the first of the window; no duration) reads VALUE [load unit]
  off the true count, VALUE required and non-zero;
* ``encoder-stuck``: the position reading stays at its last value before the window;
* ``supply-drop``: the supply pressure is VALUE [Pa absolute] over the window, then returns;
  VALUE required, above atmospheric and at most the configured supply;
* ``dac-hold``: the valve keeps the voltage it had before the window (the commands are lost);
* ``reset``: at START the firmware calls ``NAME_reset(measured position)`` before the step, as
  after a watchdog reset (no duration, no value).

A bad spec is one line naming it, exit 2 (:class:`FaultSpecError`): an unknown kind, a negative
or zero duration, a start at or beyond the end of the scenario, a missing or out-of-range value.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from pneucascade.errors import UserError

KINDS = ("p1-dropout", "p2-dropout", "p1-stuck", "p2-stuck", "encoder-dropout", "encoder-glitch",
         "encoder-stuck", "supply-drop", "dac-hold", "reset")
_INSTANT = ("encoder-glitch", "reset")          # one sample: no duration
_NEEDS_VALUE = ("encoder-glitch", "supply-drop")
_SPEC = re.compile(r"^(?P<kind>[a-z0-9-]+)@(?P<start>[^+:]+)(?:\+(?P<dur>[^:]+))?(?::(?P<value>.+))?$")

# sensor modes of FaultSchedule
NORMAL, NAN, STUCK, OFFSET = 0, 1, 2, 3


class FaultSpecError(UserError):
    """A ``--fault`` spec that cannot be run; the message names it and what is allowed."""


@dataclass(frozen=True)
class Fault:
    """One fault: ``kind`` (one of :data:`KINDS`), ``start_s`` [s], ``duration_s`` [s] (one sample
    for the instant kinds), ``value`` (rad or m for ``encoder-glitch``, Pa absolute for
    ``supply-drop``, else None), and the ``spec`` text it came from."""

    kind: str
    start_s: float
    duration_s: float
    value: float | None
    spec: str


def _number(spec: str, text: str | None, what: str) -> float:
    try:
        v = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise FaultSpecError(f"--fault {spec}: {what} must be a number (got {text!r})") from None
    if not math.isfinite(v):
        raise FaultSpecError(f"--fault {spec}: {what} must be finite (got {text})")
    return v


def parse_fault(spec: str, duration_s: float, ts: float, p_atm: float, p_supply: float) -> Fault:
    """``spec`` as a :class:`Fault` for a run of ``duration_s`` [s] sampled every ``ts`` [s];
    ``p_atm``, ``p_supply`` [Pa abs] bound a supply drop. Raises :class:`FaultSpecError`."""
    m = _SPEC.match(spec.strip())
    if m is None:
        raise FaultSpecError(f"--fault {spec}: expected KIND@START_S[+DURATION_S][:VALUE], "
                             f"e.g. p1-dropout@1.2+0.05 (kinds: {', '.join(KINDS)})")
    kind = m["kind"]
    if kind not in KINDS:
        raise FaultSpecError(f"--fault {spec}: unknown kind {kind!r} (choose from {', '.join(KINDS)})")
    start = _number(spec, m["start"], "START_S")
    if not 0.0 <= start < duration_s:
        raise FaultSpecError(f"--fault {spec}: START_S must be in [0, {duration_s:g}) s, the scenario's length "
                             f"(got {start:g})")
    if kind in _INSTANT:
        if m["dur"] is not None:
            raise FaultSpecError(f"--fault {spec}: {kind} acts on one sample and takes no +DURATION_S")
        dur = ts
    else:
        dur = _number(spec, m["dur"], "DURATION_S") if m["dur"] is not None else duration_s - start
        if not dur > 0.0:
            raise FaultSpecError(f"--fault {spec}: DURATION_S must be positive (got {dur:g})")
    value = None
    if kind in _NEEDS_VALUE:
        if m["value"] is None:
            raise FaultSpecError(f"--fault {spec}: {kind} needs :VALUE "
                                 + ("(the offset, rad or m)" if kind == "encoder-glitch" else "(the supply, Pa absolute)"))
        value = _number(spec, m["value"], "VALUE")
        if kind == "encoder-glitch" and value == 0.0:
            raise FaultSpecError(f"--fault {spec}: an encoder glitch needs a non-zero VALUE")
        if kind == "supply-drop" and not p_atm < value <= p_supply:
            raise FaultSpecError(f"--fault {spec}: VALUE must be in ({p_atm:g}, {p_supply:g}] Pa absolute "
                                 f"(atmospheric, supply; got {value:g})")
    elif m["value"] is not None:
        raise FaultSpecError(f"--fault {spec}: {kind} takes no :VALUE")
    return Fault(kind=kind, start_s=start, duration_s=dur, value=value, spec=spec)


@dataclass(frozen=True)
class FaultSchedule:
    """The faults of a run, per sample (length n): sensor modes (:data:`NORMAL`, :data:`NAN`,
    :data:`STUCK`, :data:`OFFSET`) with the encoder offset [load unit], the DAC hold, the resets,
    the supply pressure override [Pa abs, NaN: as configured] and a label per sample (the active
    faults' specs, ``;``-joined, empty when none)."""

    position: np.ndarray
    position_offset: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    dac_hold: np.ndarray
    reset: np.ndarray
    supply_Pa: np.ndarray
    labels: tuple[str, ...]

    @property
    def active(self) -> bool:
        return any(self.labels)


def schedule(faults: tuple[Fault, ...] | list[Fault], n: int, ts: float) -> FaultSchedule:
    """Per-sample arrays of ``faults`` for a run of ``n`` samples every ``ts`` [s]."""
    t = np.arange(n) * ts
    pos, off = np.zeros(n, dtype=np.int8), np.zeros(n)
    p1, p2 = np.zeros(n, dtype=np.int8), np.zeros(n, dtype=np.int8)
    hold, reset = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    supply = np.full(n, math.nan)
    labels = [[] for _ in range(n)]
    for f in faults:
        on = (t >= f.start_s - 1e-12) & (t < f.start_s + f.duration_s - 1e-12)
        if f.kind in _INSTANT:
            on = np.zeros(n, dtype=bool)
            on[min(int(round(f.start_s / ts)), n - 1)] = True
        for k in np.nonzero(on)[0]:
            labels[k].append(f.spec)
        if f.kind in ("p1-dropout", "p2-dropout", "p1-stuck", "p2-stuck"):
            target = p1 if f.kind.startswith("p1") else p2
            target[on] = NAN if f.kind.endswith("dropout") else STUCK
        elif f.kind == "encoder-dropout":
            pos[on] = NAN
        elif f.kind == "encoder-stuck":
            pos[on] = STUCK
        elif f.kind == "encoder-glitch":
            pos[on], off[on] = OFFSET, float(f.value)
        elif f.kind == "supply-drop":
            supply[on] = float(f.value)
        elif f.kind == "dac-hold":
            hold[on] = True
        elif f.kind == "reset":
            reset[on] = True
    return FaultSchedule(position=pos, position_offset=off, p1=p1, p2=p2, dac_hold=hold, reset=reset,
                         supply_Pa=supply, labels=tuple(";".join(x) for x in labels))
