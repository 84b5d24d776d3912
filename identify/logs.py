"""Rig logs for the identification: read, check, classify.

A log is a trace CSV (``pneucascade-trace 1``, docs/cosim.md) or a rig's own CSV in the same
shape: ``#`` comment lines, a header, and at least the columns ``t_s, valve_V, p1_Pa, p2_Pa,
position`` (other columns are ignored). ``position`` is in the load unit (rad for a rotary arm,
m for a linear axis), pressures are absolute [Pa], ``valve_V`` absolute [V].

Timing: ``valve_V`` of row ``k`` is applied from row ``k + d`` on, with ``d`` the comment
``# valve_delay_samples: d`` when given, else 0 for an open-loop run (``# controller: open-loop``
or no such comment) and 1 for a closed-loop trace of ``simulate`` (its computation delay).

Every check fails with :class:`LogError`, one line naming the file and the line or column, before
any estimation: see :func:`read_log`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pneucascade.config import Config
from pneucascade.cosim.trace import comment_block
from pneucascade.errors import UserError

REQUIRED = ("t_s", "valve_V", "p1_Pa", "p2_Pa", "position")
SAMPLE_JITTER = 0.01      # largest |dt - median dt| / median dt accepted
GAUGE_FRACTION = 0.5      # an absolute pressure below this fraction of atmospheric is a gauge reading
SATURATION_RUN = 20       # this many equal readings in a row at the column's extreme: a saturated sensor
BLOCKED_COUNTS = 3        # a log whose position spans at most this many encoder counts is blocked
MIN_SAMPLES = 200         # and at least this long in time:
MIN_DURATION_S = {"valve": 0.5, "motion": 2.0}


class LogError(UserError):
    """A log cannot be used; the message names the file and the line or column."""


@dataclass(frozen=True)
class Log:
    """A checked log. ``kind`` is "valve" (piston blocked: the position did not move) or "motion".
    ``valve_V`` [V abs] is already shifted by the delay so that row ``k``'s voltage acts over
    ``[t_k, t_{k+1})``; ``delay_samples`` records the shift (the last ``d`` rows are dropped)."""

    name: str
    t_s: np.ndarray
    valve_V: np.ndarray
    p1_Pa: np.ndarray
    p2_Pa: np.ndarray
    position: np.ndarray
    kind: str
    delay_samples: int

    @property
    def sample_time_s(self) -> float:
        return float(np.median(np.diff(self.t_s)))

    @property
    def n(self) -> int:
        return int(self.t_s.size)


def _fail(name: str, where: str, what: str) -> LogError:
    return LogError(f"{name}: {where}: {what}")


def read_log(path: str | Path, cfg: Config) -> Log:
    """Read and check one log against ``cfg`` (its supply, atmosphere, valve range, encoder)."""
    name = str(path)
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise LogError(f"{name}: no such log file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise LogError(f"{name}: cannot be read ({err.__class__.__name__})") from None
    meta, i = comment_block(lines)
    if i >= len(lines):
        raise _fail(name, "header", f"missing (expected a line naming {', '.join(REQUIRED)})")
    header = [h.strip() for h in lines[i].split(",")]
    for col in REQUIRED:
        if col not in header:
            raise _fail(name, f"line {i + 1}", f"missing column {col} (a log needs {', '.join(REQUIRED)})")
    idx = [header.index(c) for c in REQUIRED]
    rows, line_no = [], []
    for n, line in enumerate(lines[i + 1:], start=i + 2):
        if not line.strip():
            continue
        cells = line.split(",")
        vals = []
        for j, col in zip(idx, REQUIRED):
            cell = cells[j].strip() if j < len(cells) else ""
            try:
                x = float(cell)
            except ValueError:
                x = math.nan
            if not math.isfinite(x):
                raise _fail(name, f"line {n}, column {col}", f"must be a finite number (got {cell!r})")
            vals.append(x)
        rows.append(vals)
        line_no.append(n)
    data = np.array(rows, dtype=float).reshape(-1, len(REQUIRED))
    t, volts, p1, p2, pos = (data[:, j] for j in range(len(REQUIRED)))
    if t.size < 2:
        raise _fail(name, "rows", f"needs at least {MIN_SAMPLES} samples (got {t.size})")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise _fail(name, f"line {line_no[k]}, column t_s", f"time must increase (got {t[k]!r} after {t[k - 1]!r})")
    med = float(np.median(dt))
    jitter = np.abs(dt - med) / med
    if np.max(jitter) > SAMPLE_JITTER:
        k = int(np.argmax(jitter)) + 1
        raise _fail(name, f"line {line_no[k]}, column t_s", f"irregular sample time: step {dt[k - 1]:.6g} s against "
                    f"the median {med:.6g} s (tolerance {100 * SAMPLE_JITTER:g} %)")
    _check_pressures(name, cfg, (p1, p2), line_no)
    lo, hi = cfg.valve.min_voltage_V, cfg.valve.max_voltage_V
    out = np.flatnonzero((volts < lo - 1e-9) | (volts > hi + 1e-9))
    if out.size:
        k = int(out[0])
        raise _fail(name, f"line {line_no[k]}, column valve_V", f"must be in [{lo:g}, {hi:g}] V, absolute "
                    f"(got {volts[k]:g}; a voltage relative to neutral?)")
    q = cfg.sensors.encoder_resolution
    kind = "valve" if np.ptp(pos) <= BLOCKED_COUNTS * q * (1 + 1e-9) else "motion"
    if t.size < MIN_SAMPLES or t[-1] - t[0] < MIN_DURATION_S[kind]:
        raise _fail(name, "rows", f"too short for the {kind} parameters: {t.size} samples over {t[-1] - t[0]:.3g} s "
                    f"(needs at least {MIN_SAMPLES} samples and {MIN_DURATION_S[kind]:g} s)")
    delay = _delay(name, meta)
    if delay:
        volts = volts[:-delay]
        t, p1, p2, pos = (a[delay:] for a in (t, p1, p2, pos))
        t = t - t[0]
    return Log(name=name, t_s=t, valve_V=volts, p1_Pa=p1, p2_Pa=p2, position=pos, kind=kind, delay_samples=delay)


def _delay(name: str, meta: dict[str, str]) -> int:
    text = meta.get("valve_delay_samples")
    if text is not None:
        try:
            d = int(text)
        except ValueError:
            d = -1
        if not 0 <= d <= 100:
            raise _fail(name, "# valve_delay_samples", f"must be a whole number of samples in [0, 100] (got {text!r})")
        return d
    return 0 if meta.get("controller", "open-loop") == "open-loop" else 1


def _check_pressures(name: str, cfg: Config, cols: tuple[np.ndarray, np.ndarray], line_no: list[int]) -> None:
    p_atm, p_sup = cfg.supply.atmospheric_Pa, cfg.supply.pressure_Pa
    for col, p in zip(("p1_Pa", "p2_Pa"), cols):
        if np.max(np.abs(p)) < 100.0:
            raise _fail(name, f"column {col}", f"looks like bar, not Pa (largest |value| {np.max(np.abs(p)):.4g}); "
                        "log absolute pressures in Pa")
        low = np.flatnonzero(p < GAUGE_FRACTION * p_atm)
        if low.size:
            k = int(low[0])
            raise _fail(name, f"line {line_no[k]}, column {col}", f"{p[k]:.6g} Pa is below {GAUGE_FRACTION:g} x "
                        f"atmospheric ({p_atm:g} Pa): looks like gauge pressure; log absolute pressures in Pa")
        high = np.flatnonzero(p > 1.5 * p_sup)
        if high.size:
            k = int(high[0])
            raise _fail(name, f"line {line_no[k]}, column {col}", f"{p[k]:.6g} Pa is above 1.5 x the supply "
                        f"({p_sup:g} Pa abs): not a pressure in Pa")
        for extreme in (np.max(p), np.min(p)):
            run = _longest_run(p == extreme)
            if run[1] >= SATURATION_RUN:
                raise _fail(name, f"line {line_no[run[0]]}, column {col}", f"saturated sensor: {run[1]} readings in "
                            f"a row at its extreme {extreme:.6g} Pa (at most {SATURATION_RUN - 1} allowed)")


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    """(start, length) of the longest run of True in ``mask``."""
    best, start, cur, cur_start = 0, 0, 0, 0
    for k, m in enumerate(mask):
        if m:
            if cur == 0:
                cur_start = k
            cur += 1
            if cur > best:
                best, start = cur, cur_start
        else:
            cur = 0
    return start, best
