"""The trace of a run: one CSV row per controller sample (``pneucascade simulate --trace``).

Format ``pneucascade-trace 1`` (stable: the identification of issue 13 reads it as a rig log;
documented in docs/cosim.md). UTF-8, ``\\n`` line ends:

1. comment lines, each ``# key: value``: ``format``, ``config``, ``scenario``, ``controller``,
   ``impl``, ``payload_kg``, ``load_unit`` (``rad`` for a rotary arm, ``m`` for a linear axis),
   ``sample_time_s``, ``loop`` and ``units`` (one ``column=unit`` per column);
2. the header ``t_s,reference,position,p1_Pa,p2_Pa,valve_V,status,true_position,true_p1_Pa,true_p2_Pa,fault``;
3. one row per sample ``k`` (``t_s = k Ts``):

   * ``reference`` [load unit]: the reference at ``t_k``;
   * ``position`` [load unit], ``p1_Pa``, ``p2_Pa`` [Pa abs]: what the controller saw at ``t_k``
     (encoder reading; pressures with noise and offset);
   * ``valve_V`` [V, absolute]: the voltage commanded at sample ``k`` (applied, after the DAC,
     over ``[t_{k+1}, t_{k+2})``: the one-sample computation delay of :mod:`cosim.loop`);
   * ``status``: the controller's status word of sample ``k`` (decimal; 0 for the baselines);
   * ``true_position`` [load unit], ``true_p1_Pa``, ``true_p2_Pa`` [Pa abs]: the plant's state at
     ``t_k``;
   * ``fault``: the ``--fault`` specs active at sample ``k``, ``;``-joined, empty when none
     (cosim/faults.py). Readers select columns by name; columns are only ever added at the end.

Numbers are written in Python's shortest round-trip form (``repr``), so reading a trace back
gives the logged doubles exactly.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMAT = "pneucascade-trace 1"
COLUMNS = ("t_s", "reference", "position", "p1_Pa", "p2_Pa", "valve_V", "status", "true_position",
           "true_p1_Pa", "true_p2_Pa", "fault")


def _units(load_unit: str) -> dict[str, str]:
    return {"t_s": "s", "reference": load_unit, "position": load_unit, "p1_Pa": "Pa", "p2_Pa": "Pa",
            "valve_V": "V", "status": "1", "true_position": load_unit, "true_p1_Pa": "Pa", "true_p2_Pa": "Pa",
            "fault": "spec"}


def trace_text(run, load_per_rad: float, load_unit: str) -> str:
    """The trace of ``run`` (:class:`cosim.run.Run`) as text; ``load_per_rad`` converts the
    logged arm angles [rad] to the load unit (:func:`cosim.loop.angle_to_load`)."""
    r = run.result
    n = r.t.size
    ts = float(r.t[1] - r.t[0]) if n > 1 else 0.0
    status = r.status if r.status is not None else np.zeros(n, dtype=np.uint32)
    units = _units(load_unit)
    head = [("format", FORMAT), ("config", run.config_name), ("scenario", run.scenario.name),
            ("controller", run.controller), ("impl", run.controller_impl), ("payload_kg", repr(float(run.payload_kg))),
            ("load_unit", load_unit), ("sample_time_s", repr(ts)), ("loop", r.engine),
            ("units", " ".join(f"{c}={units[c]}" for c in COLUMNS))]
    lines = [f"# {k}: {v}" for k, v in head]
    lines.append(",".join(COLUMNS))
    cols = (r.t, r.reference * load_per_rad, r.theta_measured * load_per_rad, r.p1_measured, r.p2_measured,
            r.volts, status, r.theta * load_per_rad, r.p1, r.p2)
    lists = [c.tolist() for c in cols]
    lists.append(list(r.fault_labels) if r.fault_labels else [""] * n)
    lists[6] = [str(int(v)) for v in lists[6]]
    for j in (0, 1, 2, 3, 4, 5, 7, 8, 9):
        lists[j] = [repr(float(v)) for v in lists[j]]
    lines.extend(",".join(row) for row in zip(*lists))
    return "\n".join(lines) + "\n"


def check_target(path: str | Path) -> Path:
    """``path`` as a Path when it names a file in an existing folder; raises ValueError otherwise."""
    p = Path(path)
    if p.is_dir() or not p.parent.is_dir():
        raise ValueError(path)
    return p


def write_trace(run, path: str | Path, load_per_rad: float, load_unit: str) -> Path:
    """Write the trace of ``run`` to ``path`` atomically (a temp file in the same folder, renamed)."""
    path = Path(path)
    text = trace_text(run, load_per_rad, load_unit)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


@dataclass(frozen=True)
class Trace:
    """A trace read back: its ``# key: value`` header, one float64 array per numeric column, and the
    ``fault`` column's text per row."""

    meta: dict[str, str]
    columns: dict[str, np.ndarray]
    faults: tuple[str, ...] = ()


def comment_block(lines: list[str]) -> tuple[dict[str, str], int]:
    """The ``# key: value`` lines that open a trace, plan or rig log, as a dict, and the index of
    the first line after them (the header, if there is one)."""
    meta: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].startswith("#"):
        key, _, value = lines[i][1:].partition(":")
        meta[key.strip()] = value.strip()
        i += 1
    return meta, i


def read_trace(path: str | Path) -> Trace:
    """Read a trace written by :func:`write_trace` (or a rig log in the same format)."""
    meta: dict[str, str] = {}
    with open(path, encoding="utf-8") as f:
        line = f.readline()
        while line.startswith("#"):
            key, _, value = line[1:].strip().partition(":")
            meta[key.strip()] = value.strip()
            line = f.readline()
        header = line.strip().split(",")
        rows = [ln.rstrip("\n").split(",") for ln in f if ln.strip()]
    if tuple(header) != COLUMNS:
        raise ValueError(f"{path}: header is not {','.join(COLUMNS)}")
    numeric = [i for i, name in enumerate(header) if name != "fault"]
    data = np.array([[float(r[i]) for i in numeric] for r in rows], dtype=float).reshape(len(rows), len(numeric))
    cols = {header[i]: data[:, j] for j, i in enumerate(numeric)}
    fault = header.index("fault")
    return Trace(meta=meta, columns=cols, faults=tuple(r[fault] if fault < len(r) else "" for r in rows))
