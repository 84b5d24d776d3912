"""``pneucascade tune`` (cosim/space.py, cosim/goals.py, cosim/tune.py): SPACE.toml checks, the
example campaign of docs/campaigns.md run scaled down, resumption after a kill, recorded
failures, the goal matrix against ``simulate`` and the issue's thresholds, the Pareto set and the
Latin hypercube checked independently.
"""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
import tomllib

import numpy as np
import pytest

from pneucascade.cli import main
from pneucascade.config import load_config
from pneucascade.cosim import goals
from pneucascade.cosim.space import load_space

from conftest import CONFIGS, REPO

RODLESS = CONFIGS / "paper_rodless.toml"


def _docs_space() -> str:
    text = (REPO / "docs" / "campaigns.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", text, re.S)
    assert len(blocks) == 1
    return blocks[0]


def _tune(capsys, *args) -> tuple[int, str, str]:
    code = main(["tune", str(RODLESS), *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


# --- SPACE.toml mistakes: one line naming the key, exit 2, nothing written

BAD_SPACES = [
    ('"cylinder.bore_m" = { low = 0.02, high = 0.04 }', "cylinder.bore_m", "not a design key"),
    ('"plant.friction_scale" = { low = 0.5, high = 2.0 }', "plant.friction_scale", "not a design key"),
    ('"controller.gpc.no_such" = { low = 1.0, high = 2.0 }', "controller.gpc.no_such", "not a key of the config"),
    ('"controller.gpc.lambda" = { low = 1e-6, high = 1e-9, scale = "log" }', "controller.gpc.lambda", "empty range"),
    ('"controller.gpc.lambda" = { low = 1e-8, high = 1e-8 }', "controller.gpc.lambda", "empty range"),
    ('"controller.gpc.lambda" = { low = -1.0, high = 1e-6 }', "controller.gpc.lambda", "schema: must be >= 0"),
    ('"controller.gpc.lambda" = { low = 0.0, high = 1e-6, scale = "log" }', "controller.gpc.lambda.low", "log scale"),
    ('"controller.hinf.region[0].radius" = { low = 0.0, high = 20.0 }', "controller.hinf.region[0].radius",
     "must be > 0"),
    ('"controller.gpc.N2" = { low = 10, high = 2000, integer = true }', "controller.gpc.N2", "must be in [1, 1000]"),
    ('"controller.gpc.N2" = { low = 10, high = 60 }', "controller.gpc.N2", "integer = true"),
    ('"controller.gpc.lambda" = { low = 1e-9, high = 1e-6, integer = true }', "controller.gpc.lambda.integer",
     "integer key"),
    ('"controller.gpc.lambda" = { low = 1e-9, high = 1e-6, scale = "cubic" }', "controller.gpc.lambda.scale",
     '"linear" or "log"'),
    ('"controller.linearization" = { choices = ["paper_fit", "exact"] }', "controller.linearization",
     "'paper_fit', 'piecewise'"),
    ('"controller.gpc" = { low = 1.0, high = 2.0 }', "controller.gpc", "is a table"),
    ('"controller.gpc.lambda" = { low = 1e-9 }', "controller.gpc.lambda.high", "missing"),
]


@pytest.mark.parametrize("line, key, fragment", BAD_SPACES)
def test_bad_space_is_one_line_and_exit_2(tmp_path, capsys, line, key, fragment):
    space = tmp_path / "space.toml"
    space.write_text(f"[space]\n{line}\n")
    out = tmp_path / "out"
    code, stdout, stderr = _tune(capsys, "--space", space, "--out", out, "--budget", "1")
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert f"{space}: {key}:" in lines[0] and fragment in lines[0], lines[0]
    assert not out.exists()                     # refused before any work


def test_space_without_table_is_refused(tmp_path, capsys):
    space = tmp_path / "space.toml"
    space.write_text("[other]\nx = 1\n")
    code, _, err = _tune(capsys, "--space", space, "--out", tmp_path / "o")
    assert code == 2 and "unknown table" in err and len(err.strip().splitlines()) == 1


def test_dims_map_the_unit_interval(tmp_path):
    cfg = load_config(RODLESS)
    path = tmp_path / "space.toml"
    path.write_text(_docs_space())
    space = load_space(path, cfg)
    dims = {d.key: d for d in space.dims}
    lam = dims["controller.gpc.lambda"]
    assert lam.value(0.0) == pytest.approx(1e-9) and lam.value(0.5) == pytest.approx(math.sqrt(1e-9 * 1e-6))
    n2 = dims["controller.gpc.N2"]
    values = [n2.value(u) for u in np.linspace(0, 1, 3101)]
    assert set(values) == set(range(50, 81))     # every integer reached, none outside, ends included
    ch = dims["controller.linearization"]
    assert [ch.value(u) for u in (0.0, 0.49, 0.5, 0.999)] == ["paper_fit", "paper_fit", "piecewise", "piecewise"]


# --- the example of docs/campaigns.md, scaled down; resumption

@pytest.fixture(scope="module")
def example(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tune")
    space = tmp / "space.toml"
    space.write_text(_docs_space())
    out = tmp / "run"
    code = main(["tune", str(RODLESS), "--space", str(space), "--samples", "2", "--budget", "3", "--jobs", "1",
                 "--seed", "4", "--out", str(out)])
    return code, space, out


def _read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_docs_example_runs_scaled_down(example):
    code, space, out = example
    assert code == 0
    rows = _read(out / "results.csv")
    summaries = [r for r in rows if r["row"] == "candidate"]
    assert sorted(int(r["candidate"]) for r in summaries) == [0, 1, 2]
    for s in summaries:
        samples = [r for r in rows if r["key"] == s["key"] and r["row"].startswith("sample-")]
        assert s["status"] != "ok" or len(samples) == 2
        if s["status"] == "ok":          # the summary's robustness is the worst sample precision
            assert float(s["samples_precision_deg"]) == max(float(r["precision_deg"]) for r in samples)
            missed = {g.name for g in goals.GOALS if not (float(s[g.name]) < g.limit if g.strict
                                                            else float(s[g.name]) <= g.limit)}
            assert set(filter(None, s["misses"].split(";"))) == missed
        else:
            assert s["reason"]
    best = tomllib.loads((out / "best.toml").read_text())["best"]
    ok = [s for s in summaries if s["status"] == "ok"]
    assert best["found"] == bool(ok)
    if ok:
        fewest = min(len(list(filter(None, s["misses"].split(";")))) for s in ok)
        assert len(best["misses"]) == fewest
        assert set(best["values"]) == set(load_space(space, load_config(RODLESS)).keys)
    pareto = _read(out / "pareto.csv")
    assert 1 <= len(pareto) <= len(ok) or not ok


def test_resume_after_a_kill_runs_only_the_missing_candidates(example, tmp_path, capsys):
    code, space, out = example
    assert code == 0
    full = (out / "results.csv").read_text()
    copy = tmp_path / "resumed"
    shutil.copytree(out, copy)
    for name in ("pareto.csv", "best.toml"):
        (copy / name).unlink()
    # as if killed while writing the third candidate: its rows are gone and a line is torn
    lines = full.splitlines(keepends=True)
    last_key = lines[-1].split(",")[0]
    kept = [ln for ln in lines if not ln.startswith(last_key + ",")]
    (copy / "results.csv").write_text("".join(kept) + lines[-1][:25])
    code2, stdout, _ = _tune(capsys, "--space", space, "--samples", "2", "--budget", "3", "--jobs", "1", "--seed", "4",
                             "--out", copy, "--json")
    assert code2 == 0
    summary = json.loads(stdout)
    assert summary["resumed"] == 2 and summary["candidates"] == 3
    assert sorted((copy / "results.csv").read_text().splitlines()) == sorted(full.splitlines())
    assert (copy / "pareto.csv").read_text() == (out / "pareto.csv").read_text()
    assert (copy / "best.toml").read_text() == (out / "best.toml").read_text()


def test_another_campaign_in_the_same_folder_is_refused(example, capsys):
    _, space, out = example
    before = (out / "results.csv").read_text()
    code, _, err = _tune(capsys, "--space", space, "--samples", "2", "--budget", "3", "--seed", "5", "--out", out)
    assert code == 2 and "seed" in err and len(err.strip().splitlines()) == 1
    assert (out / "results.csv").read_text() == before


def test_a_foreign_results_file_is_left_alone(tmp_path, capsys, example):
    _, space, _ = example
    (tmp_path / "results.csv").write_text("mine\n")
    code, _, err = _tune(capsys, "--space", space, "--out", tmp_path, "--budget", "1")
    assert code == 2 and "left alone" in err
    assert (tmp_path / "results.csv").read_text() == "mine\n"


def test_synthesis_failures_are_recorded_and_the_search_goes_on(tmp_path, capsys):
    space = tmp_path / "space.toml"
    # an optimal H-infinity level above 1e-3 is refused by the synthesis (gamma_max), for every candidate;
    # Nu above N2 on some candidates is a cross-key constraint (recorded as invalid)
    space.write_text('[space]\n"controller.hinf.gamma_max" = { low = 1e-4, high = 1e-3, scale = "log" }\n'
                     '"controller.gpc.Nu" = { low = 40, high = 60, integer = true }\n')
    out = tmp_path / "out"
    code, stdout, _ = _tune(capsys, "--space", space, "--samples", "1", "--budget", "4", "--jobs", "1", "--out", out,
                            "--json")
    assert code == 0
    rows = [r for r in _read(out / "results.csv") if r["row"] == "candidate"]
    assert len(rows) == 4 and all(r["status"] in ("synthesis-failed", "invalid") for r in rows)
    for r in rows:
        nu = int(r["controller.gpc.Nu"])
        if nu > 50:                                  # N2 = 50 in the shipped config
            assert r["status"] == "invalid" and "Nu" in r["reason"]
        else:
            assert r["status"] == "synthesis-failed" and "gamma" in r["reason"].lower()
    assert tomllib.loads((out / "best.toml").read_text())["best"]["found"] is False
    assert json.loads(stdout)["ok"] == 0


# --- the goal matrix, checked against the issue's table and against `simulate`

def test_goal_thresholds_are_the_issue_10_table():
    import test_cosim_goals_smooth as t   # the issue-10 goal tests, written independently

    want = {"pulse_rise_time_s": t.PULSE_RISE_MAX_S, "pulse_settling_time_s": t.PULSE_SETTLING_MAX_S,
            "pulse_overshoot_pct": t.PULSE_OVERSHOOT_MAX_PCT, "pulse_sse_deg": t.PULSE_SSE_MAX_DEG,
            "pulse_valve_tv_V_per_s": t.PULSE_TV_MAX_V_PER_S, "pulse_jump_fraction": t.PULSE_JUMP_MAX,
            "pulse_plateau_tv_V_per_s": t.PULSE_PLATEAU_TV_MAX_V_PER_S,
            "told_overshoot_pct": t.TOLD_OVERSHOOT_MAX_PCT, "told_settling_time_s": t.TOLD_SETTLING_MAX_S,
            "told_sse_deg": t.TOLD_SSE_MAX_DEG, "told_valve_tv_V_per_s": t.TOLD_TV_MAX_V_PER_S,
            "told_jump_fraction": t.TOLD_JUMP_MAX, "untold_overshoot_pct": t.UNTOLD_OVERSHOOT_MAX_PCT,
            "untold_settling_time_s": t.UNTOLD_SETTLING_MAX_S, "untold_sse_deg": t.UNTOLD_SSE_MAX_DEG,
            "samples_precision_deg": 1.0}                      # paper, section IV: "better than 1 deg"
    assert {g.name: g.limit for g in goals.GOALS} == want
    assert goals.TOLD_PAYLOADS_KG == t.TOLD_PAYLOADS_KG
    assert (0.0,) + goals.UNTOLD_PAYLOADS_KG == t.UNTOLD_PAYLOADS_KG


def test_goal_runs_equal_simulate():
    from pneucascade.cosim.robustness import prepare
    from pneucascade.cosim.run import simulate, with_overrides

    cfg = load_config(RODLESS)
    ctx = prepare(cfg)
    fields = ("overshoot_pct", "settling_time_s", "steady_state_error_deg", "valve_total_variation_V_per_s")
    pairs = [(goals.run_metrics(ctx)[0], simulate(cfg, "pulse").metrics),
             (goals.run_metrics(ctx, payload_kg=2.0)[0], simulate(cfg, "pulse", payload_kg=2.0).metrics),
             (goals.run_metrics(ctx, untold_kg=3.0)[0],
              simulate(with_overrides(cfg, ("plant.added_tip_mass_kg=3.0",), "--set"), "pulse").metrics)]
    for mine, ref in pairs:
        assert [getattr(mine, f) for f in fields] == [getattr(ref, f) for f in fields]


def test_pareto_front_against_brute_force():
    rng = np.random.default_rng(2)
    pts = [tuple(p) for p in np.round(rng.uniform(size=(60, 3)), 1)]   # rounded: ties and duplicates
    front = set(goals.pareto_front(pts))
    # independent definition: i is kept iff no j is <= everywhere and differs somewhere
    for i, a in enumerate(pts):
        beaten = any(np.all(np.array(b) <= a) and b != a for b in pts)
        assert (i in front) == (not beaten)


def test_latin_hypercube_stratifies_every_key():
    from scipy.stats import qmc

    n, d = 17, 5
    u = qmc.LatinHypercube(d=d, rng=np.random.default_rng([3, 0])).random(n)
    for k in range(d):   # written here from the definition: one point per stratum [i/n, (i+1)/n)
        assert sorted(np.floor(u[:, k] * n).astype(int)) == list(range(n))


@pytest.mark.parametrize("args, fragment", [(("--budget", "0"), "--budget"), (("--samples", "-1"), "--samples"),
                                            (("--seed", "-2"), "--seed"), (("--jobs", "0"), "--jobs"),
                                            (("--scheduler", "nohost"), "--scheduler")])
def test_bad_arguments_are_one_line(tmp_path, capsys, args, fragment):
    space = tmp_path / "space.toml"
    space.write_text('[space]\n"controller.gpc.lambda" = { low = 1e-9, high = 1e-6, scale = "log" }\n')
    code, _, err = _tune(capsys, "--space", space, "--out", tmp_path / "o", *args)
    assert code == 2 and len(err.strip().splitlines()) == 1 and fragment in err
    assert not (tmp_path / "o").exists()
