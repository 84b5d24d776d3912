"""Issue 13 item 7: a bad log gets one line on stderr naming the file and the line or column,
exit code 2, and nothing is written. Also bad plans for ``simulate --open-loop`` and bad
``experiment`` arguments.

The logs are built here from a clean synthetic rig log (five columns, as a rig writes them) with
one defect each; the reader is exercised through the CLI, as a user would run it."""

from __future__ import annotations


import numpy as np
import pytest

from conftest import CONFIGS, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"


def _rig_log(n: int = 3000, ts: float = 1e-3, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * ts
    return {"t_s": t, "valve_V": 5.0 + 0.3 * np.sin(2 * np.pi * t),
            "p1_Pa": 5.0e5 + 2e4 * np.sin(3 * t) + 150 * rng.standard_normal(n),
            "p2_Pa": 4.8e5 - 2e4 * np.sin(3 * t) + 150 * rng.standard_normal(n),
            "position": np.round(0.05 * np.sin(2 * np.pi * 0.5 * t) / 3.1416e-4) * 3.1416e-4}


def _write(path, cols: dict[str, np.ndarray], cells: dict[tuple[int, str], str] | None = None) -> None:
    names = list(cols)
    lines = ["# a rig log", ",".join(names)]
    for k in range(cols[names[0]].size):
        row = [repr(float(cols[c][k])) for c in names]
        for (kk, c), text in (cells or {}).items():
            if kk == k:
                row[names.index(c)] = text
        lines.append(",".join(row))
    path.write_text("\n".join(lines) + "\n")


def _cli(*args):
    """The CLI in-process (same main() as the installed command; a subprocess per case would cost
    seconds of imports each): (exit code, stderr)."""
    import contextlib
    import io

    from pneucascade.cli import main

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main([str(a) for a in args])
    return code, err.getvalue()


def _expect_refusal(tmp_path, log, *words):
    out = tmp_path / "new.toml"
    before = sorted(p.name for p in tmp_path.iterdir())
    code, stderr = _cli("identify", RODLESS, log, "--out", out)
    assert code == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert str(log) in lines[0], lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert sorted(p.name for p in tmp_path.iterdir()) == before      # nothing written
    return lines[0]


def test_a_clean_rig_log_with_five_columns_passes_the_reader(tmp_path):
    from pneucascade.config import load_config
    from pneucascade.identify.logs import read_log

    path = tmp_path / "rig.csv"
    cols = _rig_log()
    cols["extra_column"] = np.zeros(cols["t_s"].size)   # ignored
    _write(path, cols)
    log = read_log(path, load_config(RODLESS))
    assert log.kind == "motion" and log.n == 3000 and log.delay_samples == 0
    assert np.array_equal(log.p1_Pa, cols["p1_Pa"])


def test_missing_column(tmp_path):
    cols = _rig_log()
    del cols["p2_Pa"]
    _write(tmp_path / "log.csv", cols)
    _expect_refusal(tmp_path, tmp_path / "log.csv", "line 2", "missing column p2_Pa")


@pytest.mark.parametrize("cell", ["nan", "", "abc"])
def test_nan_or_empty_cell(tmp_path, cell):
    _write(tmp_path / "log.csv", _rig_log(), {(100, "p1_Pa"): cell})
    _expect_refusal(tmp_path, tmp_path / "log.csv", "line 103", "column p1_Pa", "finite number")


def test_time_that_does_not_increase(tmp_path):
    cols = _rig_log()
    cols["t_s"][500] = cols["t_s"][499]
    _write(tmp_path / "log.csv", cols)
    _expect_refusal(tmp_path, tmp_path / "log.csv", "line 503", "column t_s", "must increase")


def test_irregular_sample_rate(tmp_path):
    cols = _rig_log()
    cols["t_s"][700:] += 0.0005                       # one step of 1.5 ms among 1 ms steps
    _write(tmp_path / "log.csv", cols)
    msg = _expect_refusal(tmp_path, tmp_path / "log.csv", "line 703", "irregular sample time", "tolerance 1 %")
    assert "0.0015" in msg


def test_pressures_in_bar(tmp_path):
    cols = _rig_log()
    cols["p1_Pa"] = cols["p1_Pa"] / 1e5
    _write(tmp_path / "log.csv", cols)
    _expect_refusal(tmp_path, tmp_path / "log.csv", "column p1_Pa", "looks like bar")


def test_gauge_pressures(tmp_path):
    cols = _rig_log()
    cols["p2_Pa"] = cols["p2_Pa"] - 101325.0 - 3.9e5     # gauge, and near 0 at its low points
    _write(tmp_path / "log.csv", cols)
    _expect_refusal(tmp_path, tmp_path / "log.csv", "column p2_Pa", "gauge")


def test_saturated_pressure_sensor(tmp_path):
    cols = _rig_log()
    top = float(np.max(cols["p1_Pa"])) + 1.0
    cols["p1_Pa"][1200:1260] = top                    # 60 readings stuck at the sensor's top
    _write(tmp_path / "log.csv", cols)
    _expect_refusal(tmp_path, tmp_path / "log.csv", "line 1203", "column p1_Pa", "saturated sensor", "60 readings")


def test_log_too_short_for_the_parameters(tmp_path):
    _write(tmp_path / "log.csv", _rig_log(n=1500))      # 1.5 s of motion: needs 2 s
    _expect_refusal(tmp_path, tmp_path / "log.csv", "rows", "too short for the motion parameters", "2 s")


def test_voltage_relative_to_neutral(tmp_path):
    cols = _rig_log()
    cols["valve_V"] = cols["valve_V"] - 5.0 - 0.5       # negative volts: not absolute
    _write(tmp_path / "log.csv", cols)
    _expect_refusal(tmp_path, tmp_path / "log.csv", "column valve_V", "must be in [0, 10] V")


def _plan(path, t, v):
    path.write_text("# a plan\nt_s,valve_V\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, v)))


@pytest.mark.parametrize("defect, words", [
    ("order", ("line 4", "column t_s", "must increase")),
    ("range", ("line 3", "column valve_V", "must be in [0, 10] V")),
    ("nan", ("line 5", "column valve_V", "finite number")),
    ("start", ("line 3", "must start at 0 s")),
])
def test_bad_plan_is_refused_without_writing_the_trace(tmp_path, defect, words):
    t = np.arange(100) * 1e-3
    v = np.full(100, 5.0)
    if defect == "order":
        t[1] = 0.0
    elif defect == "range":
        v[0] = 11.0
    elif defect == "start":
        t = t + 0.5
    plan = tmp_path / "plan.csv"
    _plan(plan, t, v)
    if defect == "nan":
        text = plan.read_text().splitlines()
        text[4] = "0.002,nan"
        plan.write_text("\n".join(text) + "\n")
    trace = tmp_path / "log.csv"
    code, stderr = _cli("simulate", RODLESS, "--open-loop", plan, "--trace", trace)
    assert code == 2 and len(stderr.strip().splitlines()) == 1, stderr
    assert str(plan) in stderr and all(w in stderr for w in words), stderr
    assert not trace.exists()


def test_blocked_position_outside_the_stroke_and_in_closed_loop(tmp_path):
    proc = run_cli("simulate", RODLESS, "--scenario", "pulse", "--set", "plant.blocked_position_m=0.0")
    assert proc.returncode == 2 and "plant.blocked_position_m" in proc.stderr and "--open-loop" in proc.stderr
    plan = tmp_path / "plan.csv"
    _plan(plan, np.arange(100) * 1e-3, np.full(100, 5.0))
    proc = run_cli("simulate", RODLESS, "--open-loop", plan, "--trace", tmp_path / "x.csv",
                   "--set", "plant.blocked_position_m=0.2")
    assert proc.returncode == 2 and "|s| < 0.15 m" in proc.stderr, proc.stderr
    assert not (tmp_path / "x.csv").exists()


def test_experiment_bad_kind_and_foreign_output(tmp_path):
    code, stderr = _cli("experiment", RODLESS, "--kind", "chirp", "--out", tmp_path / "p.csv")
    assert code == 2 and "--kind" in stderr and "valve, motion, closed-loop" in stderr
    mine = tmp_path / "mine.csv"
    mine.write_text("t,x\n1,2\n")
    code, stderr = _cli("experiment", RODLESS, "--kind", "valve", "--out", mine)
    assert code == 2 and "not a plan pneucascade wrote" in stderr
    assert mine.read_text() == "t,x\n1,2\n"
