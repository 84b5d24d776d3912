"""`simulate --trace FILE.csv` (cosim/trace.py): the format of docs/cosim.md, read back, and the
metrics recomputed from it against `--json` (reference: the JSON metrics of the same run)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim.metrics import compute_metrics
from pneucascade.cosim.run import preview_seconds, with_overrides
from pneucascade.cosim.scenarios import get_scenario
from pneucascade.cosim.trace import COLUMNS, read_trace

from conftest import CONFIGS, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"


@pytest.mark.parametrize("controller", ["cascade", "sliding-mode"])
def test_trace_reads_back_and_gives_the_json_metrics(tmp_path, controller):
    path = tmp_path / "run.csv"
    proc = run_cli("simulate", RODLESS, "--scenario", "pulse", "--controller", controller, "--json",
                   "--trace", path)
    assert proc.returncode == 0, proc.stderr
    js = json.loads(proc.stdout)
    tr = read_trace(path)
    assert tuple(tr.columns) + ("fault",) == COLUMNS and tr.faults == ("",) * len(tr.faults) and tr.faults
    assert tr.meta["format"] == "pneucascade-trace 1"
    assert (tr.meta["config"], tr.meta["scenario"], tr.meta["controller"]) == ("paper_rodless", "pulse", controller)
    assert tr.meta["load_unit"] == "rad" and float(tr.meta["payload_kg"]) == 0.0
    assert "valve_V=V" in tr.meta["units"] and "p1_Pa=Pa" in tr.meta["units"]
    assert list(tmp_path.iterdir()) == [path]          # no temp file left beside it

    cfg = load_config(RODLESS)
    sc = get_scenario("pulse")
    c = tr.columns
    n = round(sc.duration_s / cfg.controller.inner_sample_time_s)
    assert c["t_s"].size == n and c["t_s"][1] - c["t_s"][0] == pytest.approx(1e-3)
    # the metrics again, from the trace alone (rotary arm: load unit = rad)
    m = compute_metrics(c["t_s"], c["reference"], c["true_position"], c["valve_V"], cfg.valve.min_voltage_V,
                        cfg.valve.max_voltage_V, sc.edges(), sc.plateau_starts(),
                        preview_s=preview_seconds(with_overrides(cfg, sc.design_overrides)),
                        disturbance_times=[t0 for t0, _ in sc.tip_mass_events if t0 > 0]).to_json()
    for key, value in js["metrics"].items():
        if key == "air_consumption_NL":       # needs the spool state, not in the trace
            continue
        if value is None or isinstance(value, str):      # n/a (null) or "never"
            assert m[key] == value, key
        else:
            assert m[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    # what the controller saw: whole encoder counts, pressures with the sensor noise (150 Pa std)
    q = cfg.sensors.encoder_resolution
    counts = c["position"] / q
    assert np.max(np.abs(counts - np.round(counts))) < 1e-6
    assert np.max(np.abs(c["position"] - c["true_position"])) <= q / 2 * (1 + 1e-9)
    assert np.std(c["p1_Pa"] - c["true_p1_Pa"]) == pytest.approx(cfg.sensors.pressure_noise_std_Pa, rel=0.05)
    # status: the generated C flags saturation (bit 1) exactly on the samples it clipped (the pulse
    # may have none: test_trace_status_flags_saturation covers a run that does); 0 for the baselines
    status = c["status"].astype(int)
    if controller == "cascade":
        assert np.array_equal((status & 1) == 1, _on_a_rail(cfg, c["valve_V"]))
    else:
        assert not status.any()


def _on_a_rail(cfg, volts):
    return (volts <= cfg.valve.min_voltage_V + 1e-6) | (volts >= cfg.valve.max_voltage_V - 1e-6)


def test_trace_status_flags_saturation(tmp_path):
    # high-gain-step saturates the valve (a few % of the samples): the status column's bit 1
    # (NAME_STATUS_SATURATED) is set on exactly those samples, in the compiled loop as logged
    from pneucascade.cosim.run import simulate
    from pneucascade.cosim.trace import write_trace

    cfg = load_config(RODLESS)
    run = simulate(cfg, "high-gain-step", "cascade")
    tr = read_trace(write_trace(run, tmp_path / "hg.csv", 1.0, "rad"))
    c = tr.columns
    rail = _on_a_rail(cfg, c["valve_V"])
    assert rail.any() and tr.meta["loop"] == "c"
    assert np.array_equal((c["status"].astype(int) & 1) == 1, rail)
    assert np.array_equal(c["status"].astype(np.uint32), run.result.status)


def test_trace_targets_that_cannot_be_written_are_refused_before_the_run(tmp_path):
    for target in (tmp_path / "missing" / "x.csv", tmp_path):
        proc = run_cli("simulate", RODLESS, "--scenario", "pulse", "--trace", target)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and "--trace" in lines[0] and "Traceback" not in proc.stderr
        assert proc.stdout == ""                     # refused before any work: no metrics printed
    assert list(tmp_path.iterdir()) == []


def test_trace_of_a_linear_axis_is_in_metres(tmp_path):
    # the linear axis reuses the arm scenarios through s = r theta: positions in m (docs/cosim.md)
    from pneucascade.cosim.loop import angle_to_load
    from pneucascade.cosim.run import simulate
    from pneucascade.cosim.trace import write_trace

    cfg = load_config(RODLESS)
    run = simulate(cfg, "pulse", "pid")
    r = cfg.arm.pulley_radius_m
    path = write_trace(run, tmp_path / "lin.csv", r, "m")
    tr = read_trace(path)
    assert tr.meta["load_unit"] == "m" and "reference=m" in tr.meta["units"]
    assert np.max(tr.columns["reference"]) == pytest.approx(r * math.radians(15))
    assert np.array_equal(tr.columns["true_position"], run.result.theta * r)
    assert angle_to_load(cfg) == 1.0    # the shipped arm itself stays in rad
