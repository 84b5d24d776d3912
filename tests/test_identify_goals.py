"""Issue 13 item 8: identification goals on synthetic rig logs, for both cylinder configs.

The campaign, as a user runs it: ``experiment`` plans (valve, motion) -> the plans played open
loop on the testbed with sensor noise and quantisation on (the valve plan twice, piston blocked
at the two positions the plan names) -> ``identify`` from the logs and the *nominal* config ->
NEW.toml. The testbed carries deviations the identifier is never given (it reads only the logs
and CONFIG): friction x1.4, valve flow x0.85, dead volumes x1.5, 1.2 kg at the tip.

References, written independently here: the true values are the config's numbers times the
deviations; the true equivalent mass is ``m_moving + (J_arm + m_tip L^2) / r^2`` with the added
1.2 kg at the tip (docs/architecture.md, the rotary arm through a pulley). Thresholds are the
issue's. The pulse goals are the smooth-control issue's (tests/test_cosim_goals_smooth.py), on
the true plant with the controller designed from NEW.toml.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim.openloop import open_loop_run, read_plan
from pneucascade.cosim.run import simulate, with_overrides
from pneucascade.cosim.trace import write_trace
from pneucascade.identify.estimate import identify
from pneucascade.identify.experiments import blocked_positions_m, plan_text
from pneucascade.identify.logs import read_log
from pneucascade.identify.writer import new_config_text, replacements

from conftest import CONFIGS, shortfall
from test_cosim_goals_smooth import (PULSE_JUMP_MAX, PULSE_OVERSHOOT_MAX_PCT, PULSE_PLATEAU_TV_MAX_V_PER_S,
                                     PULSE_RISE_MAX_S, PULSE_SETTLING_MAX_S, PULSE_SSE_MAX_DEG,
                                     PULSE_TV_MAX_V_PER_S)

CONFIG_NAMES = ("paper_rodless", "paper_double_acting")
FRICTION, FLOW, DEAD, TIP_KG = 1.4, 0.85, 1.5, 1.2
DEVIATIONS = (f"plant.friction_scale={FRICTION!r}", f"plant.valve_flow_scale={FLOW!r}",
              f"plant.dead_volume_scale={DEAD!r}", f"plant.added_tip_mass_kg={TIP_KG!r}")
MOTION_S = 6.0        # one motion log: the first 70 % fits, the last 30 % validates


@lru_cache(maxsize=None)
def _campaign(config: str, folder: str):
    out = Path(folder)
    path = CONFIGS / f"{config}.toml"
    cfg = load_config(path)
    true_cfg = load_config(path, DEVIATIONS)
    (out / "valve.plan.csv").write_text(plan_text(cfg, "valve"))
    (out / "motion.plan.csv").write_text(plan_text(cfg, "motion", MOTION_S))
    logs = []
    for i, x in enumerate(blocked_positions_m(cfg)):
        c = load_config(path, DEVIATIONS + (f"plant.blocked_position_m={x!r}", f"simulation.seed={i}"))
        run = open_loop_run(c, read_plan(out / "valve.plan.csv", c), "valve.plan.csv")
        logs.append(write_trace(run, out / f"valve{i}.csv", 1.0, "rad"))
    c = load_config(path, DEVIATIONS + ("simulation.seed=7",))
    run = open_loop_run(c, read_plan(out / "motion.plan.csv", c), "motion.plan.csv")
    logs.append(write_trace(run, out / "motion.csv", 1.0, "rad"))
    ident = identify(cfg, [read_log(p, cfg) for p in logs])       # nominal config + logs only
    text = new_config_text(path.read_text(), replacements(cfg, ident))
    (out / "new.toml").write_text(text)
    for e in ident.estimates:                       # shown with pytest -s: the figures of the report
        print(f"{config}: {e.key} = {e.value:.6g} {e.unit} (std {e.std:.3g})")
    print(f"{config}: validation {ident.validation}")
    return cfg, true_cfg, ident, load_config(out / "new.toml"), text


class _Campaigns:
    """``campaigns[config]``: the campaign of one config, run on first use (so ``-k`` selects cost)."""

    def __init__(self, factory):
        self._factory = factory
        self._dirs: dict[str, str] = {}

    def __getitem__(self, config: str):
        if config not in self._dirs:
            self._dirs[config] = str(self._factory.mktemp(config))
        return _campaign(config, self._dirs[config])


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory):
    return _Campaigns(tmp_path_factory)


def _est(ident, key):
    e = {x.key: x for x in ident.estimates}[key]
    assert e.determined, (key, e.note)
    assert math.isfinite(e.std) and e.std > 0
    return e.value


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_valve_and_volumes_within_5_percent(campaigns, config):
    cfg, _, ident, _, _ = campaigns[config]
    truth_c = FLOW * cfg.valve.sonic_conductance_m3_per_s_Pa
    assert _est(ident, "valve.sonic_conductance_m3_per_s_Pa") == pytest.approx(truth_c, rel=0.05)
    assert _est(ident, "cylinder.dead_volume_1_m3") == pytest.approx(DEAD * cfg.cylinder.dead_volume_1_m3, rel=0.05)
    assert _est(ident, "cylinder.dead_volume_2_m3") == pytest.approx(DEAD * cfg.cylinder.dead_volume_2_m3, rel=0.05)
    # the plant's critical ratio was not deviated: the estimate must find the config's
    assert _est(ident, "valve.critical_pressure_ratio") == pytest.approx(cfg.valve.critical_pressure_ratio, rel=0.05)
    # nor the spool bandwidth (the issue names no threshold for it: the critical ratio's 5 %)
    assert _est(ident, "valve.spool_bandwidth_Hz") == pytest.approx(cfg.valve.spool_bandwidth_Hz, rel=0.05)


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_mass_and_friction(campaigns, config):
    cfg, _, ident, _, _ = campaigns[config]
    c, a, f = cfg.cylinder, cfg.arm, cfg.friction
    tip = cfg.load.tip_mass_kg + TIP_KG
    mass = c.moving_mass_kg + (a.inertia_kg_m2 + tip * a.tip_distance_m**2) / a.pulley_radius_m**2
    assert _est(ident, "equivalent_mass_kg") == pytest.approx(mass, rel=0.05)
    assert _est(ident, "friction.coulomb_N") == pytest.approx(FRICTION * f.coulomb_N, rel=0.10)
    assert _est(ident, "friction.viscous_N_s_per_m") == pytest.approx(FRICTION * f.viscous_N_s_per_m, rel=0.10)
    assert _est(ident, "friction.static_N") == pytest.approx(FRICTION * f.static_N, rel=0.25)
    # gravity as the model has it: (m_arm l_com + m_tip L) g sin(inclination), 9.80665 m/s^2
    moment = (a.mass_kg * a.com_distance_m + tip * a.tip_distance_m) * 9.80665 * math.sin(a.plane_inclination_rad)
    assert _est(ident, "gravity_moment_N_m") == pytest.approx(moment, rel=0.05)


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_stribeck_velocity_within_25_percent(campaigns, config):
    cfg, _, ident, _, _ = campaigns[config]
    vs = cfg.friction.stribeck_velocity_m_per_s                 # not deviated: the friction scale is on forces
    assert _est(ident, "friction.stribeck_velocity_m_per_s") == pytest.approx(vs, rel=0.25)


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_free_run_on_the_held_out_segment(campaigns, config):
    _, _, ident, _, _ = campaigns[config]
    v = ident.validation
    assert v["log"].endswith("motion.csv") and v["rows"][0] > 0          # the part the fit did not see
    assert v["rms_position_deg"] <= 0.5


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_new_toml_keeps_the_users_lines_and_names_its_sources(campaigns, config):
    cfg, _, ident, new_cfg, text = campaigns[config]
    old = (CONFIGS / f"{config}.toml").read_text().splitlines()
    new = text.splitlines()
    assert len(new) == len(old)
    changed = [(o, n) for o, n in zip(old, new) if o != n]
    keys = {n.split("=")[0].strip() for _, n in changed}
    assert keys == {"sonic_conductance_m3_per_s_Pa", "leakage_conductance_m3_per_s_Pa", "critical_pressure_ratio",
                    "dead_volume_1_m3", "dead_volume_2_m3", "tip_mass_kg", "coulomb_N", "static_N",
                    "viscous_N_s_per_m", "stribeck_velocity_m_per_s", "friction_feedforward_N", "spool_bandwidth_Hz"}
    for _, n in changed:
        assert re.search(r"# (identified|scaled with the identified)", n), n
        if n.startswith(("coulomb_N", "dead_volume_1_m3", "sonic_conductance")):
            assert "identified from valve0.csv, valve1.csv" in n or "identified from motion.csv" in n, n
            assert " std " in n, n
    e = {x.key: x for x in ident.estimates}
    assert new_cfg.friction.coulomb_N == pytest.approx(e["friction.coulomb_N"].value, rel=1e-5)
    assert new_cfg.cylinder.dead_volume_1_m3 == pytest.approx(e["cylinder.dead_volume_1_m3"].value, rel=1e-5)


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_identified_model_runs_free_through_the_measured_pressures(campaigns, config):
    """What ``--plot`` draws (identify/plots.py): the identified model run free from each log's
    first sample, driven by the logged voltage (piston clamped for a blocked log). Its pressures
    follow the measured ones within 3 times the sensors' noise (``sensors.pressure_noise_std_Pa``,
    150 Pa) in RMS, where the config's own values (theta = 1) miss by more than 10 kPa."""
    from pneucascade.identify.estimate import free_run

    cfg, _, ident, _, _ = campaigns[config]
    folder = Path(campaigns._dirs[config])
    noise = cfg.sensors.pressure_noise_std_Pa
    for name in ("valve0.csv", "valve1.csv", "motion.csv"):
        log = read_log(folder / name, cfg)
        for theta, lo, hi in ((ident.theta, 0.0, 3.0 * noise), (np.ones(ident.theta.size), 1e4, np.inf)):
            x = free_run(cfg, log, slice(0, log.n), theta)
            for sim, meas in ((x[1], log.p1_Pa), (x[2], log.p2_Pa)):
                assert lo <= float(np.sqrt(np.mean((sim - meas) ** 2))) <= hi, (name, theta)


def _pulse_on_true_plant(config, campaigns):
    _, true_cfg, _, new_cfg, _ = campaigns[config]
    run = simulate(new_cfg, "pulse", plant_cfg=true_cfg)
    assert run.controller_impl == "generated-c" and run.result.engine == "c"
    return run.metrics


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_controller_from_new_toml_meets_the_pulse_goals_on_the_true_plant(campaigns, config):
    m = _pulse_on_true_plant(config, campaigns)
    assert m.rise_time_s <= PULSE_RISE_MAX_S
    assert m.settling_time_s <= PULSE_SETTLING_MAX_S
    assert m.steady_state_error_deg <= PULSE_SSE_MAX_DEG
    assert m.overshoot_pct <= PULSE_OVERSHOOT_MAX_PCT
    assert m.valve_total_variation_V_per_s <= PULSE_TV_MAX_V_PER_S


_PLATEAU_SHORT = shortfall(
    "plateau valve total variation of the controller from NEW.toml on the true plant: 30.6 / 11.1 V/s, "
    "rodless / double-acting, measured 2026-12-22 (goal 10 V/s; overshoot 4.5 / 3.8 % meets its 5 %). The "
    "rodless design ships without rest gains and misses the same cell on its own plant; the double-acting one "
    "ships them, meets it on its own plant (7.8 V/s) and was 19.0 V/s here without them "
    "(tests/test_cosim_goals_smooth.py, docs/design-notes.md section 9, rung 23)")


@pytest.mark.parametrize("config", [pytest.param(c, marks=_PLATEAU_SHORT) for c in CONFIG_NAMES])
def test_controller_from_new_toml_has_a_quiet_plateau_on_the_true_plant(campaigns, config):
    m = _pulse_on_true_plant(config, campaigns)
    assert m.plateau_valve_total_variation_V_per_s <= PULSE_PLATEAU_TV_MAX_V_PER_S


_JUMPS_SHORT = shortfall(
    "double-acting: valve jumps > 1 V on 1.09 % of the samples (goal 1 %; 1.21 % before its rest gains; "
    "rise, settling and sse meet their goals), measured 2026-12-22; on 2026-12-21, with the load fit's soft "
    "velocity continuity and the spool bandwidth identified (1.01 % before the bandwidth, 1.80 % on 2026-12-18); "
    "the shipped config on its own plant has 0.62 %; the rodless controller from NEW.toml meets the goal (0.88 %)")


@pytest.mark.parametrize("config", ["paper_rodless", pytest.param("paper_double_acting", marks=_JUMPS_SHORT)])
def test_controller_from_new_toml_has_few_valve_jumps_on_the_true_plant(campaigns, config):
    assert _pulse_on_true_plant(config, campaigns).valve_jump_fraction <= PULSE_JUMP_MAX


def test_plant_cfg_is_the_plant(campaigns):
    """simulate(plant_cfg=...) runs the given plant: the same design on the nominal and on the true
    plant gives different trajectories (a check that the true plant is not ignored)."""
    cfg, true_cfg, _, _, _ = campaigns["paper_rodless"]
    a = simulate(cfg, "pulse").result.theta
    b = simulate(cfg, "pulse", plant_cfg=true_cfg).result.theta
    c = simulate(with_overrides(cfg, DEVIATIONS, "--set"), "pulse").result.theta
    assert abs(a - b).max() > 1e-3 and abs(b - c).max() == 0.0
