"""The sensor prediction through single-sensor faults (issue 16; docs/firmware.md "Faults",
``codegen.sensor_predict_s``): a bad position with plausible pressures runs the whole cascade on a
position dead-reckoned from the measured pressure force (POSITION_PREDICTED), one bad pressure with a
plausible position runs it on y predicted by the plausibility check's model (PRESSURE_PREDICTED), each
for at most ``round(sensor_predict_s / TS)`` calls since the last accepted one; then neutral.

References: the generated C (double build) against the float64 Python reference, a second
implementation written from the same specification; the predicted acceleration against the testbed's
own rigid-body model (model/mechanics.py ``sim_acceleration``, which the controller does not run),
at mid-stroke and a speed far above the Stribeck velocity, where its smoothed friction is the
Coulomb plus viscous law; the "no kick" bound from the GPC's own gains (the position error after a
prediction enters only through the preview, ke_sum times the error, not c_dy[0] times it).
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from pneucascade.codegen.spec import (STATUS_BAD_INPUT, STATUS_GPC_RAN, STATUS_POSITION_PREDICTED,
                                      STATUS_PRESSURE_PREDICTED, STATUS_SATURATED, STATUS_SENSOR_FAULT)
from pneucascade.model.mechanics import sim_acceleration

from test_codegen_numerics import _compare, _prepare, _random_run

PRED = STATUS_POSITION_PREDICTED | STATUS_PRESSURE_PREDICTED


@pytest.fixture(scope="module")
def rodless(tmp_path_factory):
    return _prepare(tmp_path_factory, "paper_rodless", "double")


@pytest.fixture(scope="module")
def double_acting(tmp_path_factory):
    # both halves on (as the double-acting config ships them since session 5; the override keeps this so)
    return _prepare(tmp_path_factory, "paper_double_acting", "double", "codegen.sensor_predict_position=true")


def _rows_with_faults(spec, n, seed):
    """Random plausible rows with runs of 1 to 70 bad positions (NaN, Inf, beyond the limit), runs of
    a bad or frozen p1 or p2, a bad pressure inside a position run, and fast ramps with the encoder
    frozen."""
    rows = _random_run(spec, n, seed, bad_every=211)
    rng = np.random.default_rng(seed + 1)
    lim = spec.position_limit
    bads = (math.nan, math.inf, -math.inf, 2.0 * lim, -3.0 * lim)
    for i, k0 in enumerate(range(100, n - 80, 137)):
        run = int(rng.integers(1, 71))
        kind = i % 4
        for j in range(min(run, n - k0)):
            row = list(rows[k0 + j])
            if kind == 0:
                row[0] = bads[(k0 + j) % len(bads)]
            elif kind == 1:
                row[1 + (i // 4) % 2] = bads[j % 3]
            elif kind == 2:   # one pressure frozen at its last reading
                row[1 + (i // 4) % 2] = rows[k0 - 1][1 + (i // 4) % 2]
            else:             # a position run with a bad pressure inside it
                row[0] = math.nan
                if j == 2:
                    row[1] = math.nan
            rows[k0 + j] = row
    for k0 in range(2500, 2900, 100):   # a fast ramp (2e-3 rad per call), then the encoder frozen for 6 calls
        for j in range(20):
            rows[k0 + j] = [0.05 + 2e-3 * min(j, 13), *rows[k0 + j][1:]]
    return rows


@pytest.mark.parametrize("which", ["rodless", "double_acting"])
def test_predictions_match_the_reference_and_stay_in_range(which, request):
    b = request.getfixturevalue(which)
    c, r = b.controller(), b.reference()
    rows = _rows_with_faults(b.spec, 3000, seed=5)
    _compare(c, r, rows, 1e-9, (1.0, 1.0, 1.0))
    c.init()
    lo, hi = b.spec.neutral_V + b.spec.u_min_V, b.spec.neutral_V + b.spec.u_max_V
    seen = {STATUS_POSITION_PREDICTED: 0, STATUS_PRESSURE_PREDICTED: 0}
    for row in rows:
        v, dp, ua, st = c.step(*row)
        assert math.isfinite(v) and lo <= v <= hi and math.isfinite(dp) and math.isfinite(ua), (row, v)
        for flag in seen:
            if st & flag:
                seen[flag] += 1
                assert st & (STATUS_BAD_INPUT | STATUS_SENSOR_FAULT) and (st & PRED) == flag, st
    # both predictions ran, on dropouts and on the checks (frozen readings, position steps)
    assert min(seen.values()) > 100, seen


def _moving(c, spec, v0, p1, p2):
    """The C state put at mid-stroke, moving at v0 [m/s], synchronised, the GPC off its call (phase 1)."""
    c.reset(0.0)
    c.step(0.0, p1, p2, 0.0)
    c.state.s_prev, c.state.theta_prev, c.state.velocity = 0.0, 0.0, v0
    c.state.phase = 1 % spec.inner_rate_multiple


@pytest.mark.parametrize("which", ["rodless", "double_acting"])
@pytest.mark.parametrize("v0", [0.6, -0.4])
def test_the_predicted_motion_is_the_testbeds_rigid_body_model(which, v0, request):
    """One predicted call at mid-stroke: v+ = v + TS a, s+ = TS v+, with a the testbed's acceleration
    for these pressures and this speed (model/mechanics.py, design tip mass 0); |v| = 0.4-0.6 m/s is
    far above the Stribeck and smoothing velocities, so tanh(v / v_eps) = sign(v) and the Stribeck
    term is exp(-(v / vs)^2) = 0 to double precision."""
    b = request.getfixturevalue(which)
    spec, cfg = b.spec, b.p.cfg
    c = b.controller()
    p1, p2 = 4.1e5, 2.7e5
    _moving(c, spec, v0, p1, p2)
    v, dp, ua, st = c.step(math.nan, p1, p2, 0.0)
    assert st & STATUS_BAD_INPUT and st & STATUS_POSITION_PREDICTED, st
    a = float(sim_acceleration(cfg, 0.0, v0, p1, p2, tip_mass_kg=0.0))
    assert c.state.velocity == pytest.approx(v0 + spec.step_period_s * a, rel=1e-9)
    assert c.state.s_prev == pytest.approx(spec.step_period_s * c.state.velocity, rel=1e-9)
    assert c.state.missed == 1 and c.state.sync == 8


def test_a_prediction_at_rest_is_the_neutral_response(rodless):
    """At rest (|v| <= the stick velocity) nothing is known of the motion: the call is the neutral
    response (BAD_INPUT alone, state unchanged but the gap), as without the prediction, whatever the
    force."""
    b = rodless
    spec = b.spec
    c = b.controller()
    for v0, p1 in ((0.0, 6.0e5), (0.9 * spec.plausibility.pred_v_stick, 6.0e5), (-0.9 * spec.plausibility.pred_v_stick, 1.5e5)):
        _moving(c, spec, v0, p1, 3.0e5)
        keep = ("s_prev", "velocity", "theta_prev", "dp_ref", "hinf_x", "dtheta", "ddp")
        before = {k: np.array(getattr(c.state, k)).copy() for k in keep}
        v, dp, ua, st = c.step(math.nan, p1, 3.0e5, 0.0)
        assert st == STATUS_BAD_INPUT and v == spec.neutral_V and ua == 0.0, (v0, st)
        assert c.state.missed == 1 and c.state.sync == 4
        assert all(np.array_equal(np.array(getattr(c.state, k)), before[k]) for k in keep)


def test_the_first_good_position_after_a_prediction_does_not_kick(rodless):
    """A prediction that ran 12 calls; the first good position, on a GPC call, differs from the
    predicted one by d. The resync shifts s_prev and theta_prev by d: the velocity estimate and the
    GPC increments stay the predicted ones, and the GPC move differs from the one it makes had the
    reading been the predicted position by ke_sum |d| only (the preview), not c_dy[0] |d| (the stale
    increment the neutral gap logic would see)."""
    b = rodless
    spec = b.spec
    m = spec.inner_rate_multiple
    c, twin = b.controller(), b.controller()
    v0 = 0.05
    # the pressures that hold the speed v0 (zero acceleration in the testbed's model)
    a0 = float(sim_acceleration(b.p.cfg, 0.0, v0, 3.0e5, 3.0e5, tip_mass_kg=0.0))
    p1, p2 = 3.0e5 - a0 * spec.step_period_s / spec.plausibility.pred_ay, 3.0e5   # pred_ay = TS A / M
    _moving(c, spec, v0, p1, p2)
    c.state.phase = 0
    for _ in range(2 * m - 1):   # 2 m - 1 predicted calls, GPC calls among them
        out = c.step(math.nan, p1, p2, 0.0)
        assert out[3] & STATUS_POSITION_PREDICTED and not out[3] & STATUS_SATURATED, out
    assert c.state.phase == m - 1
    for _ in range(m + 1):       # and m + 1 more: the next call is a GPC call
        assert not c.step(math.nan, p1, p2, 0.0)[3] & STATUS_SATURATED
    assert c.state.phase == 0
    ctypes.memmove(ctypes.byref(twin.state), ctypes.byref(c.state), ctypes.sizeof(c.state))
    v_pred, dtheta = c.state.velocity, list(c.state.dtheta)
    theta_hat = (c.state.s_prev + spec.step_period_s * v_pred) / spec.s_per_load   # the prediction of this call
    d = 1e-3                     # rad: the prediction's error
    dp0 = c.state.dp_ref
    out = c.step(theta_hat + d, p1, p2, 0.0)
    out_twin = twin.step(theta_hat, p1, p2, 0.0)
    assert out[3] & STATUS_GPC_RAN and not out[3] & (PRED | STATUS_BAD_INPUT)
    assert c.state.sync == 0 and c.state.missed == 0
    assert c.state.velocity == pytest.approx(v_pred, rel=1e-9)                 # no velocity kick
    assert list(c.state.dtheta) == pytest.approx(list(twin.state.dtheta), rel=1e-9, abs=1e-15)
    assert list(c.state.dtheta)[1:] == pytest.approx(dtheta[:-1], rel=1e-12, abs=1e-15)
    ke_sum = sum(spec.gpc_ke)
    move, move_twin = c.state.dp_ref - dp0, twin.state.dp_ref - dp0
    assert abs(move - move_twin) == pytest.approx(ke_sum * d, rel=1e-6)
    assert abs(spec.gpc_c_dy[0]) > 10 * ke_sum     # what the shift avoids


def test_the_prediction_is_bounded_then_neutral_and_resumes_as_after_a_gap(rodless):
    """PRED_N predicted calls, then the neutral response; the first good position resynchronises as
    after any gap, the gap counted from the last predicted call (velocity = VEL_SS x the mean increment
    since that call's predicted position)."""
    b = rodless
    spec = b.spec
    n_pred = spec.plausibility.pred_n
    assert n_pred == round(b.p.cfg.codegen.sensor_predict_s / spec.step_period_s) > 0
    c = b.controller()
    p1, p2 = 4.1e5, 2.7e5
    _moving(c, spec, 0.5, p1, p2)
    for k in range(n_pred + 7):
        v, dp, ua, st = c.step(math.nan, p1, p2, 0.0)
        if k < n_pred:
            assert st & STATUS_POSITION_PREDICTED, (k, st)
            s_last = c.state.s_prev
        else:
            assert st == STATUS_BAD_INPUT and v == spec.neutral_V and ua == 0.0, (k, st)
            assert c.state.missed == k - n_pred + 1 and c.state.sync & 4
    theta = s_last / spec.s_per_load + 0.01
    c.step(theta, p1, p2, 0.0)
    d = (spec.s_per_load * theta - s_last) / (7 + 1)
    assert c.state.missed == 0 and c.state.sync == 0
    assert c.state.velocity == pytest.approx(spec.vel_ss * d, rel=1e-9)


@pytest.mark.parametrize("bad", [1, 2])
def test_one_bad_pressure_runs_on_the_predicted_y(double_acting, bad):
    """p1 (or p2) NaN: y = y_last + TS z (the plausibility model's prediction: res_y, res_z), the other
    pressure measured; PRESSURE_PREDICTED with BAD_INPUT; the position and the GPC run as measured."""
    b = double_acting
    spec = b.spec
    c = b.controller()
    c.reset(0.0)
    rng = np.random.default_rng(3)
    for k in range(100):
        c.step(1e-4 * k, 3.3e5 + rng.normal(0, 150), 3.0e5 + rng.normal(0, 150), 1e-4 * (k + 5))
    for k in range(100, 110):
        y_hat = c.state.res_y + spec.step_period_s * c.state.res_z
        row = [1e-4 * k, 3.3e5, 3.0e5, 1e-4 * (k + 5)]
        row[bad] = math.nan
        v, dp, ua, st = c.step(*row)
        assert st & STATUS_BAD_INPUT and st & STATUS_PRESSURE_PREDICTED and not st & STATUS_POSITION_PREDICTED
        assert c.state.res_y == pytest.approx(y_hat, rel=1e-12)
        assert c.state.s_prev == pytest.approx(spec.s_per_load * 1e-4 * k, rel=1e-12)   # measured
    # a bad position next: the other prediction does not take over (neutral)
    v, dp, ua, st = c.step(math.nan, 3.3e5, 3.0e5, 0.0)
    assert st == STATUS_BAD_INPUT and v == spec.neutral_V


def _run_both(b, rows):
    """The C and the reference on ``rows`` (position, p1, p2, ref) from reset(0): the C's outputs, the
    reference's equal to them bit for bit (voltage and status)."""
    c, r = b.controller(), b.reference()
    c.reset(0.0), r.reset(0.0)
    outs = []
    for row in rows:
        o, orf = c.step(*row), r.step(*row)
        assert (o[0], o[3]) == (orf.valve_voltage, orf.status), (len(outs), o, orf)
        outs.append(o)
    return c, outs


def _ramp(spec, v0, p1=4.0e5, p2=3.0e5):
    """40 measured calls moving at v0 [m/s] from 0.3 rad (the pressures dithered a little: not frozen)."""
    th = [0.3 + v0 * spec.step_period_s * k / spec.s_per_load for k in range(40)]
    return [(t, p1 + 37 * (k % 3), p2 - 11 * (k % 5), t) for k, t in enumerate(th)]


def test_an_axis_that_stopped_during_a_prediction_is_not_frozen_mid_move(rodless):
    """Review 5's trace: moving at 0.5 m/s, 10 NaN positions (predicted), then a constant true reading
    (the axis stopped). Only measured changes count for the frozen-position check, and the error of the
    prediction (beyond PRED_TOL) gives the velocity from the measured motion: after a few calls no call
    is predicted or at neutral and SENSOR_FAULT never latches, as with the prediction off (on main:
    50 predicted calls, then SENSOR_FAULT neutral for good)."""
    spec = rodless.spec
    rows = _ramp(spec, 0.5)
    p1, p2, th = rows[-1][1], rows[-1][2], rows[-1][0]
    rows += [(math.nan, p1, p2, th)] * 10
    stuck = th + 0.002
    rows += [(stuck, 4.0e5 + 37 * (k % 3), 3.0e5 - 11 * (k % 5), stuck) for k in range(300)]
    c, outs = _run_both(rodless, rows)
    tail = [o[3] for o in outs[50:]]
    assert not any(s & (STATUS_SENSOR_FAULT | STATUS_BAD_INPUT | PRED) for s in tail[5:]), sorted(set(tail))
    assert not c.state.res_latched


def test_one_good_reading_in_pred_n_calls_does_not_keep_a_stale_velocity(rodless):
    """Review 5's trace: the axis stands; one good reading (+-1 count of noise) in every PRED_N calls.
    The first resync finds the prediction off by far more than PRED_TOL and takes the velocity from the
    measured motion since the last measured call, VEL_SS x (s - s0) / (missed + 1) (the gap resync's
    law): the axis is at rest, so the later NaN calls are neutral, not predicted (on main: 980 of 1000
    calls predicted on the stale velocity, the valve off neutral)."""
    spec = rodless.spec
    n = spec.plausibility.pred_n
    rows = _ramp(spec, 0.5)
    stop, q = rows[-1][0], spec.plausibility.plaus_enc_q
    for cyc in range(20):
        rows += [(math.nan, 4.0e5, 3.0e5, stop)] * (n - 1) + [(stop + (q if cyc % 2 else -q), 4.0e5, 3.0e5, stop)]
    c, outs = _run_both(rodless, rows)
    predicted = [k for k, o in enumerate(outs) if o[3] & STATUS_POSITION_PREDICTED]
    assert predicted and predicted[-1] < 40 + n, (len(predicted), predicted[-1])   # the first gap only
    assert abs(c.state.velocity) <= spec.plausibility.pred_v_stick
    assert all(o[0] == spec.neutral_V for o, row in zip(outs[40 + n:], rows[40 + n:]) if math.isnan(row[0]))


@pytest.mark.parametrize("which", ["rodless", "double_acting"])
def test_the_predicted_position_stops_at_the_position_limit(which, request):
    """Review 5's trace: a prediction accelerating towards the end (p1 6 bar, p2 1.2 bar). The predicted
    position stays within +-POS_LIM [load unit]; at the limit the predicted velocity is 0 and the next
    call is the neutral response (on main: 1.044 rad against POS_LIM 0.787 for the rodless axis)."""
    b = request.getfixturevalue(which)
    spec = b.spec
    th = [0.5 + 0.8 * spec.step_period_s * k / spec.s_per_load for k in range(40)]   # measured, 0.8 m/s
    rows = [(t, 6.0e5, 1.2e5, t) for t in th]
    rows += [(math.nan, 6.0e5, 1.2e5, rows[-1][0])] * (spec.plausibility.pred_n + 2)
    c, r = b.controller(), b.reference()
    c.reset(0.0), r.reset(0.0)
    at_lim = False
    for row in rows:
        o, orf = c.step(*row), r.step(*row)
        assert (o[0], o[3]) == (orf.valve_voltage, orf.status)
        th = c.state.s_prev / spec.s_per_load
        assert abs(th) <= spec.position_limit * (1 + 1e-15), th
        if at_lim:
            assert o[3] == STATUS_BAD_INPUT and o[0] == spec.neutral_V, o
        at_lim = at_lim or (o[3] & STATUS_POSITION_PREDICTED and c.state.velocity == 0.0)
    assert which == "double_acting" or at_lim   # the rodless axis from 0.5 rad at 0.8 m/s reaches it
