"""cosim.metrics on synthetic signals whose metrics are known in closed form (issue 17).

Every expected value below is analytic (the formula is beside it), not a recorded output of
compute_metrics. Signals are sampled at 1 kHz, or finer where interpolation between samples
limits the accuracy; each tolerance says which.

Every field of :class:`cosim.metrics.Metrics` must be covered here: ``COVERED`` names the test of
each, and ``test_every_metric_has_an_analytic_test`` fails when a metric is added without one
(hook for the smoothness and air metrics of the smooth-control issue).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pneucascade.cosim.metrics import (BAND, WINDOW_S, Metrics, air_normal_litres, compute_metrics, edge_metrics,
                                       valve_jump_fraction, valve_total_variation)

DEG = math.pi / 180.0
V_MIN, V_MAX = 0.0, 10.0

COVERED = {
    "rise_time_s": "test_first_order_step",
    "settling_time_s": "test_first_order_step",
    "overshoot_pct": "test_overshoot_per_edge",
    "steady_state_error_deg": "test_steady_state_error_uses_the_last_window_of_each_plateau",
    "rms_error_deg": "test_rms_and_max_error_of_a_sine",
    "max_error_deg": "test_rms_and_max_error_of_a_sine",
    "saturation_fraction": "test_saturation_fraction_counts_both_rails",
    "limit_cycle_deg": "test_limit_cycle_is_half_the_peak_to_peak",
    "edges": "test_overshoot_per_edge",
    "plateau_errors_deg": "test_steady_state_error_uses_the_last_window_of_each_plateau",
    "disturbance_peak_deg": "test_disturbance_peak_and_recovery_of_a_first_order_decay",
    "disturbance_recovery_s": "test_disturbance_peak_and_recovery_of_a_first_order_decay",
    "disturbances": "test_disturbance_peak_and_recovery_of_a_first_order_decay",
    # issue 10: the valve and the air
    "valve_total_variation_V_per_s": "test_total_variation_and_jumps_of_a_square_wave",
    "valve_jump_fraction": "test_jump_threshold_is_strictly_more_than_one_volt",
    "plateau_valve_total_variation_V_per_s": "test_plateau_total_variation_uses_the_steady_state_windows",
    "plateau_valve_tv_V_per_s": "test_plateau_total_variation_uses_the_steady_state_windows",
    "air_consumption_NL": "test_normal_litres",   # the meter itself: tests/test_cosim_air.py
}


def _run(t, ref, out, volts=None, edges=(), plateaus=(), preview_s=0.0) -> Metrics:
    volts = np.full(t.size, 5.0) if volts is None else volts
    return compute_metrics(t, ref, out, volts, V_MIN, V_MAX, list(edges), list(plateaus), preview_s=preview_s)


def test_every_metric_has_an_analytic_test():
    names = {f.name for f in dataclasses.fields(Metrics)}
    missing = names - set(COVERED)
    assert not missing, f"metrics without an analytic test in tests/test_metrics.py: {sorted(missing)}"
    assert set(COVERED.values()) <= set(globals()), "COVERED names a test that does not exist"


def test_saturation_fraction_counts_both_rails():
    """100 samples: 13 at the lower rail, 29 at the upper one, the rest inside -> 42 / 100."""
    t = np.arange(100) * 1e-3
    volts = np.full(100, 5.0)
    volts[:13] = V_MIN
    volts[50:79] = V_MAX
    volts[90] = V_MAX - 1e-3          # near but not at a rail: not counted
    m = _run(t, np.zeros(100), np.zeros(100), volts)
    assert m.saturation_fraction == pytest.approx(42 / 100, abs=1e-15)   # (13 + 29) / 100
    # one rail only, each: the fraction is that rail's share (a "&" of the two tests gives 0)
    assert _run(t, np.zeros(100), np.zeros(100), np.where(np.arange(100) < 13, V_MIN, 5.0)).saturation_fraction == 0.13
    assert _run(t, np.zeros(100), np.zeros(100), np.where(np.arange(100) < 29, V_MAX, 5.0)).saturation_fraction == 0.29
    assert _run(t, np.zeros(100), np.zeros(100)).saturation_fraction == 0.0


def test_rms_and_max_error_of_a_sine():
    """e = A sin(2 pi f t) over whole periods: RMS = A / sqrt(2), max |e| = A (analytic). The
    mean |e| would be 2 A / pi = 0.90 RMS, so the two are told apart at 1e-9."""
    amp_deg, f = 0.7, 2.0
    t = np.arange(4000) * 1e-3                                   # 4 s: 8 whole periods
    out = -amp_deg * DEG * np.sin(2 * math.pi * f * t)           # reference 0: e = A sin
    m = _run(t, np.zeros_like(t), out)
    assert m.rms_error_deg == pytest.approx(amp_deg / math.sqrt(2), rel=1e-9)
    assert m.max_error_deg == pytest.approx(amp_deg, rel=1e-6)   # sampled at the crest (t = 1/(4f) on the grid)
    # a constant error c: RMS = max = |c|, independent of the sign
    m = _run(t, np.full_like(t, 0.3 * DEG), np.zeros_like(t))
    assert m.rms_error_deg == pytest.approx(0.3, rel=1e-12) and m.max_error_deg == pytest.approx(0.3, rel=1e-12)
    # a triangle of amplitude c: RMS = c / sqrt(3), mean |e| = c / 2 (analytic; 1e-4 for the
    # 1 kHz sampling of its corners)
    tri = 0.6 * DEG * (2 * np.abs((t * 4) % 2 - 1) - 1)
    assert _run(t, tri, np.zeros_like(t)).rms_error_deg == pytest.approx(0.6 / math.sqrt(3), rel=1e-4)


def test_first_order_step():
    """y = y0 + H (1 - exp(-t/tau)): rise 10-90 % = tau ln 9, settling to 2 % = tau ln 50,
    no overshoot (analytic). Sampled at 10 us, the linear interpolation errs by << 1e-6 s."""
    tau, h, y0 = 0.03, 12.0 * DEG, 3.0 * DEG
    t = np.arange(0, 1.0, 1e-5)
    t0 = 0.1
    y = np.where(t < t0, y0, y0 + h * (1 - np.exp(-(t - t0) / tau)))
    m = _run(t, np.where(t < t0, y0, y0 + h), y, edges=[(t0, y0, y0 + h)], plateaus=[t0])
    assert m.rise_time_s == pytest.approx(tau * math.log(9), abs=1e-6)
    assert m.settling_time_s == pytest.approx(tau * math.log(1 / BAND), abs=1e-6)
    assert m.overshoot_pct == 0.0
    assert m.edges[0].step_deg == pytest.approx(12.0, rel=1e-12)
    # a step down gives the same times (normalised response)
    m = _run(t, np.where(t < t0, y0 + h, y0), 2 * y0 + h - y, edges=[(t0, y0 + h, y0)], plateaus=[t0])
    assert m.rise_time_s == pytest.approx(tau * math.log(9), abs=1e-6)
    assert m.settling_time_s == pytest.approx(tau * math.log(1 / BAND), abs=1e-6)
    # never within the band: settling is inf
    m = _run(t, np.where(t < t0, y0, y0 + h), np.where(t < t0, y0, y0 + 0.5 * h), edges=[(t0, y0, y0 + h)], plateaus=[t0])
    assert m.settling_time_s == math.inf


def _second_order(t: np.ndarray, zeta: float, wn: float) -> np.ndarray:
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), t >= 0 (analytic)."""
    wd = wn * math.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))


def test_overshoot_per_edge():
    """Two edges, up with zeta = 0.5 and down with zeta = 0.3: overshoot per edge
    100 exp(-pi zeta / sqrt(1 - zeta^2)) = 16.30 % and 37.23 % (analytic); the worst is the
    second, so a metric that reports the first edge only is caught.
    Sampled at 10 us around a 5 ms peak period, the sampled peak is within 1e-4 % of it."""
    wn, dt = 60.0, 1e-5
    t = np.arange(0, 2.0, dt)
    t1, t2, a, b = 0.2, 1.1, 0.0, 10.0 * DEG
    y = np.where(t < t1, a, a + (b - a) * _second_order(np.maximum(t - t1, 0), 0.5, wn))
    y = np.where(t < t2, y, b + (a - b) * _second_order(np.maximum(t - t2, 0), 0.3, wn))
    ref = np.where(t < t1, a, np.where(t < t2, b, a))
    m = _run(t, ref, y, edges=[(t1, a, b), (t2, b, a)], plateaus=[t1, t2])
    expect = [100 * math.exp(-math.pi * z / math.sqrt(1 - z**2)) for z in (0.5, 0.3)]
    assert [e.t_s for e in m.edges] == [t1, t2]
    assert m.edges[0].overshoot_pct == pytest.approx(expect[0], abs=1e-4)
    assert m.edges[1].overshoot_pct == pytest.approx(expect[1], abs=1e-4)
    assert m.overshoot_pct == pytest.approx(max(expect), abs=1e-4)
    assert m.edges[1].step_deg == pytest.approx(-10.0, rel=1e-12)
    # the edge window ends preview_s before the next edge: a pre-move inside the preview is not
    # overshoot of the first edge (a bump of 50 % of the step from t2 - 0.05 s on)
    bump = np.where((t >= t2 - 0.05) & (t < t2), 0.5 * (b - a), 0.0)
    m_prev = _run(t, ref, y + bump, edges=[(t1, a, b), (t2, b, a)], plateaus=[t1, t2], preview_s=0.06)
    assert m_prev.edges[0].overshoot_pct == pytest.approx(expect[0], abs=1e-4)
    assert _run(t, ref, y + bump, edges=[(t1, a, b), (t2, b, a)], plateaus=[t1, t2]).edges[0].overshoot_pct \
        == pytest.approx(50.0, abs=1e-4)   # without the preview the bump counts: 50 % (analytic; the
    #                                       first edge's ringing, 1e-5 %, is left under it)


def test_limit_cycle_is_half_the_peak_to_peak():
    """A plateau whose output oscillates by c sin(2 pi 7 t) around the set-point: half the
    peak-to-peak over the last WINDOW_S is c (analytic: 3.5 periods in the window, crests on the
    1 kHz grid). Worst over plateaus: the second, with 2c."""
    t = np.arange(0, 4.0, 1e-3)
    c = 0.04 * DEG
    sp = np.where(t < 2.0, 5.0 * DEG, -5.0 * DEG)
    osc = np.where(t < 2.0, c, 2 * c) * np.sin(2 * math.pi * 7.0 * t)
    m = _run(t, sp, sp + osc, plateaus=[0.0, 2.0])
    assert m.limit_cycle_deg == pytest.approx(2 * 0.04, rel=1e-4)
    assert m.rise_time_s is None and m.settling_time_s is None and m.overshoot_pct is None  # no edges
    m1 = _run(t[:2000], sp[:2000], sp[:2000] + osc[:2000], plateaus=[0.0])
    assert m1.limit_cycle_deg == pytest.approx(0.04, rel=1e-4)
    # the oscillation averages out: no steady-state error from it (whole periods would give 0;
    # 3.5 periods of a sine with crests on the grid average to at most c / (3.5 pi))
    assert m1.steady_state_error_deg <= 0.04 / (3.5 * math.pi) + 1e-12


def test_steady_state_error_uses_the_last_window_of_each_plateau():
    """Plateau 1: error 1 deg until 0.5 s before its end, then 0.02 deg; plateau 2: 0.05 deg
    throughout. Only the last WINDOW_S counts: errors (0.02, 0.05), worst 0.05 (analytic)."""
    assert WINDOW_S == 0.5
    t = np.arange(0, 4.0, 1e-3)
    ref = np.where(t < 2.0, 10.0 * DEG, 0.0)
    err = np.where(t < 2.0, np.where(t < 1.5, 1.0, 0.02), -0.05) * DEG   # sign does not matter
    m = _run(t, ref, ref - err, edges=[(2.0, 10.0 * DEG, 0.0)], plateaus=[0.0, 2.0])
    assert m.plateau_errors_deg == pytest.approx((0.02, 0.05), rel=1e-9)
    assert m.steady_state_error_deg == pytest.approx(0.05, rel=1e-9)
    # with a preview, plateau 1's window ends preview_s before 2 s: [1.4, 1.9) holds 0.1 s of 1 deg
    m = _run(t, ref, ref - err, edges=[(2.0, 10.0 * DEG, 0.0)], plateaus=[0.0, 2.0], preview_s=0.1)
    assert m.plateau_errors_deg[0] == pytest.approx((0.1 * 1.0 + 0.4 * 0.02) / 0.5, rel=1e-9)


def test_edge_metrics_in_any_unit():
    """edge_metrics on its own, in metres: a ramp from 0 to 1 over 0.1 s then flat, rise
    0.08 s (10 % at 0.01 s, 90 % at 0.09 s), settling 0.098 s (2 % band entered at 0.098 s)."""
    t = np.arange(0, 1.0, 1e-4)
    y = np.clip(t / 0.1, 0, 1)
    e = edge_metrics(t, y, 0.0, 1.0, 0.0, 1.0)
    assert e.rise_time_s == pytest.approx(0.08, abs=1e-9)
    assert e.settling_time_s == pytest.approx(0.098, abs=1e-9)
    assert e.overshoot_pct == 0.0


def test_disturbance_peak_and_recovery_of_a_first_order_decay():
    # analytic: a load at td pushes the output off a constant reference by E exp(-(t - td)/tau);
    # peak E, and the error leaves the band B = 2 % of the step for the last time at tau ln(E/B)
    t = np.arange(0.0, 4.0, 1e-3)
    step, E, tau, td = math.radians(10.0), math.radians(0.8), 0.04, 2.0
    ref = np.where(t >= 0.5, step, 0.0)
    out = ref - np.where(t >= td, E * np.exp(-(t - td) / tau), 0.0)
    m = compute_metrics(
        t, ref, out, np.full(t.size, 5.0), V_MIN, V_MAX, [(0.5, 0.0, step)], [0.5], disturbance_times=[td])
    assert m.disturbance_peak_deg == pytest.approx(math.degrees(E), rel=1e-9)
    assert m.disturbance_recovery_s == pytest.approx(tau * math.log(E / (0.02 * step)), abs=1.5e-3)
    assert len(m.disturbances) == 1 and m.disturbances[0].t_s == td


# ---- issue 10: valve total variation, jumps, plateau TV, normal litres ----------------------

TS = 1e-3


def _metrics(volts, t, edges=(), starts=(), **kw):
    ref = np.zeros_like(t)
    return compute_metrics(t, ref, ref, volts, 0.0, 10.0, list(edges), list(starts), **kw)


def test_total_variation_of_a_ramp_is_its_slope():
    # analytic: v = 2 + a t has |dv| = a Ts per sample pair, so sum / ((n - 1) Ts) = a
    t = np.arange(2000) * TS
    a = 3.0
    m = _metrics(2.0 + a * t, t)
    assert m.valve_total_variation_V_per_s == pytest.approx(a, rel=1e-12)
    assert m.valve_jump_fraction == 0.0          # 3 mV per sample, no jump
    assert valve_total_variation(2.0 - a * t, TS) == pytest.approx(a, rel=1e-12)   # direction-free


def test_total_variation_and_jumps_of_a_square_wave():
    # analytic: a square wave 5 +- A V at f Hz toggles 2 f times a second by 2 A: TV = 4 A f;
    # every toggle is a jump when 2 A > 1 V. 1 s at 1 kHz, f = 10 Hz: toggles at every 50th sample
    n, f, amp = 1001, 10.0, 1.5
    k = np.arange(n)
    v = 5.0 + amp * np.where((k // 50) % 2 == 0, 1.0, -1.0)
    toggles = int(np.count_nonzero(np.diff(v)))
    assert toggles == 20                          # 2 f toggles over the 1 s the 1000 pairs span
    t = k * TS
    m = _metrics(v, t)
    assert m.valve_total_variation_V_per_s == pytest.approx(4 * amp * f, rel=1e-12)
    assert m.valve_jump_fraction == pytest.approx(toggles / (n - 1), rel=1e-12)
    # a small square wave (2 A = 0.8 V < 1 V) has the same formula but no jumps
    small = 5.0 + 0.4 * np.where((k // 50) % 2 == 0, 1.0, -1.0)
    assert _metrics(small, t).valve_total_variation_V_per_s == pytest.approx(4 * 0.4 * f, rel=1e-12)
    assert _metrics(small, t).valve_jump_fraction == 0.0


def test_jump_threshold_is_strictly_more_than_one_volt():
    # by hand: steps of 1.0 (not a jump), 1.5, -2.0 (jumps), 0.2 over 4 pairs
    v = np.array([5.0, 6.0, 7.5, 5.5, 5.7])
    assert valve_jump_fraction(v) == pytest.approx(2 / 4)
    assert valve_total_variation(v, TS) == pytest.approx((1.0 + 1.5 + 2.0 + 0.2) / (4 * TS))


def test_plateau_total_variation_uses_the_steady_state_windows():
    # two plateaus starting at 0.5 s and 2.0 s of a 3.5 s run: windows [1.5, 2.0) and [3.0, 3.5)
    # (the last WINDOW_S of each). The command chatters outside them (10 V jumps), is a ramp of
    # 4 V/s in the first window and of 1 V/s in the second: per-window TV 4 and 1 V/s (analytic,
    # as for the ramp), aggregate (4 * 0.499 + 1 * 0.499) / (2 * 0.499) = 2.5 V/s
    t = np.arange(3500) * TS
    k = np.arange(t.size)
    v = np.where(k % 2 == 0, 0.0, 10.0)
    w1 = (t >= 1.5 - 1e-12) & (t < 2.0 - 1e-12)
    w2 = (t >= 3.0 - 1e-12)
    v = np.where(w1, 2.0 + 4.0 * (t - 1.5), v)
    v = np.where(w2, 6.0 + 1.0 * (t - 3.0), v)
    assert np.count_nonzero(w1) == np.count_nonzero(w2) == round(WINDOW_S / TS)
    m = _metrics(v, t, edges=[(0.5, 0.0, 1.0), (2.0, 1.0, 0.0)], starts=[0.5, 2.0])
    assert m.plateau_valve_tv_V_per_s == pytest.approx((4.0, 1.0), rel=1e-9)
    assert m.plateau_valve_total_variation_V_per_s == pytest.approx(2.5, rel=1e-9)
    assert m.valve_total_variation_V_per_s > 1000.0     # the chatter outside counts in the full TV
    # no plateau (a chirp without its end), no plateau TV
    assert _metrics(v, t).plateau_valve_total_variation_V_per_s is None


def test_normal_litres():
    # ISO 8778 ANR: rho0 = 1.185 kg/m^3, so 1.185 g of air is 1 NL
    assert air_normal_litres(1.185e-3, 1.185) == pytest.approx(1.0, rel=1e-15)
    m = _metrics(np.full(10, 5.0), np.arange(10) * TS, air_consumption_NL=2.5)
    assert m.air_consumption_NL == 2.5 and m.to_json()["air_consumption_NL"] == 2.5
