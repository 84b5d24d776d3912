"""Wall time of ``pneucascade identify`` on 60 s of 1 kHz logs (issue 13 item 9: under 60 s).

The logs: the testbed with the deviations of tests/test_identify_goals.py (friction x1.4, valve
flow x0.85, dead volumes x1.5, 1.2 kg at the tip), sensors on: the valve plan (3 s) at the two
blocked positions, and two motion plans of 27 s (one fits, the other validates): 60 s in all.
Timed: one ``pneucascade identify CONFIG LOGS --out NEW.toml --json`` process, start to exit
(imports, log checks, regressions, both IPOPT fits, covariance, validation, NEW.toml). The logs are
made before the clock starts. One run per config (the machine is shared). The value is the wall
time; the detail adds the process's CPU time (user + system, from ``getrusage(RUSAGE_CHILDREN)``)
and the 1-minute load average, since wall time on a shared machine says little by itself.

    .venv/bin/python benchmarks/bench_identify.py
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CONFIGS = ("paper_rodless", "paper_double_acting")
TARGET_S = 60.0
DEV = ("plant.friction_scale=1.4", "plant.valve_flow_scale=0.85", "plant.dead_volume_scale=1.5",
       "plant.added_tip_mass_kg=1.2")


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "pneucascade", *map(str, args)], cwd=cwd, check=True,
                          capture_output=True, text=True)


def _logs(name: str, tmp: Path) -> list[Path]:
    from pneucascade.config import load_config
    from pneucascade.identify.experiments import blocked_positions_m

    cfg_path = REPO / "configs" / f"{name}.toml"
    sets = [a for d in DEV for a in ("--set", d)]
    _cli("experiment", cfg_path, "--kind", "valve", "--out", "valve.plan.csv", cwd=tmp)
    _cli("experiment", cfg_path, "--kind", "motion", "--duration-s", "27", "--out", "motion.plan.csv", cwd=tmp)
    logs = []
    for i, x in enumerate(blocked_positions_m(load_config(cfg_path))):
        _cli("simulate", cfg_path, "--open-loop", "valve.plan.csv", "--trace", f"valve{i}.csv", *sets,
             "--set", f"plant.blocked_position_m={x!r}", "--set", f"simulation.seed={i}", cwd=tmp)
        logs.append(tmp / f"valve{i}.csv")
    for i in range(2):
        _cli("simulate", cfg_path, "--open-loop", "motion.plan.csv", "--trace", f"motion{i}.csv", *sets,
             "--set", f"simulation.seed={10 + i}", cwd=tmp)
        logs.append(tmp / f"motion{i}.csv")
    return logs


def _errors(name: str, js: dict) -> str:
    """Each estimate's error against the truth [%]: the config's value times the deviations of
    :data:`DEV`, the equivalent mass ``m_moving + (J_arm + m_tip L^2) / r^2`` and the gravity moment
    ``(m_arm l_com + m_tip L) g sin(inclination)`` with the added 1.2 kg (as tests/test_identify_goals.py);
    an estimate the identifier marked undetermined is shown as ``kept``."""
    import math

    from pneucascade.config import load_config

    cfg = load_config(REPO / "configs" / f"{name}.toml")
    c, a, f, v = cfg.cylinder, cfg.arm, cfg.friction, cfg.valve
    tip = cfg.load.tip_mass_kg + 1.2
    truth = {"valve.sonic_conductance_m3_per_s_Pa": 0.85 * v.sonic_conductance_m3_per_s_Pa,
             "valve.critical_pressure_ratio": v.critical_pressure_ratio,
             "cylinder.dead_volume_1_m3": 1.5 * c.dead_volume_1_m3, "cylinder.dead_volume_2_m3": 1.5 * c.dead_volume_2_m3,
             "equivalent_mass_kg": c.moving_mass_kg + (a.inertia_kg_m2 + tip * a.tip_distance_m**2) / a.pulley_radius_m**2,
             "gravity_moment_N_m": (a.mass_kg * a.com_distance_m + tip * a.tip_distance_m) * 9.80665
             * math.sin(a.plane_inclination_rad),
             "friction.coulomb_N": 1.4 * f.coulomb_N, "friction.static_N": 1.4 * f.static_N,
             "friction.viscous_N_s_per_m": 1.4 * f.viscous_N_s_per_m,
             "friction.stribeck_velocity_m_per_s": f.stribeck_velocity_m_per_s,
             "valve.spool_bandwidth_Hz": v.spool_bandwidth_Hz}
    out = []
    for key, t in truth.items():
        e = js["estimates"][key]
        short = key.split(".")[-1]
        out.append(f"{short} {100 * (e['value'] / t - 1):+.2f}" if e.get("determined") else f"{short} kept")
    return "errors against the truth [%]: " + ", ".join(out)


def run() -> list[dict]:
    rows = []
    for name in CONFIGS:
        with tempfile.TemporaryDirectory(prefix="bench-identify-") as tmp:
            logs = _logs(name, Path(tmp))
            seconds = sum(len(p.read_text().splitlines()) - 12 for p in logs) * 1e-3
            ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            proc = _cli("identify", REPO / "configs" / f"{name}.toml", *logs, "--out", "new.toml", "--json", cwd=tmp)
            wall = time.perf_counter() - t0
            ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
            load = os.getloadavg()[0]
        js = json.loads(proc.stdout)
        rows.append({"name": f"{name}: identify, {seconds:.0f} s of 1 kHz logs", "value": round(wall, 1), "unit": "s",
                     "target": f"< {TARGET_S:g}", "ok": wall < TARGET_S,
                     "detail": f"one `pneucascade identify` process: {cpu:.1f} s CPU at load {load:.1f}; valve fit {js['fit']['valve']['iterations']} "
                               f"IPOPT iterations, motion fit {js['fit']['motion']['iterations']}; free-run "
                               f"validation {js['validation'].get('rms_position_deg', float('nan')):.3f} deg RMS; "
                               + _errors(name, js)})
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
