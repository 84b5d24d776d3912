"""Fault injection in the co-simulation (issue 16, items 1 and 6): ``simulate … --fault SPEC``.

References: the fault's own definition (cosim/faults.py) checked on the trace read back, and the
fault-free run of the same scenario for everything outside the fault's window.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim.faults import FaultSpecError, parse_fault, schedule
from pneucascade.cosim.run import simulate
from pneucascade.cosim.trace import read_trace, write_trace

from conftest import CONFIGS, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"
TS = 0.001


@pytest.mark.parametrize("spec, words", [
    ("wobble@1.0", "unknown kind"),
    ("p1-dropout@1.0+-0.05", "DURATION_S must be positive"),
    ("p1-dropout@1.0+0", "DURATION_S must be positive"),
    ("p2-stuck@9.0+0.1", "START_S must be in [0, 8.5)"),
    ("encoder-dropout@-0.1+0.1", "START_S must be in"),
    ("supply-drop@2.0+0.5:9e5", "VALUE must be in"),
    ("supply-drop@2.0+0.5:5e4", "VALUE must be in"),
    ("supply-drop@2.0+0.5", "needs :VALUE"),
    ("encoder-glitch@2.0:0", "non-zero VALUE"),
    ("encoder-glitch@2.0+0.1:0.01", "takes no +DURATION_S"),
    ("dac-hold@2.0+0.1:3", "takes no :VALUE"),
    ("p1-dropout", "expected KIND@START_S"),
    ("p1-dropout@abc", "must be a number"),
])
def test_bad_fault_specs_are_one_line_exit_2(spec, words):
    r = run_cli("simulate", RODLESS, "--scenario", "pulse", "--fault", spec)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and spec in r.stderr and words in r.stderr, r.stderr


def test_schedule_windows_follow_the_spec():
    f = parse_fault("p1-dropout@1.2+0.05", 8.5, TS, 1e5, 7e5)
    s = schedule([f, parse_fault("encoder-glitch@2.0:0.01", 8.5, TS, 1e5, 7e5)], 8500, TS)
    assert np.nonzero(s.p1)[0].tolist() == list(range(1200, 1250))        # 50 samples of 1 ms
    assert np.nonzero(s.position)[0].tolist() == [2000] and s.position_offset[2000] == 0.01
    assert s.labels[1200] == "p1-dropout@1.2+0.05" and s.labels[1199] == ""


@pytest.fixture(scope="module")
def runs():
    cfg = load_config(RODLESS)
    base = simulate(cfg, "pulse")
    out = {}
    for spec in ("p1-dropout@1.2+0.05", "p2-stuck@1.2+0.05", "encoder-dropout@0.52+0.03", "encoder-stuck@1.2+0.05",
                 "encoder-glitch@1.5:0.01", "supply-drop@1.5+0.5:4e5", "dac-hold@0.52+0.03", "reset@1.5"):
        out[spec] = simulate(cfg, "pulse", faults=(spec,))
    return cfg, base, out


def test_every_fault_keeps_the_valve_command_finite_and_in_range(runs):
    cfg, _, out = runs
    for spec, run in out.items():
        v = run.result.volts
        assert np.all(np.isfinite(v)) and v.min() >= cfg.valve.min_voltage_V and v.max() <= cfg.valve.max_voltage_V, spec
        assert run.controller_impl == "generated-c" and run.result.engine == "python"   # the C, per sample


def test_faults_act_only_in_their_window(runs):
    _, base, out = runs
    for spec, run in out.items():
        k0 = int(round(float(spec.split("@")[1].split("+")[0].split(":")[0]) / TS))
        # before the fault the run is the fault-free one, bit for bit (the same C, the same noise)
        assert np.array_equal(run.result.volts[:k0], base.result.volts[:k0]), spec


def test_sensor_faults_as_the_trace_shows_them(runs, tmp_path):
    _, base, out = runs
    tr = read_trace(write_trace(out["p1-dropout@1.2+0.05"], tmp_path / "d.csv", 1.0, "rad"))
    p1 = tr.columns["p1_Pa"]
    assert np.all(np.isnan(p1[1200:1250])) and np.all(np.isfinite(p1[:1200])) and np.isfinite(p1[1250])
    assert tr.faults[1200] == "p1-dropout@1.2+0.05" and tr.faults[1250] == ""
    # a NaN reading is flagged in the same sample: BAD_INPUT; the voltage is neutral unless the call ran on a
    # predicted y (PRESSURE_PREDICTED = 128, codegen.sensor_predict_pressure; docs/firmware.md "The sensor prediction")
    st = tr.columns["status"][1200:1250].astype(int)
    assert np.all(st & 2) and np.all((st & 128 != 0) | (tr.columns["valve_V"][1200:1250] == 5.0))
    assert np.any(st & 128)
    stuck = out["p2-stuck@1.2+0.05"].result.p2_measured
    assert np.all(stuck[1200:1250] == stuck[1199]) and stuck[1250] != stuck[1199]
    enc = out["encoder-stuck@1.2+0.05"].result.theta_measured
    assert np.all(enc[1200:1250] == enc[1199])
    glitch = out["encoder-glitch@1.5:0.01"].result
    clean = base.result.theta_measured[1500]
    assert glitch.theta_measured[1500] == pytest.approx(clean + 0.01, abs=1e-12)
    assert glitch.theta_measured[1501] != pytest.approx(clean + 0.01, abs=1e-6)


def test_actuator_faults(runs):
    cfg, base, out = runs
    hold = out["dac-hold@0.52+0.03"].result.volts_applied
    assert np.all(hold[520:551] == hold[520])                    # the valve keeps its last voltage
    assert not np.all(base.result.volts_applied[520:551] == base.result.volts_applied[520])
    drop = out["supply-drop@1.5+0.5:4e5"].result
    # with the supply at 4 bar absolute no chamber stays above it: by the end of the window both
    # have flowed back below it, where the fault-free run holds them above
    late = slice(1900, 2000)
    assert max(drop.p1[late].max(), drop.p2[late].max()) < 4.05e5
    assert max(base.result.p1[late].max(), base.result.p2[late].max()) > 4.5e5
    assert max(drop.p1[2400:].max(), drop.p2[2400:].max()) > 4.5e5      # and the supply returns


def test_reset_is_the_watchdog_reset_of_the_firmware(runs):
    _, base, out = runs
    run = out["reset@1.5"]
    assert run.faults == ("reset@1.5",)
    assert not np.array_equal(run.result.volts[1500:1600], base.result.volts[1500:1600])
    assert math.isfinite(run.metrics.rms_error_deg)


def test_the_fault_column_is_in_the_json_too(runs):
    _, _, out = runs
    assert out["p1-dropout@1.2+0.05"].to_json()["faults"] == ["p1-dropout@1.2+0.05"]


def test_parse_fault_rejects_without_the_cli():
    with pytest.raises(FaultSpecError, match="unknown kind"):
        parse_fault("nope@1", 8.5, TS, 1e5, 7e5)
