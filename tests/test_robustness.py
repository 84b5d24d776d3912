"""Monte-Carlo robustness (cosim/robustness.py, ``pneucascade robustness``): sampling, the wiring
of each sample into the testbed, agreement with ``simulate``, determinism across processes, the
CLI and its bad arguments. Small sample counts only: the 1000-sample timing is a benchmark
(benchmarks/bench_robustness.py).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim import robustness as rb

from conftest import CONFIGS, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"


@pytest.fixture(scope="module")
def cfg():
    return load_config(RODLESS)


@pytest.fixture(scope="module")
def ctx(cfg):
    return rb.prepare(cfg)


def nominal_sample(cfg) -> rb.Sample:
    return rb.Sample(index=0, tip_mass_kg=0.0, supply_offset_Pa=0.0, friction_scale=1.0, valve_flow_scale=1.0,
                     dead_volume_scale=1.0, noise_scale=1.0, noise_seed=cfg.simulation.seed)


def test_samples_are_reproducible_and_within_the_ranges() -> None:
    a, b = rb.draw_samples(2000, seed=3), rb.draw_samples(2000, seed=3)
    assert a == b and a != rb.draw_samples(2000, seed=4)
    r = rb.RANGES
    for name, (lo, hi) in [("tip_mass_kg", r.tip_mass_kg), ("supply_offset_Pa", r.supply_offset_Pa),
                           ("friction_scale", r.friction_scale), ("valve_flow_scale", r.valve_flow_scale),
                           ("dead_volume_scale", r.dead_volume_scale), ("noise_scale", r.noise_scale)]:
        v = np.array([getattr(s, name) for s in a])
        assert v.min() >= lo and v.max() <= hi, name
        # the ranges are covered, not a corner of them: both tenths of the range are hit
        assert v.min() < lo + 0.1 * (hi - lo) and v.max() > hi - 0.1 * (hi - lo), name
    # friction is log-uniform on [0.5, 2]: its median is the geometric centre 1
    assert np.median([s.friction_scale for s in a]) == pytest.approx(1.0, abs=0.06)
    assert len({s.noise_seed for s in a}) > 1990


def test_parameter_vector_follows_the_model_order(cfg, ctx) -> None:
    s = dataclasses.replace(nominal_sample(cfg), tip_mass_kg=2.5, supply_offset_Pa=-4e4, friction_scale=1.7,
                            valve_flow_scale=0.9, dead_volume_scale=1.2)
    p = dict(zip(ctx.model.sim_parameter_names, rb.parameter_vector(ctx, s)))
    # model/cylinder.py SIM_PARAMETERS: tip mass, supply absolute, friction, valve flow, dead volume scales
    assert p == {"added_tip_mass_kg": 2.5, "supply_pressure_Pa": cfg.supply.pressure_Pa - 4e4,
                 "friction_scale": 1.7, "valve_flow_scale": 0.9, "dead_volume_scale": 1.2}
    assert np.array_equal(rb.parameter_vector(ctx, nominal_sample(cfg)), ctx.model.sim_nominal_parameters)


def test_nominal_sample_reproduces_simulate(cfg, ctx) -> None:
    """Independent path: cosim.run.simulate (the `simulate` command) of the same pulse."""
    from pneucascade.cosim.run import simulate

    ref = simulate(cfg, "pulse").metrics
    got = rb.run_sample(ctx, nominal_sample(cfg))
    assert got.error is None
    assert got.steady_state_error_deg == ref.steady_state_error_deg
    assert got.limit_cycle_deg == ref.limit_cycle_deg
    assert got.rms_error_deg == ref.rms_error_deg
    # the precision bounds the steady-state error and the limit cycle of the same windows
    assert got.precision_deg >= max(got.steady_state_error_deg, got.limit_cycle_deg)


def test_each_perturbation_reaches_the_testbed(cfg, ctx) -> None:
    base = rb.run_sample(ctx, nominal_sample(cfg))
    for change in ({"tip_mass_kg": 5.0}, {"supply_offset_Pa": -1e5}, {"friction_scale": 2.0},
                   {"valve_flow_scale": 0.8}, {"dead_volume_scale": 1.3}, {"noise_scale": 0.0}):
        r = rb.run_sample(ctx, dataclasses.replace(nominal_sample(cfg), **change))
        assert r.error is None
        assert r.rms_error_deg != base.rms_error_deg, change


def test_precision_metric_on_a_known_signal() -> None:
    t = np.arange(0, 4.0, 0.005)
    ref = np.where(t >= 1.0, 0.2, 0.0)
    theta = ref + np.where(t > 3.6, math.radians(0.7), 0.0)   # 0.7 deg off in the last window only
    assert rb.precision_deg(t, ref, theta, [1.0]) == pytest.approx(0.7)
    assert rb.precision_deg(t, ref, ref, [1.0]) == 0.0
    # with a preview of 0.25 s the first plateau's window ends 0.25 s before the next change at 2 s
    ref2 = np.where(t >= 2.0, 0.0, ref)
    theta2 = ref2 + np.where((t > 1.6) & (t < 1.75), math.radians(0.3), 0.0) + np.where((t > 1.8) & (t < 2.2), math.radians(2.0), 0.0)
    assert rb.precision_deg(t, ref2, theta2, [1.0, 2.0], preview_s=0.25) == pytest.approx(0.3)


def test_parallel_equals_serial(cfg) -> None:
    serial = rb.run_robustness(cfg, 6, seed=11, jobs=1)
    parallel = rb.run_robustness(cfg, 6, seed=11, jobs=2)
    assert [r.precision_deg for r in serial.results] == [r.precision_deg for r in parallel.results]
    assert [r.sample for r in parallel.results] == rb.draw_samples(6, 11)
    assert 0.0 <= parallel.fraction_meeting_goal <= 1.0
    assert parallel.fraction_meeting_goal == sum(r.precision_deg < rb.GOAL_DEG for r in parallel.results) / 6


def test_cli_json_out_and_progress(tmp_path) -> None:
    proc = run_cli("robustness", RODLESS, "--samples", "4", "--jobs", "2", "--seed", "5", "--json",
                   "--out", tmp_path / "rob")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["samples"] == 4 and summary["goal_deg"] == 1.0 and summary["scenario"] == "pulse"
    assert 0.0 <= summary["fraction_meeting_goal"] <= 1.0
    assert "4/4 100%" in proc.stderr  # the progress bar
    png = tmp_path / "rob" / "paper_rodless_robustness.png"
    data = json.loads((tmp_path / "rob" / "paper_rodless_robustness.json").read_text())
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data["results"]) == 4 and data["fraction_meeting_goal"] == summary["fraction_meeting_goal"]
    assert sorted(p.name for p in (tmp_path / "rob").iterdir()) == ["paper_rodless_robustness.json", png.name]


@pytest.mark.parametrize(("args", "fragment"), [
    (("--samples", "0"), "--samples"), (("--samples", "-3"), "--samples"),
    (("--samples", "2", "--jobs", "-1"), "--jobs"), (("--samples", "2", "--jobs", "0"), "--jobs"),
    (("--samples", "2", "--seed", "-1"), "--seed"),
    (("--samples", "many"), "invalid int value"),
])
def test_cli_bad_arguments(args, fragment) -> None:
    proc = run_cli("robustness", RODLESS, *args)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and fragment in proc.stderr, proc.stderr


def test_cli_out_is_a_file(tmp_path) -> None:
    target = tmp_path / "f.txt"
    target.write_text("keep\n")
    proc = run_cli("robustness", RODLESS, "--samples", "2", "--out", target)
    assert proc.returncode == 2 and "existing file" in proc.stderr and "Traceback" not in proc.stderr
    assert target.read_text() == "keep\n" and sorted(p.name for p in tmp_path.iterdir()) == ["f.txt"]


def test_report_section_has_the_histogram(cfg, tmp_path) -> None:
    html = rb.report_section(cfg, 3, tmp_path, jobs=1)
    assert "paper_rodless_robustness.png" in html and "meet the paper" in html
    assert (tmp_path / "paper_rodless_robustness.png").read_bytes()[:4] == b"\x89PNG"
