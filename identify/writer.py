"""NEW.toml: the user's config text with the identified values replaced, comments kept.

Each replaced line becomes ``key = VALUE  # identified from LOGS: std STD UNIT (was OLD)``; every
other line is copied as it is. The identified quantities map onto config keys:

* the sonic conductance, critical ratio, dead volumes and friction: their own keys; the leakage
  conductance is scaled with the sonic conductance (one flow scale for the valve's edges, as the
  fit has it), and ``controller.friction_feedforward_N`` with the Coulomb friction (it keeps its
  fraction of the testbed's, docs/design-notes.md);
* the equivalent mass: ``load.tip_mass_kg``, the tip mass that gives it with the config's arm
  (:func:`pneucascade.model.mechanics.load_mass_kg`), rounded to 1 g. Gravity follows from the
  same tip mass; the identified gravity moment is reported beside it (JSON) as a check.

Undetermined parameters keep their line. The text is written atomically (temp file, rename).
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

from pneucascade.config import Config

from .estimate import Estimate, Identification


def tip_mass_for(cfg: Config, equivalent_mass_kg: float) -> float:
    """The ``load.tip_mass_kg`` [kg] whose :func:`mechanics.load_mass_kg` is ``equivalent_mass_kg``."""
    c, a = cfg.cylinder, cfg.arm
    if a.type == "rotary":
        return (equivalent_mass_kg - c.moving_mass_kg - a.inertia_kg_m2 / a.pulley_radius_m**2) \
            * a.pulley_radius_m**2 / a.tip_distance_m**2
    return equivalent_mass_kg - c.moving_mass_kg - a.mass_kg


def replacements(cfg: Config, ident: Identification) -> dict[str, tuple[float, str]]:
    """Dotted config key -> (new value, comment) for every determined estimate."""
    est = {e.key: e for e in ident.estimates}
    out: dict[str, tuple[float, str]] = {}

    def note(e: Estimate, old: float, extra: str = "") -> str:
        logs = ", ".join(Path(s).name for s in e.sources)
        return f"identified from {logs}: std {e.std:.3g} {e.unit}{extra} (was {old:.6g})"

    for key in ("valve.critical_pressure_ratio", "valve.spool_bandwidth_Hz", "cylinder.dead_volume_1_m3", "cylinder.dead_volume_2_m3",
                "friction.coulomb_N", "friction.static_N", "friction.viscous_N_s_per_m",
                "friction.stribeck_velocity_m_per_s"):
        e = est[key]
        if e.determined:
            out[key] = (e.value, note(e, _get(cfg, key)))
    e = est["valve.sonic_conductance_m3_per_s_Pa"]
    if e.determined:
        old = cfg.valve.sonic_conductance_m3_per_s_Pa
        out[e.key] = (e.value, note(e, old))
        out["valve.leakage_conductance_m3_per_s_Pa"] = (
            cfg.valve.leakage_conductance_m3_per_s_Pa * e.value / old,
            f"scaled with the identified sonic conductance (was {cfg.valve.leakage_conductance_m3_per_s_Pa:.6g})")
    e = est["friction.coulomb_N"]
    if e.determined and cfg.controller.friction_feedforward_N > 0:
        ff = cfg.controller.friction_feedforward_N
        out["controller.friction_feedforward_N"] = (
            ff * e.value / cfg.friction.coulomb_N, f"scaled with the identified Coulomb friction (was {ff:.6g})")
    e = est["equivalent_mass_kg"]
    if e.determined:
        tip = round(tip_mass_for(cfg, e.value), 3)
        if tip >= 0.0:
            std_tip = e.std * (cfg.arm.pulley_radius_m / cfg.arm.tip_distance_m) ** 2 if cfg.arm.type == "rotary" else e.std
            out["load.tip_mass_kg"] = (tip, f"identified equivalent mass {e.value:.4g} kg (std {e.std:.3g} kg) from "
                                       f"{', '.join(Path(s).name for s in e.sources)}: std {std_tip:.3g} kg "
                                       f"(was {cfg.load.tip_mass_kg:.6g})")
    return out


def _get(cfg: Config, key: str) -> float:
    obj = cfg
    for part in key.split("."):
        obj = getattr(obj, part)
    return float(obj)


def _fmt(v: float) -> str:
    return repr(float(f"{v:.6g}"))


_TABLE = re.compile(r"^\s*\[([^\[\]]+)\]\s*(#.*)?$")
_KEYLINE = re.compile(r"^(\s*)([A-Za-z0-9_]+)(\s*=\s*)([^#]*?)(\s*)(#.*)?$")


def new_config_text(text: str, repl: dict[str, tuple[float, str]]) -> str:
    """``text`` (the user's TOML) with the keys of ``repl`` replaced, one line each; a key the text
    lacks is added at the end of its table (or in a new table at the end)."""
    lines = text.splitlines()
    table = ""
    done: set[str] = set()
    last_line_of: dict[str, int] = {}
    out = []
    for line in lines:
        m = _TABLE.match(line)
        if m:
            table = m.group(1).strip()
            out.append(line)
            last_line_of[table] = len(out)
            continue
        k = _KEYLINE.match(line)
        if k:
            key = f"{table}.{k.group(2)}" if table else k.group(2)
            if key in repl and key not in done:
                value, comment = repl[key]
                out.append(f"{k.group(1)}{k.group(2)}{k.group(3)}{_fmt(value)}  # {comment}")
                done.add(key)
                last_line_of[table] = len(out)
                continue
        out.append(line)
        if line.strip() and not line.lstrip().startswith("#"):
            last_line_of[table] = len(out)
    missing = [k for k in repl if k not in done]
    for key in missing:
        table, _, name = key.rpartition(".")
        value, comment = repl[key]
        new = f"{name} = {_fmt(value)}  # {comment}"
        if table in last_line_of:
            at = last_line_of[table]
            out.insert(at, new)
            for t, i in last_line_of.items():
                if i >= at:
                    last_line_of[t] = i + 1
            last_line_of[table] = at + 1
        else:
            out.extend(["", f"[{table}]", new])
            last_line_of[table] = len(out)
    return "\n".join(out) + "\n"


def write_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temp file in the same folder and a rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
