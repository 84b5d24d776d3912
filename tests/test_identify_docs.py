"""docs/identification.md: the worked example runs as written, from the plans to the firmware.

Each line of the example's ``sh`` block runs as a user would (``pneucascade`` in a subprocess,
in a fresh folder; ``configs/`` is the repository's). The checks afterwards are the example's own
claims: the logs, the plots, a NEW config that loads and names its sources, generated sources."""

from __future__ import annotations

import json
import re
import shlex

from pneucascade.config import load_config

from conftest import REPO, run_cli


def _example_commands() -> list[list[str]]:
    text = (REPO / "docs" / "identification.md").read_text()
    block = re.search(r"## Worked example.*?```sh\n(.*?)```", text, re.S).group(1)
    cmds = [shlex.split(line) for line in block.splitlines() if line.strip()]
    assert cmds and all(c[0] == "pneucascade" for c in cmds)
    return [[str(REPO / a) if a.startswith("configs/") else a for a in c[1:]] for c in cmds]


def test_worked_example_runs_from_logs_to_firmware(tmp_path):
    outputs = {}
    for args in _example_commands():
        proc = run_cli(*args, cwd=tmp_path)
        assert proc.returncode == 0, (args, proc.stderr)
        outputs[args[0]] = proc.stdout
    js = json.loads(outputs["identify"])
    assert set(js) >= {"estimates", "fit", "validation"}
    for key in ("valve.sonic_conductance_m3_per_s_Pa", "cylinder.dead_volume_1_m3", "friction.coulomb_N",
                "equivalent_mass_kg"):
        e = js["estimates"][key]
        assert e["determined"] and e["std"] > 0 and e["unit"], key
    assert js["fit"]["valve"]["rms_p1_Pa"] > 0 and js["fit"]["motion"]["rms_position"] > 0
    assert js["validation"]["rms_position_deg"] <= 0.5
    new = load_config(tmp_path / "identified.toml")
    text = (tmp_path / "identified.toml").read_text()
    assert "identified from valve_a.csv, valve_b.csv" in text and "identified from motion.csv" in text
    # the example's deviations (friction x1.4, flow x0.85) show in NEW.toml, within the goal's tolerance
    base = load_config(REPO / "configs" / "paper_rodless.toml")
    assert abs(new.friction.coulomb_N / (1.4 * base.friction.coulomb_N) - 1) <= 0.10
    assert abs(new.valve.sonic_conductance_m3_per_s_Pa / (0.85 * base.valve.sonic_conductance_m3_per_s_Pa) - 1) <= 0.05
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == [
        "motion_identified.png", "valve_a_identified.png", "valve_b_identified.png", "valve_flow_map.png"]
    assert (tmp_path / "firmware" / "paper_rodless.c").is_file() and (tmp_path / "firmware" / "manifest.json").is_file()
