"""The model-based plausibility check of the generated C (issue 16, item 3): UNAME_STATUS_SENSOR_FAULT.

References: the check's definition (docs/firmware.md, "Faults"; K and the thresholds read from the
config file itself), the Python reference controller (codegen/reference.py, an independent float64
implementation of the same algorithm) for every status sequence, and scipy.signal for the spool's
time constant. The no-false-alarm test runs the committed generated C in the co-simulation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneucascade.codegen.ctypes_binding import Controller
from pneucascade.codegen.reference import ReferenceController
from pneucascade.codegen.spec import (STATUS_GPC_RAN, STATUS_POSITION_PREDICTED, STATUS_PRESSURE_PREDICTED, STATUS_SATURATED,
                                     STATUS_SENSOR_FAULT)
from pneucascade.config import load_config
from pneucascade.cosim.cascade import design, generated_dir, shared_library
from pneucascade.cosim.robustness import run_robustness
from pneucascade.cosim.loop import angle_to_load
from pneucascade.cosim.run import simulate, with_overrides
from pneucascade.cosim.scenarios import SCENARIO_NAMES

from conftest import CONFIGS, require_tool, run_cli

NAMES = ("paper_rodless", "paper_double_acting")
DURATION = 1.0       # s of the pulse recorded: the edge at 0.5 s and the start of the plateau
QUIET = 900          # the call at 0.9 s, on the plateau, where the check compares


@pytest.mark.parametrize("name", NAMES)
def test_no_false_alarm_on_the_nominal_scenarios_the_load_sweep_and_robustness_samples(name):
    cfg = load_config(CONFIGS / f"{name}.toml")
    alarms = []
    for sc in SCENARIO_NAMES:
        if int(np.bitwise_or.reduce(simulate(cfg, sc).result.status)) & STATUS_SENSOR_FAULT:
            alarms.append(sc)
    for m in (1.0, 2.0, 3.0, 4.0, 5.0):       # the load sweep of the report: told and untold payloads
        if int(np.bitwise_or.reduce(simulate(cfg, "pulse", payload_kg=m).result.status)) & STATUS_SENSOR_FAULT:
            alarms.append(f"told {m} kg")
        untold = with_overrides(cfg, (f"plant.added_tip_mass_kg={m}",), "test")
        if int(np.bitwise_or.reduce(simulate(untold, "pulse").result.status)) & STATUS_SENSOR_FAULT:
            alarms.append(f"untold {m} kg")
    rb = run_robustness(cfg, 24, seed=0, jobs=1)   # docs/firmware.md: 200 samples measured, none
    assert all(r.error is None for r in rb.results)
    alarms += [f"robustness sample {r.sample.index}" for r in rb.results if r.status_or & STATUS_SENSOR_FAULT]
    assert alarms == []


@pytest.fixture(scope="module", params=NAMES)
def rig(request):
    """The committed float C of a config, its spec and plant, and what it saw in the co-simulation
    (the pulse's first second: encoder, pressure readings and the preview window of every call)."""
    require_tool("gcc")
    cfg = load_config(CONFIGS / f"{request.param}.toml")
    plant, _, spec = design(cfg)
    gen, manifest, committed = generated_dir(cfg)
    assert committed
    lib = shared_library(gen, "float")
    run = simulate(cfg, "pulse", duration_s=DURATION)
    r = run.result
    n, m, h = len(r.t), spec.inner_rate_multiple, spec.horizon
    t_ext = np.arange(n + m * (h + 1)) * spec.step_period_s      # cosim/cascade.py: ref[i] = w(t + (i+1) m TS)
    ref_ext = run.scenario.reference(t_ext) * angle_to_load(cfg)
    rec = {"position": r.theta_measured * angle_to_load(cfg), "p1": r.p1_measured, "p2": r.p2_measured,
           "ref": [ref_ext[k + m: k + m * (h + 1): m] for k in range(n)], "volts": r.volts}
    return cfg, spec, plant, (lambda: Controller(lib, manifest, "float")), rec


def _drive(rig, p1_add=None, pos_add=None, reset_at=None, p1_hold=None, pos_hold=None):
    """Replay the recording (perturbed) into the C and the reference; (volts, statuses) of each.
    ``p1_hold``, ``pos_hold``: (k0, k1), the reading frozen at its value of call k0 - 1 over [k0, k1)."""
    _, spec, plant, make, rec = rig
    c, r = make(), ReferenceController(spec, plant)
    c.init()
    out = {"c": ([], []), "ref": ([], [])}
    for k in range(len(rec["position"])):
        kp1 = p1_hold[0] - 1 if p1_hold is not None and p1_hold[0] <= k < p1_hold[1] else k
        kpos = pos_hold[0] - 1 if pos_hold is not None and pos_hold[0] <= k < pos_hold[1] else k
        pos, p1 = float(rec["position"][kpos]), float(rec["p1"][kp1])
        if p1_add is not None:
            p1 += p1_add[k]
        if pos_add is not None:
            pos += pos_add[k]
        row = [float(np.float32(v)) for v in (pos, p1, rec["p2"][k])]
        ref = np.asarray(rec["ref"][k], dtype=np.float32).astype(float)
        if k == 0 or reset_at == k:
            c.reset(row[0])
            r.reset(row[0])
        v, _, _, st = c.step(*row, ref)
        o = r.step(*row, ref)
        out["c"][0].append(v), out["c"][1].append(st)
        out["ref"][0].append(o.valve_voltage), out["ref"][1].append(o.status)
    return {k: (np.array(v), np.array(s, dtype=int)) for k, (v, s) in out.items()}


def test_the_clean_recording_is_plausible_and_checked(rig):
    _, spec, _, make, rec = rig
    runs = _drive(rig)
    # the replay is what ran in the loop (the reset at call 0 is the loop's), bit for bit
    np.testing.assert_array_equal(runs["c"][0], rec["volts"])
    assert not np.any(runs["c"][1] & STATUS_SENSOR_FAULT) and not np.any(runs["ref"][1] & STATUS_SENSOR_FAULT)
    # premise of the tests below: at QUIET the check compares y and the position (res_skip 0) in the C
    c = make()
    c.init()
    c.reset(float(np.float32(rec["position"][0])))
    for k in range(QUIET):
        c.step(*[float(np.float32(v)) for v in (rec["position"][k], rec["p1"][k], rec["p2"][k])],
               np.asarray(rec["ref"][k], dtype=np.float32).astype(float))
    assert c.state.res_skip == 0


def test_an_implausible_pressure_change_latches_after_k_calls_until_reset(rig):
    cfg, spec, _, _, rec = rig
    n = len(rec["position"])
    k_cfg = cfg.codegen.plausibility_samples
    # a drift of 2.5x the absolute threshold per call (in Pa of p1; y = p1 - p2 or A1 p1 - A2 p2)
    per_call = 2.5 * cfg.codegen.plausibility_dy_threshold / (1.0 if spec.y_c1 == 1.0 else spec.y_c1)
    drift = np.where(np.arange(n) >= QUIET, (np.arange(n) - QUIET + 1) * per_call, 0.0)
    drift = np.minimum(drift, 6.0e5)      # stays in range: p1 + 6 bar is below pressure_max_Pa (15 bar)
    runs = _drive(rig, p1_add=drift)
    st = runs["c"][1]
    first = int(np.nonzero(st & STATUS_SENSOR_FAULT)[0][0])
    assert first == QUIET + k_cfg - 1                       # the K-th implausible call in a row
    assert np.all(st[first:] == STATUS_SENSOR_FAULT)       # latched, alone, even once the drift stops
    assert np.all(runs["c"][0][first:] == cfg.valve.neutral_voltage_V)
    np.testing.assert_array_equal(runs["ref"][1], st)      # the reference takes the same decisions
    # reset clears the latch: the clean recording from there on is accepted again
    again = _drive(rig, p1_add=np.where(np.arange(n) < 950, drift, 0.0), reset_at=950)
    assert again["c"][1][949] == STATUS_SENSOR_FAULT and not np.any(again["c"][1][950:] & STATUS_SENSOR_FAULT)


def test_a_position_step_is_rejected_in_the_same_call_and_not_latched(rig):
    cfg, spec, _, _, rec = rig
    n = len(rec["position"])
    glitch = np.zeros(n)
    glitch[QUIET] = 0.01 if spec.load_unit == "rad" else 0.01 * spec.s_per_load   # 0.01 rad, the glitch
    runs = _drive(rig, pos_add=glitch)
    v, st = runs["c"]
    assert st[QUIET] == STATUS_SENSOR_FAULT and v[QUIET] == cfg.valve.neutral_voltage_V
    assert not np.any(st[:QUIET] & STATUS_SENSOR_FAULT) and not np.any(st[QUIET + 1:] & STATUS_SENSOR_FAULT)
    np.testing.assert_array_equal(runs["ref"][1], st)
    # a step of half the threshold is no glitch
    small = np.zeros(n)
    small[QUIET] = 0.5 * cfg.codegen.plausibility_position_threshold
    assert not np.any(_drive(rig, pos_add=small)["c"][1] & STATUS_SENSOR_FAULT)


def test_a_frozen_pressure_reading_is_flagged_after_n_readings_and_resumes(rig):
    """p1 frozen for 80 calls on the plateau (the issue's p1-stuck, longer): SENSOR_FAULT from its N-th
    identical reading in a row (N = codegen.plausibility_frozen_samples, read from the config file;
    the last live reading is the first of them), not latched; for round(codegen.sensor_predict_s / TS)
    calls with y predicted (PRESSURE_PREDICTED, docs/firmware.md "Faults"), then neutral; the first
    moving reading is accepted. The float reference takes the same decisions."""
    cfg, _, _, _, rec = rig
    n_frozen = cfg.codegen.plausibility_frozen_samples
    n_pred = round(cfg.codegen.sensor_predict_s / cfg.controller.inner_sample_time_s)
    assert n_frozen >= 2 and 0 < n_pred < 70
    runs = _drive(rig, p1_hold=(QUIET, QUIET + 80))
    v, st = runs["c"]
    first = QUIET + n_frozen - 2          # readings QUIET - 1 .. first: N identical ones
    assert not np.any(st[:first] & STATUS_SENSOR_FAULT)
    assert np.all(st[first:first + n_pred] & (STATUS_SENSOR_FAULT | STATUS_PRESSURE_PREDICTED)
                  == STATUS_SENSOR_FAULT | STATUS_PRESSURE_PREDICTED)
    assert np.all(st[first + n_pred:QUIET + 80] == STATUS_SENSOR_FAULT)
    assert np.all(v[first + n_pred:QUIET + 80] == cfg.valve.neutral_voltage_V)
    assert not np.any(st[QUIET + 80:] & STATUS_SENSOR_FAULT)
    np.testing.assert_array_equal(runs["ref"][1], st)
    assert cfg.controller.inner_sample_time_s * (n_frozen - 2) <= 0.020   # the goal: flagged within 20 ms


def test_a_frozen_position_is_flagged_mid_move_at_once_and_not_at_rest(rig):
    """The encoder frozen for 20 calls at 0.49 s, mid-move (above 2 rad/s, far beyond the
    1.24 rad/s at which a live reading must change every call): SENSOR_FAULT on its first frozen
    call, through the window, with the position predicted (POSITION_PREDICTED) while the predicted
    axis moves, then the first moving reading accepted. Frozen at rest it cannot be told from rest: no
    flag (docs/firmware.md, Faults)."""
    cfg, spec, _, _, rec = rig
    k0 = 490
    speed = abs(rec["position"][k0 - 1] - rec["position"][k0 - 2]) * spec.s_per_load
    assert speed > 2.0 * spec.plausibility.plaus_enc_ds        # premise: the recording moves fast there
    runs = _drive(rig, pos_hold=(k0, k0 + 20))
    st = runs["c"][1]
    assert not np.any(st[:k0] & STATUS_SENSOR_FAULT)
    assert np.all(st[k0:k0 + 20] & STATUS_SENSOR_FAULT)
    assert np.all((st[k0:k0 + 20] & ~(STATUS_SENSOR_FAULT | STATUS_POSITION_PREDICTED | STATUS_GPC_RAN
                                      | STATUS_SATURATED)) == 0)
    # mid-move: the prediction runs where the config has it (codegen.sensor_predict_position)
    assert bool(st[k0] & STATUS_POSITION_PREDICTED) == (cfg.codegen.sensor_predict_position and cfg.codegen.sensor_predict_s > 0)
    # the first moving reading is accepted; later calls are not judged here: the replay is open loop,
    # so its pressures follow the fault-free run's commands, not these (the closed loop resumes:
    # tests/test_cosim_fault_goals.py, encoder-stuck mid-move)
    assert not st[k0 + 20] & STATUS_SENSOR_FAULT
    np.testing.assert_array_equal(runs["ref"][1], st)
    assert not np.any(_drive(rig, pos_hold=(QUIET, QUIET + 50))["c"][1] & STATUS_SENSOR_FAULT)


def test_the_frozen_position_bound_from_the_config_by_hand():
    """plaus_enc_ds = 2 q + a_max TS^2 with a_max twice (full supply across the piston + static
    friction + the arm's largest gravity force) over the unloaded mass, written out here from the
    rodless config's own numbers (J / r^2 + carriage; A = pi d^2 / 4)."""
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    _, _, spec = design(cfg)
    c, a = cfg.cylinder, cfg.arm
    force = (math.pi * c.bore_m**2 / 4 * (cfg.supply.pressure_Pa - cfg.supply.atmospheric_Pa) + cfg.friction.static_N
             + a.mass_kg * 9.80665 * a.com_distance_m / a.pulley_radius_m)
    a_max = 2 * force / (c.moving_mass_kg + a.inertia_kg_m2 / a.pulley_radius_m**2)
    assert spec.plausibility.plaus_enc_a_max == pytest.approx(a_max, rel=1e-3)
    ts = cfg.controller.inner_sample_time_s
    want = 2 * cfg.sensors.encoder_resolution * a.pulley_radius_m + a_max * ts**2
    assert spec.plausibility.plaus_enc_ds == pytest.approx(want, rel=1e-3)


def test_the_check_never_changes_an_accepted_call(rig):
    """Outputs with the check active equal, bit for bit, those of an instance whose check is held
    off (res_skip at RES_WAIT or above) on every call it accepts: the check only adds rejections."""
    _, _, _, make, rec = rig
    live, off = make(), make()
    for c in (live, off):
        c.init()
        c.reset(float(np.float32(rec["position"][0])))
    for k in range(len(rec["position"])):
        row = [float(np.float32(v)) for v in (rec["position"][k], rec["p1"][k], rec["p2"][k])]
        ref = np.asarray(rec["ref"][k], dtype=np.float32).astype(float)
        off.state.res_skip = 0xFFFFFFFF
        assert live.step(*row, ref) == off.step(*row, ref)


def test_the_spool_lag_is_the_mean_delay_of_the_spool():
    """plaus_lag = exp(-TS / tau) with tau = 2 zeta / wn: the first moment of the second-order spool's
    impulse response (scipy.signal)."""
    from scipy import signal

    cfg = load_config(CONFIGS / "paper_rodless.toml")
    _, _, spec = design(cfg)
    wn, z = 2 * math.pi * cfg.valve.spool_bandwidth_Hz, cfg.valve.spool_damping_ratio
    t = np.linspace(0.0, 0.2, 200001)
    _, h = signal.impulse(([wn**2], [1.0, 2 * z * wn, wn**2]), T=t)
    tau = np.trapezoid(t * h, t) / np.trapezoid(h, t)
    assert spec.plausibility.plaus_lag == pytest.approx(math.exp(-spec.step_period_s / tau), rel=1e-6)
    # the position check's wait: a velocity kick decays below 5 % (written out here from the filter)
    a = spec.vel_a
    assert a ** spec.plausibility.plaus_wait < 0.05 <= a ** (spec.plausibility.plaus_wait - 1)


@pytest.mark.parametrize("override, key", [
    ("codegen.plausibility_samples=-1", "plausibility_samples"),
    ("codegen.plausibility_samples=2.5", "plausibility_samples"),
    ("codegen.plausibility_dy_threshold=0", "plausibility_dy_threshold"),
    ("codegen.plausibility_dy_relative=-0.1", "plausibility_dy_relative"),
    ("codegen.plausibility_position_threshold=0", "plausibility_position_threshold"),
    ("codegen.plausibility_frozen_samples=1", "plausibility_frozen_samples"),
    ("codegen.plausibility_frozen_samples=-2", "plausibility_frozen_samples"),
])
def test_bad_plausibility_keys_are_one_line_errors(override, key):
    proc = run_cli("model", CONFIGS / "paper_rodless.toml", "--set", override)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and key in proc.stderr, proc.stderr
