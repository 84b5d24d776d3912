"""Wall time of ``pneucascade identify`` on 60 s of 1 kHz logs (issue 13 item 9: under 60 s).

The logs: the testbed with the deviations of tests/test_identify_goals.py (friction x1.4, valve
flow x0.85, dead volumes x1.5, 1.2 kg at the tip), sensors on: the valve plan (3 s) at the two
blocked positions, and two motion plans of 27 s (one fits, the other validates): 60 s in all.
Timed: one ``pneucascade identify CONFIG LOGS --out NEW.toml --json`` process, start to exit
(imports, log checks, regressions, both IPOPT fits, covariance, validation, NEW.toml). The logs are
made before the clock starts. One run per config (a run takes tens of seconds; the machine is shared).

    .venv/bin/python benchmarks/bench_identify.py
"""

from __future__ import annotations

import json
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


def run() -> list[dict]:
    rows = []
    for name in CONFIGS:
        with tempfile.TemporaryDirectory(prefix="bench-identify-") as tmp:
            logs = _logs(name, Path(tmp))
            seconds = sum(len(p.read_text().splitlines()) - 12 for p in logs) * 1e-3
            t0 = time.perf_counter()
            proc = _cli("identify", REPO / "configs" / f"{name}.toml", *logs, "--out", "new.toml", "--json", cwd=tmp)
            wall = time.perf_counter() - t0
        js = json.loads(proc.stdout)
        rows.append({"name": f"{name}: identify, {seconds:.0f} s of 1 kHz logs", "value": round(wall, 1), "unit": "s",
                     "target": f"< {TARGET_S:g}", "ok": wall < TARGET_S,
                     "detail": f"one `pneucascade identify` process; valve fit {js['fit']['valve']['iterations']} "
                               f"IPOPT iterations, motion fit {js['fit']['motion']['iterations']}; free-run "
                               f"validation {js['validation'].get('rms_position_deg', float('nan')):.3f} deg RMS"})
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
