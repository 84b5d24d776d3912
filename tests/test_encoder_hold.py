"""The encoder hold (issue 16 item 2, "a documented hold"; docs/firmware.md "Faults"): with
``codegen.encoder_hold_s`` > 0 a call whose only bad reading is the position runs the inner loop on
the held dp_ref with the last accepted position extrapolated by the held velocity, for at most
``round(encoder_hold_s / TS)`` calls since the last accepted one; beyond it, neutral. Off (0) in the
shipped configs (measured worse on the mid-move goals, docs/firmware.md).

References: the generated C (double build) against the float64 Python reference, a second
implementation written from the same specification; the expected state changes are written here
from docs/firmware.md (the GPC and the velocity estimate do not move, the H-infinity state does).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneucascade.codegen.spec import STATUS_BAD_INPUT, STATUS_POSITION_HELD, STATUS_SENSOR_FAULT, STATUS_GPC_RAN

from test_codegen_numerics import _compare, _prepare, _random_run

HOLD_S = 0.01     # 10 calls at the shipped TS of 1 ms


@pytest.fixture(scope="module")
def held(tmp_path_factory):
    return _prepare(tmp_path_factory, "paper_rodless", "double", f"codegen.encoder_hold_s={HOLD_S}")


def _rows_with_position_faults(spec, n, seed):
    """Random plausible rows, with runs of 1 to 15 bad positions (NaN, Inf, beyond the limit), some
    with a bad pressure inside them, and the pressure faults of the bad-input run."""
    rows = _random_run(spec, n, seed, bad_every=211)
    rng = np.random.default_rng(seed + 1)
    lim = spec.position_limit
    bads = (math.nan, math.inf, -math.inf, 2.0 * lim, -3.0 * lim)
    for k0 in range(100, n - 20, 137):
        for j in range(int(rng.integers(1, 16))):
            rows[k0 + j] = [bads[(k0 + j) % len(bads)], *rows[k0 + j][1:]]
        if k0 % 3 == 0:
            rows[k0 + 1] = [rows[k0 + 1][0], math.nan, *rows[k0 + 1][2:]]
    for k0 in range(2500, 2900, 100):   # a fast ramp (2e-3 rad per call), then the encoder frozen for 6 calls
        for j in range(20):
            rows[k0 + j] = [0.05 + 2e-3 * min(j, 13), *rows[k0 + j][1:]]
    return rows


def test_hold_matches_the_reference_and_stays_in_range(held):
    c, r = held.controller(), held.reference()
    assert held.spec.plausibility.plaus_hold == round(HOLD_S / held.spec.step_period_s) == 10
    rows = _rows_with_position_faults(held.spec, 3000, seed=5)
    _compare(c, r, rows, 1e-12, (1.0, 1.0, 1.0))
    c.init()
    lo, hi = held.spec.neutral_V + held.spec.u_min_V, held.spec.neutral_V + held.spec.u_max_V
    n_held, n_sensor = 0, 0
    for row in rows:
        v, dp, ua, st = c.step(*row)
        assert math.isfinite(v) and lo <= v <= hi and math.isfinite(dp) and math.isfinite(ua), (row, v)
        if st & STATUS_POSITION_HELD:
            n_held += 1
            n_sensor += bool(st & STATUS_SENSOR_FAULT)
            assert st & (STATUS_BAD_INPUT | STATUS_SENSOR_FAULT) and not st & STATUS_GPC_RAN, st
    # the hold path ran, on dropouts and on the plausibility checks (frozen, position steps)
    assert n_held > 150 and n_sensor > 10, (n_held, n_sensor)


def test_a_held_call_moves_the_inner_loop_only(held):
    """On a held call: the H-infinity state moves, s_prev, the velocity, theta_prev, dp_ref and the
    GPC history do not; the gap counts; after HOLD_N rejected calls, neutral; the first good
    position resynchronises as after any gap (velocity = the mean increment over the gap)."""
    c = held.controller()
    assert c.reset(0.0) == 0
    p = (3.2e5, 3.0e5)      # y = 20 kPa, dp_ref seeded from it: the valve inside its range
    for k in range(200):    # a slow steady motion, 1e-4 rad per call
        c.step(1e-4 * k, *p, 1e-4 * k)
    n_hold = held.spec.plausibility.plaus_hold
    s0, v0, th0, dp0 = c.state.s_prev, c.state.velocity, c.state.theta_prev, c.state.dp_ref
    assert v0 != 0.0
    x0 = list(c.state.hinf_x)
    for k in range(n_hold + 3):
        v, dp, ua, st = c.step(math.nan, *p, 0.0)
        assert c.state.missed == k + 1 and c.state.sync & 4
        assert (c.state.s_prev, c.state.velocity, c.state.theta_prev, c.state.dp_ref) == (s0, v0, th0, dp0)
        if k < n_hold:
            assert st & STATUS_POSITION_HELD and st & STATUS_BAD_INPUT, (k, st)
        else:
            assert st == STATUS_BAD_INPUT and v == held.spec.neutral_V and ua == 0.0, (k, st)
    assert list(c.state.hinf_x) != x0       # the inner loop ran on the measured pressures
    theta = 1e-4 * (199 + n_hold + 4)
    c.step(theta, *p, theta)
    d = (held.spec.s_per_load * theta - s0) / (n_hold + 4)
    assert c.state.missed == 0 and c.state.sync == 0
    # this call's velocity update keeps the resynchronised steady-state velocity VEL_SS * d
    assert c.state.velocity == pytest.approx(held.spec.vel_ss * d, rel=1e-9)
