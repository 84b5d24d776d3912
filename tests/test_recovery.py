"""No kick after rejected samples, init without reset, a status from reset, a bumpless start
(issue 18 item 2): unit checks of the generated C (double build, ctypes) with expectations written
here from the physics and the embedded numbers, and the closed loop with the generated C and the
fault injection of cosim/faults.py.

Independent references: the model's own CasADi law (``plant.law``) for the voltage that holds a
state at rest; the steady state of the Tustin differentiator (v = increment / TS) and of the
observer polynomial (the filtered increment of steady motion is d / T(1), T from the manifest);
the stale-difference kick that the old code gave, c_dy[0] times the motion over the gap; and the
fault-free run of the same scenario.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.support import harness
from pneucascade.codegen.build import build_shared_library
from pneucascade.codegen.ctypes_binding import Controller
from pneucascade.codegen.spec import STATUS_BAD_INPUT, STATUS_GPC_RAN
from pneucascade.config import load_config
from pneucascade.cosim.run import simulate

from conftest import shortfall, CONFIGS, require_tool

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    require_tool("gcc")
    tmp = tmp_path_factory.mktemp("recovery")
    # the neutral response's gap logic: the sensor prediction off (with it on, a bad position alone runs on
    # a predicted position first: tests/test_sensor_predict.py)
    p = harness.prepare(CONFIGS / "paper_rodless.toml", tmp, ("codegen.precision=double", "codegen.sensor_predict_s=0"))
    lib = build_shared_library(p.gen_dir, "double", tmp / "lib")
    return p, (lambda: Controller.from_dir(p.gen_dir, lib, "double"))


def _volts_at_rest(p, theta, p1, p2) -> float:
    """The valve voltage [V abs] of the model's law at rest with u_aux = 0 (dy/dt = 0 demanded)."""
    s = p.spec.s_per_load * theta
    return p.spec.neutral_V + float(p.plant.law(s, 0.0, p1, p2, 0.0))


def test_init_without_reset_starts_at_rest_where_the_arm_is(built):
    """init() and then the first sample at 10 deg, holding 27 kPa: no position step, no velocity
    spike and no release of the held force: e = 0, u_aux = 0, and the voltage is the law's at
    rest. Before the fix the first sample saw a 10 deg step (x 1e8 Pa/rad) from position 0."""
    p, make = built
    c = make()
    theta, p1, p2 = 10 * DEG, 3.77e5, 3.5e5
    v, dp, ua, st = c.step(theta, p1, p2, theta)
    assert st == STATUS_GPC_RAN
    assert c.state.velocity == 0.0 and c.state.theta_prev == theta and c.state.s_prev == p.spec.s_per_load * theta
    assert dp == pytest.approx(p1 - p2, abs=1e-6) and ua == pytest.approx(0.0, abs=1e-6)
    assert v == pytest.approx(_volts_at_rest(p, theta, p1, p2), abs=1e-9)
    # and the same as reset(10 deg) followed by the same samples
    twin = make()
    assert twin.reset(theta) == 0
    assert twin.step(theta, p1, p2, theta) == (v, dp, ua, st)
    for k in range(12):
        assert c.step(theta, p1, p2, theta) == twin.step(theta, p1, p2, theta), k


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 3.0, -1e30])
def test_reset_with_a_bad_position_returns_bad_input_and_waits_for_a_sample(built, bad):
    p, make = built
    c, fresh = make(), make()
    assert c.set_payload(2.0) == 0 and fresh.set_payload(2.0) == 0
    c.step(0.1, 3e5, 3e5, 0.1)
    assert c.reset(bad) == STATUS_BAD_INPUT
    assert fresh.state.sync == 3   # init: position and dp_ref unseeded
    assert bytes(c.state) == bytes(fresh.state)   # reset(bad) leaves init's state, the payload told kept
    v, dp, ua, st = c.step(0.3, 3.2e5, 3.0e5, 0.3)   # the first plausible sample gives the position
    assert c.state.theta_prev == 0.3 and c.state.velocity == 0.0 and ua == pytest.approx(0.0, abs=1e-6)
    assert c.reset(0.2) == 0 and c.state.theta_prev == 0.2 and c.state.sync == 2


def test_reset_seeds_the_inner_reference_bumplessly(built):
    """reset(theta) mid-run (a watchdog reset at rest, holding 27 kPa): dp_ref starts at the
    measured y, so the first command is the law's at rest, not a release of the force."""
    p, make = built
    c = make()
    theta, p1, p2 = -0.05, 3.77e5, 3.5e5
    assert c.reset(theta) == 0
    v, dp, ua, st = c.step(theta, p1, p2, theta)
    assert dp == pytest.approx(p1 - p2, abs=1e-6) and v == pytest.approx(_volts_at_rest(p, theta, p1, p2), abs=1e-9)


@pytest.mark.parametrize("gap_calls", [1, 4, 8, 13, 30, 200])
def test_recovery_on_steady_motion_rebuilds_the_history(built, gap_calls):
    """A ramp (steady motion), an encoder dropout of gap_calls calls, then the ramp again: the
    first good samples rebuild the velocity estimate and the GPC's filtered increments of steady
    motion, and the first GPC move is a small fraction of the stale-difference kick."""
    p, make = built
    sp = p.spec
    m = sp.inner_rate_multiple
    c, twin = make(), make()
    rate = 0.2                     # rad/s of the arm: 0.04 m/s of the cylinder
    theta0 = -0.3
    p1, p2 = 3.3e5, 3.0e5
    pos = lambda k: theta0 + rate * sp.step_period_s * k   # noqa: E731
    preview = lambda k: [pos(k + (i + 1) * m) for i in range(sp.horizon)]   # noqa: E731  the ramp ahead
    assert c.reset(pos(0)) == 0 and twin.reset(pos(0)) == 0
    for k in range(400):           # long enough for the filters' steady state
        out = c.step(pos(k), p1, p2, preview(k))
        twin.step(pos(k), p1, p2, preview(k))
    assert out[3] & ~STATUS_GPC_RAN == 0 and abs(c.state.dp_ref) < 0.5 * sp.ref_max   # nothing clipped
    gap_start = 400 + (-400) % m + 1          # just after a GPC call, as after a pulse edge
    for k in range(400, gap_start):
        c.step(pos(k), p1, p2, preview(k))
        twin.step(pos(k), p1, p2, preview(k))
    for k in range(gap_start, gap_start + gap_calls):
        assert c.step(math.nan, p1, p2, preview(k))[3] == STATUS_BAD_INPUT
        twin.step(pos(k), p1, p2, preview(k))      # the fault-free twin
    dp_before, twin_before = c.state.dp_ref, twin.state.dp_ref
    c_last_gpc_theta = c.state.theta_prev           # the GPC's last sample before the gap
    moved = 0.0
    first_move = None
    for k in range(gap_start + gap_calls, gap_start + gap_calls + 3 * m):
        out = c.step(pos(k), p1, p2, preview(k))
        twin.step(pos(k), p1, p2, preview(k))
        assert out[3] & ~STATUS_GPC_RAN == 0
        if first_move is None and out[3] & STATUS_GPC_RAN:
            first_move = c.state.dp_ref - dp_before
            twin_move = twin.state.dp_ref - twin_before
            moved = pos(k) - c_last_gpc_theta
        if out[3] & STATUS_GPC_RAN:
            dp_before, twin_before = c.state.dp_ref, twin.state.dp_ref
    # the Tustin differentiator's steady state: v = the increment per call / TS [m/s]
    v_ss = sp.s_per_load * rate
    assert c.state.velocity == pytest.approx(v_ss, rel=1e-6)
    # the filtered increments of steady motion: d / T(1), d the increment per GPC period
    t1 = 1.0 + sum(sp.gpc_t)
    d = rate * sp.outer_period_s
    assert list(c.state.dtheta) == pytest.approx([d / t1] * sp.n_dtheta, rel=1e-6)
    # the old code turned the whole motion since the last GPC sample into one increment: a kick
    # of c_dy[0] times the motion beyond one period's; the first move after the gap stays within
    # 1 % of it of the fault-free twin's move (exactly the twin's when no GPC sample was skipped)
    stale = abs(sp.gpc_c_dy[0] * (moved - d))
    assert first_move is not None
    assert abs(first_move - twin_move) <= 0.01 * stale + 1e-9 * abs(twin_move), (first_move, twin_move, stale)


@pytest.fixture(scope="module")
def loop_runs():
    out = {}
    for name in ("paper_rodless", "paper_double_acting"):
        cfg = load_config(CONFIGS / f"{name}.toml")
        base = simulate(cfg, "pulse")
        runs = {spec: simulate(cfg, "pulse", faults=(spec,))
                for spec in ("encoder-dropout@0.52+0.03", "encoder-dropout@1.2+0.05", "reset@1.5")}
        out[name] = (cfg, base, runs)
    return out


_RECOVERY_SHORT: dict = {}   # both configs meet every bound since session 5 (sensor prediction, rest gains)


@pytest.mark.parametrize("name", [pytest.param(n, marks=[_RECOVERY_SHORT[n]]) if n in _RECOVERY_SHORT else n
                                  for n in ("paper_rodless", "paper_double_acting")])
def test_closed_loop_recovery_without_a_kick(loop_runs, name):
    """The generated C in the loop (cosim), rodless and double-acting pulse.

    Measured before the fix (rodless): the 30 ms encoder dropout just after the 0.5 s edge put
    dp_ref on both clamps and the valve on a rail for 38 samples, 2.9 deg off the fault-free run;
    the start released the held 27 kPa (4.28 V at the first sample)."""
    cfg, base, runs = loop_runs[name]
    vmin, vmax = cfg.valve.min_voltage_V, cfg.valve.max_voltage_V
    neutral = cfg.valve.neutral_voltage_V
    r0 = base.result
    # bumpless start: the first command is near neutral (the valve before the first sample)
    assert abs(r0.volts[0] - neutral) <= 0.1 and np.abs(np.diff(r0.volts[:50])).max() <= 0.1
    # mid-move dropout: no rail, no clamp of the inner reference, the trajectory stays near
    mid = runs["encoder-dropout@0.52+0.03"].result
    after = slice(550, 850)
    assert np.all((mid.volts[after] > vmin) & (mid.volts[after] < vmax))
    ref_lim = np.abs(r0.y_ref).max() * 10
    assert np.abs(mid.y_ref[after]).max() < ref_lim
    # measured 2026-12-21 with the sensor prediction: 0.655 / 0.672 deg at most, and 0.022 / 0.027 deg over
    # 1.25-2.4 s; at neutral through the dropout (codegen.sensor_predict_s = 0) 2.35 / 2.36 deg and
    # 0.138 / 0.071 deg. Before issue 10's re-tune, at neutral: 1.05 / 1.31 deg
    assert np.degrees(np.abs(mid.theta - r0.theta)).max() <= 1.5
    assert np.degrees(np.abs(mid.theta[1250:2400] - r0.theta[1250:2400])).max() <= 0.1
    # a dropout at rest: the first valve change after it is small
    rest = runs["encoder-dropout@1.2+0.05"].result
    assert abs(rest.volts[1250] - rest.volts[1249]) <= 0.1 and np.abs(np.diff(rest.volts[1250:1300])).max() <= 1.0
    # a watchdog reset at rest: bumpless (dp_ref seeded from the measured y)
    rst = runs["reset@1.5"].result
    assert abs(rst.volts[1500] - rst.volts[1499]) <= 0.5
    assert np.degrees(np.abs(rst.theta[1500:1800] - rst.theta[1500])).max() <= 0.2
