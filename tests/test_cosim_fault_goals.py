"""The fault goals of issue 16 (item 4): the generated C in the loop, both configs, faults
mid-plateau and mid-move of ``pulse``.

Every run is the pulse cut at 2.3 s (``simulate(..., duration_s=2.3)``): the +15 deg edge at 0.5 s
(the move runs from about 0.45 to 0.56 s, peak speed near 0.50 s, checked below) and the plateau up
to 2.25 s, where the GPC's 0.25 s preview of the 2.5 s edge begins. Nothing after 2.3 s is needed.

References: the goals' own numbers (issue 16, item 4); the fault-free run of the same config, the
same C and the same noise, for every "moves" and "rejoins" goal (the runs are identical before the
fault, bit for bit, tests/test_cosim_faults.py); the reference trajectory for the error band; the
end stops from model/mechanics.py (contact when |s| > stroke / 2). A goal the shipped controller
misses is a strict xfail (conftest.shortfall) with the measured number: the assertion still runs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneucascade.codegen.spec import STATUS_BAD_INPUT, STATUS_SENSOR_FAULT
from pneucascade.config import load_config
from pneucascade.cosim.run import simulate

from conftest import CONFIGS, shortfall

DEG = math.pi / 180.0
DUR = 2.3          # s, the cut pulse
REST = 1.2         # s, mid-plateau (settled: the nominal error is below 0.07 deg from 1.0 s on)
MOVE = 0.48        # s, mid-move: a 50 ms fault covers the peak speed
EDGE = 0.5         # s, the edge: the 30 ms encoder dropout "just after an edge"
CHECK_END = 2.2    # s, last sample of the error windows (before the preview of the 2.5 s edge)
SUPPLY = "supply-drop@1.0+0.5:4e5"
RESET = f"reset@{REST}"

REST_FAULTS = tuple(f"{k}@{REST}+0.05" for k in ("p1-dropout", "p2-dropout", "encoder-dropout", "p1-stuck",
                                                 "p2-stuck", "encoder-stuck", "dac-hold")) + (f"encoder-glitch@{REST}:0.01",)
MOVE_FAULTS = (f"encoder-dropout@{EDGE}+0.03",) + tuple(
    f"{k}@{MOVE}+0.05" for k in ("p1-dropout", "p2-dropout", "p1-stuck", "p2-stuck", "encoder-stuck")) + (
    f"dac-hold@{MOVE}+0.03", f"encoder-glitch@{EDGE}:0.01")
DROPOUTS_AT_REST = tuple(f for f in REST_FAULTS if "dropout" in f)
STUCK_PRESSURE = tuple(f for f in REST_FAULTS + MOVE_FAULTS if f.startswith(("p1-stuck", "p2-stuck")))
NAMES = ("paper_rodless", "paper_double_acting")

# Goals the shipped controllers miss, measured by these tests (value in the reason). Keyed by
# (test, config). Measured on 2026-12-21 after the merge of main's preview re-tune (+ 1.0 / + 1.5 kg, chirp weight
# 0.5), with the frozen-reading checks (codegen.plausibility_frozen_samples = 6: a pressure reading repeated bit
# for bit while the other moves, or a position unchanged after two fast changes, is SENSOR_FAULT, the call
# rejected); they met the stuck-sensor goal on both configs and the end-stop goal on the double-acting one (its
# encoder-stuck run reached 0.1614 m before).
# The supply drop (2026-12-21, branch supply16): no saturation in the drop; the chambers (5.0-5.4 bar) sit above the
# 4 bar supply, so the law loses its sign on one side; the double-acting swing back is reached inside the drop
# (0.052 of 0.054 deg by 1.5 s), the rodless one after the return; the anti-windup variants tried are in
# docs/firmware.md, "Why the supply drop misses".
_SUPPLY = ("supply drop to 4 bar mid-plateau: the position moves {moved} deg (goal <= 1: met); its largest gap to "
           "the fault-free run during the drop is {d} deg, and on the way back it passes that run by {ovs} % of the "
           "0.1 deg floor ({abs_deg} deg, {counts} encoder counts of 0.018 deg; goal <= 10 %, 0.01 deg)")
SHORTFALLS: dict[tuple[str, str], str] = {
    ("mid_move", "paper_double_acting"): (
        "after a fault of <= 50 ms mid-move (worst gap, rejoin after 0.3 s, both rails, extra rail samples): "
        "dac-hold@0.48+0.03 3.41 deg, 0.090, both rails, 19: the valve keeps the accelerating 6.45 V for 30 ms while "
        "the controller commands braking, which it cannot see; at the hold's end the arm is 0.47 deg and 65 deg/s "
        "ahead with the chamber pressures built for acceleration, and the gap peaks 35 ms later; every other fault "
        "meets the goals with the sensor prediction (both halves on since session 5): encoder-stuck 0.703 deg "
        "(1.43 at neutral), the 30 ms encoder dropout after the edge 0.426 deg, the glitch 0.035 deg, p1/p2 "
        "dropout 0.048/0.042 deg, p1/p2-stuck 0.045/0.086 deg (at neutral 1.43 and 2.32/2.36 deg, both rails); goal <= 1 deg, "
        "<= 0.1 deg, no rail-to-rail, <= 5 extra rail samples"),
    ("supply", "paper_rodless"): _SUPPLY.format(moved=0.137, d=0.015, ovs=16.5, abs_deg=0.016, counts=0.9),
    ("supply", "paper_double_acting"): _SUPPLY.format(moved=0.121, d=0.061, ovs=53.7, abs_deg=0.054, counts=3.0),
}


def _params(test: str) -> list:
    return [pytest.param(n, marks=shortfall(SHORTFALLS[(test, n)])) if (test, n) in SHORTFALLS else n
            for n in NAMES]


def _window(spec: str, ts: float) -> tuple[int, int]:
    """First sample of the fault and first sample after it."""
    body = spec.split("@")[1].split(":")[0]
    start, _, dur = body.partition("+")
    k0 = int(round(float(start) / ts))
    return k0, k0 + (int(round(float(dur) / ts)) if dur else 1)


_CACHE: dict[str, dict] = {}


def _runs(name: str) -> dict:
    """Every run of one config (computed once per module)."""
    if name not in _CACHE:
        cfg = load_config(CONFIGS / f"{name}.toml")
        runs = {"": simulate(cfg, "pulse", duration_s=DUR)}
        for spec in REST_FAULTS + MOVE_FAULTS + (SUPPLY, RESET):
            runs[spec] = simulate(cfg, "pulse", faults=(spec,), duration_s=DUR)
        _CACHE[name] = {"cfg": cfg, "runs": runs, "ts": cfg.controller.inner_sample_time_s}
    return _CACHE[name]


def _k(t: float, ts: float) -> int:
    return int(round(t / ts))


def _overshoot_pct(theta: np.ndarray, free: np.ndarray, k0: int, k_peak_end: int) -> float:
    """Overshoot after recovery [%]: the fault's displacement from the fault-free run, d (its largest
    |theta - theta_free| over [k0, k_peak_end), floored at 0.1 deg, the error band), and the largest
    excursion beyond the fault-free run on the other side after that peak, in % of |d|."""
    dev = theta - free
    i = k0 + int(np.argmax(np.abs(dev[k0:k_peak_end])))
    d = dev[i]
    after = -np.sign(d) * dev[i:]
    return 100.0 * max(0.0, float(after.max())) / max(abs(d), 0.1 * DEG)


def test_the_windows_are_where_the_goals_say():
    """Premises: MOVE and EDGE fall in the move (speed above half its peak), REST on a settled plateau."""
    d = _runs("paper_rodless")
    r, ts = d["runs"][""].result, d["ts"]
    speed = np.abs(np.gradient(r.theta, r.t))
    peak = speed[: _k(1.0, ts)].max()
    assert speed[_k(MOVE, ts)] > 0.5 * peak and speed[_k(EDGE, ts)] > 0.5 * peak
    assert speed[_k(REST, ts)] < 0.01 * peak
    assert np.abs(r.reference - r.theta)[_k(1.0, ts):_k(CHECK_END, ts)].max() < 0.1 * DEG


@pytest.mark.parametrize("name", _params("valve"))
def test_valve_command_always_finite_and_in_range(name):
    d = _runs(name)
    lo, hi = d["cfg"].valve.min_voltage_V, d["cfg"].valve.max_voltage_V
    for spec, run in d["runs"].items():
        v = run.result.volts
        assert np.all(np.isfinite(v)) and v.min() >= lo and v.max() <= hi, spec


@pytest.mark.parametrize("name", _params("flagged"))
def test_dropouts_and_glitches_are_flagged_in_the_same_sample(name):
    d = _runs(name)
    for spec, run in d["runs"].items():
        if "dropout" not in spec and "glitch" not in spec:
            continue
        k0, k1 = _window(spec, d["ts"])
        st = run.result.status.astype(int)
        flag = STATUS_BAD_INPUT if "dropout" in spec else STATUS_SENSOR_FAULT
        assert not st[k0 - 1] & (STATUS_BAD_INPUT | STATUS_SENSOR_FAULT), spec
        assert st[k0] & flag, (spec, st[k0])
        if "dropout" in spec:
            assert np.all(st[k0:k1] & STATUS_BAD_INPUT), spec


@pytest.mark.parametrize("name", _params("stuck"))
def test_stuck_pressure_sensor_is_flagged_within_20_ms(name):
    d = _runs(name)
    late = {}
    for spec in STUCK_PRESSURE:
        k0, _ = _window(spec, d["ts"])
        st = d["runs"][spec].result.status.astype(int)
        hits = np.nonzero(st[k0:] & STATUS_SENSOR_FAULT)[0]
        late[spec] = float(hits[0]) * d["ts"] if hits.size else math.inf
    assert all(t <= 0.020 for t in late.values()), str(late)


@pytest.mark.parametrize("name", _params("recovery_rest"))
def test_recovery_after_a_short_fault_at_rest(name):
    d = _runs(name)
    ts, free = d["ts"], d["runs"][""].result
    found = {}
    for spec in REST_FAULTS:
        r = d["runs"][spec].result
        k0, k1 = _window(spec, ts)
        jump = abs(float(r.volts[k1] - r.volts[k1 - 1]))
        err = float(np.abs(r.reference - r.theta)[k1 + _k(0.3, ts):_k(CHECK_END, ts)].max()) / DEG
        ovs = _overshoot_pct(r.theta, free.theta, k0, k1 + _k(0.3, ts))
        found[spec] = (round(jump, 3), round(err, 4), round(ovs, 1))
    assert all(j <= 1.0 and e <= 0.1 and o <= 10.0 for j, e, o in found.values()), str(found)


@pytest.mark.parametrize("name", _params("mid_move"))
def test_a_short_fault_mid_move_stays_with_the_fault_free_run(name):
    d = _runs(name)
    ts, free = d["ts"], d["runs"][""].result
    lo, hi = d["cfg"].valve.min_voltage_V, d["cfg"].valve.max_voltage_V
    rail = lambda v: (v <= lo) | (v >= hi)  # noqa: E731
    found = {}
    for spec in MOVE_FAULTS:
        r = d["runs"][spec].result
        k0, k1 = _window(spec, ts)
        gap = np.abs(r.theta - free.theta) / DEG
        worst = float(gap.max())
        rejoin = float(gap[k1 + _k(0.3, ts):_k(CHECK_END, ts)].max())
        w = slice(k1, k1 + _k(0.3, ts))
        both_rails = bool(r.volts[w].min() <= lo and r.volts[w].max() >= hi)
        extra_rail = int(rail(r.volts[w]).sum()) - int(rail(free.volts[w]).sum())
        found[spec] = (round(worst, 3), round(rejoin, 4), both_rails, extra_rail)
    assert all(wo <= 1.0 and rj <= 0.1 and not br and er <= 5 for wo, rj, br, er in found.values()), str(found)


@pytest.mark.parametrize("name", _params("dropout_rest"))
def test_a_50_ms_dropout_at_rest_moves_the_axis_at_most_half_a_degree(name):
    d = _runs(name)
    moved = {}
    for spec in DROPOUTS_AT_REST:
        r = d["runs"][spec].result
        k0, k1 = _window(spec, d["ts"])
        moved[spec] = round(float(np.abs(r.theta[k0:k1] - r.theta[k0]).max()) / DEG, 4)
    assert all(m <= 0.5 for m in moved.values()), str(moved)


@pytest.mark.parametrize("name", _params("supply"))
def test_supply_drop_to_4_bar_mid_plateau(name):
    d = _runs(name)
    ts, r, free = d["ts"], d["runs"][SUPPLY].result, d["runs"][""].result
    k0, k1 = _window(SUPPLY, ts)
    moved = float(np.abs(r.theta[k0:_k(CHECK_END, ts)] - r.theta[k0]).max()) / DEG
    ovs = _overshoot_pct(r.theta, free.theta, k0, k1)
    assert moved <= 1.0 and ovs <= 10.0, (round(moved, 3), round(ovs, 1))


@pytest.mark.parametrize("name", _params("reset"))
def test_reset_mid_plateau_is_bumpless(name):
    d = _runs(name)
    ts, r = d["ts"], d["runs"][RESET].result
    k0, _ = _window(RESET, ts)
    jump = abs(float(r.volts[k0] - r.volts[k0 - 1]))
    moved = float(np.abs(r.theta[k0:k0 + _k(0.5, ts)] - r.theta[k0]).max()) / DEG
    assert jump <= 1.0 and moved <= 0.2, (round(jump, 3), round(moved, 4))


@pytest.mark.parametrize("name", _params("end_stop"))
def test_no_fault_run_touches_an_end_stop(name):
    d = _runs(name)
    cfg = d["cfg"]
    half = 0.5 * cfg.cylinder.stroke_m          # model/mechanics.py: contact beyond |s| = stroke / 2
    for spec, run in d["runs"].items():
        s_max = float(np.abs(run.result.theta).max()) * cfg.arm.pulley_radius_m
        assert s_max < half, (spec, s_max)
