"""NAME_feedback_linearization and NAME_step (through ctypes) against the Python float64
reference (codegen/reference.py, which runs the model's own CasADi law), and the controller's
behaviour on bad, singular and saturating input.

Independent references: the model's CasADi ``law`` / ``drift`` / ``gain`` functions evaluated by
CasADi's virtual machine (f1 + f2 u = u_aux is eq. 9 solved, checked here on the C output);
the GPC engineer's ``synthesis.gpc.FixedLaw`` (float64) for the outer loop; the closed-form
Tustin differentiator for the velocity estimate.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from pneucascade.codegen import build
from tests.support import harness
from pneucascade.codegen.ctypes_binding import Controller
from pneucascade.codegen.reference import ReferenceController
from tests.support.replay import record_closed_loop
from pneucascade.codegen.spec import (STATUS_BAD_INPUT, STATUS_GPC_RAN, STATUS_REF_LIMITED, STATUS_SATURATED,
                                      STATUS_SINGULAR)

from conftest import CONFIGS, require_tool

# Documented float-build bounds (docs/firmware.md), measured with margin on these tests:
FLOAT_LAW_REL = 1e-4      # (measured 3.0e-5) |u_c - u_ref| <= FLOAT_LAW_REL * (|u_aux| + |f1|) / |f2|  [V]
FLOAT_STEP_VOLT = 5e-4    # |valve_voltage| difference on a closed-loop recording [V] (measured 1.25e-4:
                          # a float rounding offset that the GPC integrator keeps after the recording
                          # reaches the inner reference's clamp, docs/firmware.md)
DOUBLE_REL = 1e-12        # issue 5: double build against the float64 reference


class Built:
    def __init__(self, prepared, precision, tmp):
        self.p = prepared
        self.spec = prepared.spec
        self.precision = precision
        self.lib_path = build.build_shared_library(prepared.gen_dir, precision, tmp / "lib")
        self.lib = ctypes.CDLL(str(self.lib_path))

    def controller(self) -> Controller:
        return Controller.from_dir(self.p.gen_dir, self.lib_path, self.precision)

    def reference(self) -> ReferenceController:
        return ReferenceController(self.spec, self.p.plant)


def _prepare(tmp_path_factory, config, precision, *overrides):
    require_tool("gcc")
    tmp = tmp_path_factory.mktemp(f"{config}-{precision}")
    p = harness.prepare(CONFIGS / f"{config}.toml", tmp, (f"codegen.precision={precision}", *overrides))
    return Built(p, precision, tmp)


@pytest.fixture(scope="module")
def rodless_double(tmp_path_factory):
    return _prepare(tmp_path_factory, "paper_rodless", "double")


@pytest.fixture(scope="module")
def rodless_neutral(tmp_path_factory):
    """The neutral response to sensor faults: the sensor prediction off (tests/test_sensor_predict.py)."""
    return _prepare(tmp_path_factory, "paper_rodless", "double", "codegen.sensor_predict_s=0")


@pytest.fixture(scope="module")
def rodless_float(tmp_path_factory):
    return _prepare(tmp_path_factory, "paper_rodless", "float")


@pytest.fixture(scope="module")
def da_double(tmp_path_factory):
    return _prepare(tmp_path_factory, "paper_double_acting", "double")


def _work_arrays(b: Built, name: str, real):
    """iw and w sized by the generated NAME_<fn>_work() (CasADi's own sizes, not sz_w())."""
    sizes = [ctypes.c_int(0) for _ in range(4)]
    fn = getattr(b.lib, f"{b.spec.name}_{name}_work")
    assert fn(*[ctypes.byref(v) for v in sizes]) == 0
    n_iw, n_w = sizes[2].value, sizes[3].value
    return (ctypes.c_int * (n_iw + 1))(), (real * (n_w + 1))()


def _law_c(b: Built, name: str, *args) -> np.ndarray:
    """Call a CasADi-generated C function elementwise; args are arrays."""
    real = ctypes.c_double if b.precision == "double" else ctypes.c_float
    fn = getattr(b.lib, f"{b.spec.name}_{name}")
    n_in = len(args)
    out = np.empty(len(args[0]))
    iw, w = _work_arrays(b, name, real)
    r = real(0.0)
    res = (ctypes.POINTER(real) * 1)(ctypes.pointer(r))
    for k in range(len(out)):
        vals = [real(a[k]) for a in args]
        arg = (ctypes.POINTER(real) * n_in)(*[ctypes.pointer(v) for v in vals])
        assert fn(arg, res, iw, w, 0) == 0
        out[k] = r.value
    return out


def _law_c2(b: Built, *args) -> tuple[np.ndarray, np.ndarray]:
    """NAME_law_and_gain elementwise: (u, f2)."""
    real = ctypes.c_double if b.precision == "double" else ctypes.c_float
    fn = getattr(b.lib, f"{b.spec.name}_law_and_gain")
    u, f2 = np.empty(len(args[0])), np.empty(len(args[0]))
    iw, w = _work_arrays(b, "law_and_gain", real)
    r0, r1 = real(0.0), real(0.0)
    res = (ctypes.POINTER(real) * 2)(ctypes.pointer(r0), ctypes.pointer(r1))
    for k in range(len(u)):
        vals = [real(a[k]) for a in args]
        arg = (ctypes.POINTER(real) * 5)(*[ctypes.pointer(v) for v in vals])
        assert fn(arg, res, iw, w, 0) == 0
        u[k], f2[k] = r0.value, r1.value
    return u, f2


def _law_inputs(plant, n, seed, dtype=np.float64):
    rng = np.random.default_rng(seed)
    lim = 0.95 * plant.stroke_m / 2
    x = [rng.uniform(-lim, lim, n), rng.uniform(-1.0, 1.0, n), rng.uniform(plant.p_atm, plant.p_supply, n),
         rng.uniform(plant.p_atm, plant.p_supply, n), rng.uniform(-5e6, 5e6, n) * (plant.A1 if plant.linearized_output == "force" else 1.0)]
    return [a.astype(dtype).astype(float) for a in x]


@pytest.mark.parametrize("which", ["rodless_double", "da_double"])
def test_feedback_linearization_double(which, request):
    b = request.getfixturevalue(which)
    pl = b.p.plant
    s, sd, p1, p2, ua = _law_inputs(pl, 1500, seed=1)
    u_c = _law_c(b, "feedback_linearization", s, sd, p1, p2, ua)
    u_ref = np.asarray(pl.law.map(len(s))(s, sd, p1, p2, ua)).ravel()
    rel = np.abs(u_c - u_ref) / np.abs(u_ref)
    assert rel.max() <= DOUBLE_REL, rel.max()
    # eq. (9) solved: f1 + f2 u = u_aux, with f1, f2 from the model's own drift and gain
    f1 = np.asarray(pl.drift.map(len(s))(s, sd, p1, p2)).ravel()
    f2 = np.asarray(pl.gain.map(len(s))(s, p1, p2)).ravel()
    assert np.abs(f1 + f2 * u_c - ua).max() <= 1e-9 * np.max(np.abs(ua) + np.abs(f1))
    # NAME_law_and_gain, what NAME_step calls: same u, and f2 = the model's gain
    u2, f2_c = _law_c2(b, s, sd, p1, p2, ua)
    assert np.max(np.abs(u2 - u_ref) / np.abs(u_ref)) <= DOUBLE_REL
    # NAME_feedback_linearization is a call of that body with f2 left out (codegen/casadi_law.py
    # law_as_call): the same bits
    assert np.array_equal(u_c, u2)
    assert np.max(np.abs(f2_c - f2) / np.abs(f2)) <= DOUBLE_REL


def test_feedback_linearization_float_bound(rodless_float):
    b = rodless_float
    pl = b.p.plant
    args = _law_inputs(pl, 1500, seed=2, dtype=np.float32)  # the float build's exact inputs
    u_c = _law_c(b, "feedback_linearization", *args)
    s, sd, p1, p2, ua = args
    u_ref = np.asarray(pl.law.map(len(s))(*args)).ravel()
    f1 = np.asarray(pl.drift.map(len(s))(s, sd, p1, p2)).ravel()
    f2 = np.asarray(pl.gain.map(len(s))(s, p1, p2)).ravel()
    scale = (np.abs(ua) + np.abs(f1)) / np.abs(f2)
    err = np.abs(u_c - u_ref) / scale
    assert err.max() <= FLOAT_LAW_REL, err.max()
    assert err.max() > 0.0  # it really ran in float: single rounding is visible
    assert np.array_equal(u_c, _law_c2(b, *args)[0])   # the law_and_gain body it calls, bit for bit


def _random_run(spec, n, seed, bad_every=0):
    """Random, mostly plausible inputs; every bad_every-th sample a NaN/Inf/implausible one."""
    rng = np.random.default_rng(seed)
    lim = spec.position_limit
    theta = np.clip(np.cumsum(rng.normal(0, 0.002, n)), -0.8 * lim, 0.8 * lim)
    p1 = rng.uniform(1.5e5, 6.5e5, n)
    p2 = rng.uniform(1.5e5, 6.5e5, n)
    ref = np.repeat(rng.uniform(-0.5 * lim, 0.5 * lim, n // 50 + 1), 50)[:n]
    rows = [[theta[k], p1[k], p2[k], ref[k]] for k in range(n)]
    if bad_every:
        bads = [[math.nan, 3e5, 3e5, 0.0], [0.0, math.inf, 3e5, 0.0], [0.0, 3e5, -1.0, 0.0],
                [10 * lim, 3e5, 3e5, 0.0], [0.0, 3e5, 3e5, math.nan], [0.0, 3e5, 3e5, 1e30],
                [0.0, 3e7, 3e5, 0.0], [-math.inf, 3e5, 3e5, 0.0]]
        for i, k in enumerate(range(bad_every, n, bad_every)):
            rows[k] = bads[i % len(bads)]
    return rows


def _compare(c, r, rows, rel, floors):
    """Run both; assert |c - r| <= rel * max(|r|, floor) for (voltage, dp_ref, u_aux), same status."""
    worst = np.zeros(3)
    for row in rows:
        oc = c.step(*row)
        orf = r.step(*row)
        assert oc[3] == orf.status, (row, oc, orf)
        for i, (a, b_, fl) in enumerate(zip(oc[:3], (orf.valve_voltage, orf.dp_ref, orf.u_aux), floors)):
            worst[i] = max(worst[i], abs(a - b_) / max(abs(b_), fl))
    assert np.all(worst <= rel), worst
    return worst


@pytest.mark.parametrize("which", ["rodless_double", "da_double"])
def test_step_double_matches_reference_random(which, request):
    b = request.getfixturevalue(which)
    c, r = b.controller(), b.reference()
    rows = _random_run(b.spec, 3000, seed=3, bad_every=97)
    # floors: 1 V, 1 unit of y, 1 unit of y/s (relative error of values that cross zero)
    _compare(c, r, rows, DOUBLE_REL, (1.0, 1.0, 1.0))


def test_step_double_matches_reference_closed_loop(rodless_double):
    b = rodless_double
    rec = record_closed_loop(b.spec, b.p.plant, n_steps=400)
    rows = list(zip(rec.position, rec.p1, rec.p2, rec.setpoint))
    c, r = b.controller(), b.reference()
    _compare(c, r, rows, DOUBLE_REL, (1.0, 1.0, 1.0))


def test_step_float_bound_closed_loop(rodless_float):
    b = rodless_float
    rec = record_closed_loop(b.spec, b.p.plant, n_steps=400)
    c, r = b.controller(), b.reference()
    worst = 0.0
    for row in zip(rec.position, rec.p1, rec.p2, rec.setpoint):
        row32 = [float(np.float32(v)) for v in row]
        oc, orf = c.step(*row32), r.step(*row32)
        worst = max(worst, abs(oc[0] - orf.valve_voltage))
    assert 0.0 < worst <= FLOAT_STEP_VOLT, worst


@pytest.fixture(scope="module", params=["paper_rodless", "paper_double_acting"])
def rodless_single_rate(tmp_path_factory, request):
    """One GPC update per step and no friction feedforward, so dp_ref is the GPC output itself. With
    the rest gains measured for each config (docs/design-notes.md, section 9, rung 23; not shipped:
    rodless three poles, the payload's T padded; double-acting two)."""
    rest = ("controller.gpc.rest_observer_poles=" + ("[0.7,0.7,0.65]" if request.param == "paper_rodless" else "[0.85,0.85]"),)
    return _prepare(tmp_path_factory, request.param, "double", "controller.inner_sample_time_s=0.005",
                    "controller.friction_feedforward_N=0", *rest)


def test_gpc_matches_fixed_law(rodless_single_rate):
    """Outer loop against synthesis.gpc.FixedLaw (the GPC engineer's recurrence), no saturation.
    The scalar set-point is a constant preview, so once the position has moved less than half an
    encoder count for rest_enter updates the C switches to the rest gains (docs/firmware.md "The
    rest gains"): from that call on it must be FixedLaw of the rest design (Synthesis.gpc_rest),
    started at the C's theta_prev and dp_ref with empty histories (the switch clears them)."""
    from pneucascade.synthesis.gpc import FixedLaw

    b = rodless_single_rate
    rec = record_closed_loop(b.spec, b.p.plant, n_steps=300, amplitude=0.005)
    c = b.controller()
    # the C seeds dp_ref from the first measured y (a bumpless start): y = c1 p1 - c2 p2, 0 for the rodless
    # axis at equal pressures, A1 p1 - A2 p2 for the double-acting one
    y0 = b.spec.y_c1 * rec.p1[0] - b.spec.y_c2 * rec.p2[0]
    law = FixedLaw(b.p.synthesis.gpc, form="safe", dtype=np.float64, yref0=y0)
    n1, n2 = b.spec.n1, b.spec.horizon
    switched = None
    for k, row in enumerate(zip(rec.position, rec.p1, rec.p2, rec.setpoint)):
        theta_prev, dp_prev = float(c.state.theta_prev), float(c.state.dp_ref)
        out = c.step(*row)
        # single rate: the GPC takes its sample on every call (GPC_RAN), nothing else is flagged
        assert out[3] == STATUS_GPC_RAN, "this check needs an unsaturated run"
        if switched is None and c.state.gpc_rest:
            switched = k
            law = FixedLaw(b.p.synthesis.gpc_rest[0], form="safe", dtype=np.float64, theta0=theta_prev, yref0=dp_prev)
        expected = law.step(row[0], np.full(n2 - n1 + 1, row[3]))
        assert out[1] == pytest.approx(expected, rel=1e-10, abs=1e-6)
    # the run reaches rest (the recording's set-point holds for 0.5 s), and not before rest_enter updates
    assert switched is not None and switched > b.spec.rest.rest_enter


def test_velocity_estimate_is_tustin_differentiator(rodless_double):
    """Ramp input: v converges to the slope; state after one step = b * ds (closed form)."""
    b = rodless_double
    c = b.controller()
    sp = b.spec
    slope = 0.1 / sp.s_per_load  # 0.1 m/s of the cylinder
    c.reset(0.0)
    c.step(slope * sp.step_period_s, 3e5, 3e5, 0.0)
    wc = 2 * math.pi * b.p.cfg.controller.velocity_cutoff_Hz
    T = sp.step_period_s
    assert c.state.velocity == pytest.approx(2 * wc / (2 + wc * T) * 0.1 * T, rel=1e-12)
    for k in range(2, 400):
        c.step(slope * k * T, 3e5, 3e5, 0.0)
    assert c.state.velocity == pytest.approx(0.1, rel=1e-9)


def test_bad_input_keeps_state_and_output_neutral(rodless_neutral):
    """A sensor fault (BAD_INPUT) gives the neutral voltage, u_aux = 0 and the held inner
    reference, and changes nothing of the state but the time it took (docs/firmware.md, status
    flags): the phase advances, the gap is remembered (sync bit 4, missed + 1) and, on a GPC call,
    one more GPC sample counts as skipped. Expected values written here from that spec. With the
    sensor prediction off: with it on, this is the response once it is over (tests/test_sensor_predict.py)."""
    b = rodless_neutral
    c = b.controller()
    rows = _random_run(b.spec, 200, seed=4)
    for row in rows[:150]:
        c.step(*row)
    lim = b.spec.position_limit
    h = b.spec.horizon
    bads = [(math.nan, 3e5, 3e5, 0.0), (0.0, math.nan, 3e5, 0.0), (0.0, 3e5, math.inf, 0.0),
            (1.5 * lim, 3e5, 3e5, 0.0), (-1.5 * lim, 3e5, 3e5, 0.0), (0.0, 0.0, 3e5, 0.0), (0.0, 3e5, 1e8, 0.0),
            # sensor faults with a reference fault on top: still BAD_INPUT alone
            (math.nan, 3e5, 3e5, math.nan), (0.0, 3e5, 3e5 * 1e3, [0.0] * (h - 1) + [math.inf])]
    m = b.spec.inner_rate_multiple
    assert c.state.phase == 0 and c.state.sync == 0 and c.state.missed == 0 and c.state.gpc_skipped == 0
    for bad in bads:
        before = bytes(c.state)
        fields = {f: getattr(c.state, f) for f in ("phase", "sync", "missed", "gpc_skipped")}
        v, dp, ua, st = c.step(*bad)
        assert st == STATUS_BAD_INPUT and v == b.spec.neutral_V and ua == 0.0, bad
        assert dp == c.state.dp_ref, bad            # the held reference (a constant ref: no feedforward)
        assert c.state.phase == (fields["phase"] + 1) % m, f"the phase did not count {bad}"   # time moves on
        assert c.state.sync == fields["sync"] | 4 and c.state.missed == fields["missed"] + 1, bad
        assert c.state.gpc_skipped == fields["gpc_skipped"] + (1 if fields["phase"] == 0 else 0), bad
        # the plausibility check (issue 16) waits again after a gap; its bookkeeping (res_*, the
        # last fields) follows the valve at neutral and is left out of the comparison
        assert c.state.res_skip == b.spec.plausibility.plaus_wait, bad
        for f, val in fields.items():   # every bad case on the same (GPC) call
            setattr(c.state, f, val)
        n = type(c.state).res_y.offset
        assert bytes(c.state)[:n] == before[:n], f"state changed by {bad}"


def _copy_state(dst, src) -> None:
    ctypes.memmove(ctypes.byref(dst.state), ctypes.byref(src.state), ctypes.sizeof(src.state))


def test_bad_reference_skips_the_gpc_sample_not_the_inner_loop(rodless_double):
    """Issue 18 item 4: a NaN/Inf reference on a GPC call is a reference fault, not a sensor
    fault. Expected (docs/firmware.md, status flags): REF_LIMITED, and the call does exactly what
    a non-GPC call of the same sensor sample does (dp_ref held, the inner loop runs): the twin
    below gets the same sample with its phase set to a non-GPC call and a finite reference."""
    b = rodless_double
    c, twin = b.controller(), b.controller()
    rows = _random_run(b.spec, 200, seed=4)
    for row in rows[:150]:
        c.step(*row)
    assert c.state.phase == 0
    h = b.spec.horizon
    bad_refs = [math.nan, -math.inf, math.inf, [0.0] * (h - 1) + [math.nan], [math.inf] + [0.0] * (h - 1),
                [math.inf] + [-math.inf] * (h - 1)]
    sensors = (0.01, 3.2e5, 2.9e5)
    for ref in bad_refs:
        _copy_state(twin, c)
        twin.state.phase = 1                          # a call that does not run the GPC
        # the friction feedforward reads ref[1] - ref[0] on every call (docs/firmware.md: a NaN
        # increment counts as zero velocity, an infinite one as full speed): the twin's finite
        # reference gets the same direction
        r = np.broadcast_to(np.asarray(ref, dtype=float), (h,))
        with np.errstate(invalid="ignore"):
            d = r[1] - r[0]
        twin_ref = np.zeros(h)
        twin_ref[1] = 0.0 if math.isnan(d) else math.copysign(1.0, d) if d != 0 else 0.0
        tv, tdp, tua, tst = twin.step(*sensors, twin_ref)
        before = bytes(c.state)
        skipped = c.state.gpc_skipped
        v, dp, ua, st = c.step(*sensors, ref)
        assert st == tst | STATUS_REF_LIMITED and not st & (STATUS_BAD_INPUT | STATUS_GPC_RAN), (ref, st)
        assert math.isfinite(v) and (v, dp, ua) == (tv, tdp, tua), ref
        assert c.state.phase == 1 % b.spec.inner_rate_multiple
        assert c.state.gpc_skipped == skipped + 1      # one more skipped GPC sample, for the resync
        twin.state.phase, twin.state.gpc_skipped = c.state.phase, c.state.gpc_skipped
        assert bytes(c.state) == bytes(twin.state), ref     # GPC state held, inner state advanced
        ctypes.memmove(ctypes.byref(c.state), before, len(before))


def test_reference_beyond_the_stroke_is_clamped(rodless_double):
    """Issue 18 item 4: a constant reference beyond the usable stroke acts as the reference at
    the limit, +-(1 - codegen.reference_margin) * stroke/2 (from the config, in rad through the
    pulley radius), and raises REF_LIMITED; one just inside does not."""
    from pneucascade.config import load_config

    b = rodless_double
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    limit = (1 - cfg.codegen.reference_margin) * cfg.cylinder.stroke_m / 2 / cfg.arm.pulley_radius_m
    c, twin = b.controller(), b.controller()
    rows = _random_run(b.spec, 150, seed=6)
    for row in rows:
        c.step(*row)
    assert c.state.phase == 0
    # the random run jumps: its last two position changes would make the frozen-position check
    # (issue 16) take the constant position below for a frozen encoder; forget them, as the fuzz does
    c.state.res_ds = c.state.res_ds2 = 0.0
    for sign in (1.0, -1.0):
        for beyond in (limit * 1.001, limit * 2.4, 1e6, 1e300):
            _copy_state(twin, c)
            v, dp, ua, st = c.step(0.01, 3.2e5, 2.9e5, sign * beyond)
            # the twin's reference sits a hair inside the limit: at the limit itself the C compares
            # sum(ke (ref - theta)) with KE_SUM (LIMIT - theta), equal but for rounding
            tv, tdp, tua, tst = twin.step(0.01, 3.2e5, 2.9e5, sign * limit * (1 - 1e-12))
            assert st == tst | STATUS_REF_LIMITED and not tst & STATUS_REF_LIMITED, (sign, beyond, st, tst)
            assert abs(v - tv) <= 1e-9 * 10 and abs(dp - tdp) <= 1e-9 * abs(tdp) + 1e-6, (sign, beyond)
            _copy_state(c, twin)
            c.state.phase = 0
        _copy_state(twin, c)
        _, _, _, st = c.step(0.01, 3.2e5, 2.9e5, sign * limit * 0.999)
        assert not st & STATUS_REF_LIMITED
        _copy_state(c, twin)


def test_state_carries_over_in_two_halves(rodless_double):
    """All state lives in NAME_t: copying it mid-run into a fresh instance continues the run."""
    b = rodless_double
    rows = _random_run(b.spec, 400, seed=5)
    whole = b.controller()
    out_whole = [whole.step(*row) for row in rows]
    first, second = b.controller(), b.controller()
    out = [first.step(*row) for row in rows[:200]]
    ctypes.memmove(ctypes.byref(second.state), ctypes.byref(first.state), ctypes.sizeof(first.state))
    out += [second.step(*row) for row in rows[200:]]
    assert out == out_whole


def test_output_always_finite_and_in_range(rodless_float):
    b = rodless_float
    c = b.controller()
    sp = b.spec
    rng = np.random.default_rng(6)
    specials = np.array([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-40, 3.4e38, -3.4e38, 1e5, 7e5])
    seen = 0
    for k in range(4000):
        pick = rng.random(4) < 0.1
        row = [rng.normal(0, sp.position_limit), rng.uniform(0, 1.2e6), rng.uniform(0, 1.2e6),
               rng.normal(0, sp.position_limit)]
        row = [float(rng.choice(specials)) if pk else v for v, pk in zip(row, pick)]
        v, dp, ua, st = c.step(*row)
        assert math.isfinite(v) and sp.neutral_V + sp.u_min_V <= v <= sp.neutral_V + sp.u_max_V, (row, v)
        assert math.isfinite(dp) and sp.ref_min <= dp <= sp.ref_max
        assert math.isfinite(ua)
        seen |= st
    assert seen & STATUS_BAD_INPUT and seen & STATUS_SATURATED


def test_saturation_anti_windup(rodless_double):
    """A far set-point saturates the valve; the GPC and H-inf states stay bounded. (That the
    H-inf state is *held*, rather than settled elsewhere, is checked against a no-hold
    counter-example in tests/test_anti_windup.py.)"""
    b = rodless_double
    c = b.controller()
    sp = b.spec
    target = 0.02 * sp.position_limit  # far enough to saturate, near enough not to hit the dp clamp
    for _ in range(200):  # plant "stuck": position and pressures frozen, reference away
        v, dp, ua, st = c.step(0.0, 3e5, 3e5, target)
    assert st & STATUS_SATURATED and v == sp.neutral_V + sp.u_max_V
    frozen_x, frozen_dp = float(c.state.hinf_x[0]), float(c.state.dp_ref)
    for _ in range(50):
        c.step(0.0, 3e5, 3e5, target)
    assert float(c.state.hinf_x[0]) == frozen_x  # held while saturated: no windup
    assert float(c.state.dp_ref) == frozen_dp     # the GPC integral is held too
    assert abs(frozen_dp) < sp.ref_max            # and was stopped before the reachable-y clamp


def test_singular_gain_gives_neutral(tmp_path_factory):
    """Chamber pressures beyond the valve fit (well above the supply) where the fitted psi is
    negative: f2 < 0 below the one-sided guard, so every call is SINGULAR with the neutral voltage.
    The pressures jump at random from call to call, which the plausibility check (issue 16) would
    latch as SENSOR_FAULT within K calls: it is off here (tests/test_plausibility.py tests it)."""
    b = _prepare(tmp_path_factory, "paper_rodless", "double", "codegen.plausibility_samples=0")
    c, r = b.controller(), b.reference()
    rng = np.random.default_rng(7)
    first = None
    for row in _random_run(b.spec, 100, seed=7):
        row[1], row[2] = rng.uniform(1.30e6, 1.45e6, 2)   # within the plausibility limit 1.5e6 Pa
        f2 = float(b.p.plant.gain(b.spec.s_per_load * row[0], row[1], row[2]))
        assert f2 < b.spec.f2_guard   # the model's own f2, evaluated independently of the C
        first = first or row
        v, dp, ua, st = c.step(*row)
        assert st & ~STATUS_GPC_RAN == STATUS_SINGULAR and v == b.spec.neutral_V
        assert r.step(*row).status == st
    # the H-infinity state held at 0 and every GPC move dropped: dp_ref stays where the first
    # sample seeded it, the measured y = p1 - p2 (the reference is constant: no feedforward)
    assert c.state.hinf_x[0] == 0.0 and c.state.dp_ref == first[1] - first[2]


def test_inner_rate_multiple(tmp_path_factory):
    """multiple = 2: GPC on every other call (dp_ref constant in between); C = reference."""
    b = _prepare(tmp_path_factory, "paper_rodless", "double", "controller.inner_sample_time_s=0.0025")
    assert b.spec.step_period_s == pytest.approx(b.p.cfg.controller.sample_time_s / 2, rel=1e-15)
    c, r = b.controller(), b.reference()
    rows = _random_run(b.spec, 600, seed=8)
    _compare(c, r, rows, DOUBLE_REL, (1.0, 1.0, 1.0))
    c.reset(0.0)
    # set-points near the position, so that the GPC moves stay inside the dp_ref clamp
    near = [[th, p1, p2, th + 0.01 * math.sin(0.1 * k)] for k, (th, p1, p2, _) in enumerate(rows[:100])]
    outs = [c.step(*row)[1] for row in near]
    assert all(outs[k] == outs[k + 1] for k in range(0, 100, 2))
    assert any(outs[k] != outs[k - 1] for k in range(2, 100, 2))


def test_struct_layout_matches_header(rodless_double, tmp_path):
    """sizeof / offsetof of NAME_t, NAME_in_t, NAME_out_t from the C compiler = the ctypes mirror."""
    import subprocess

    b = rodless_double
    n = b.spec.name
    c = b.controller()
    probe = tmp_path / "probe.c"
    probe.write_text(f'#include <stdio.h>\n#include <stddef.h>\n#include "{n}.h"\n'
                     f"int main(void) {{ printf(\"%zu %zu %zu %zu %zu\\n\", sizeof({n}_t), sizeof({n}_in_t),"
                     f" sizeof({n}_out_t), offsetof({n}_t, dp_ref), offsetof({n}_out_t, status)); return 0; }}\n")
    exe = tmp_path / "probe"
    subprocess.run(["gcc", "-std=c99", f"-D{n.upper()}_USE_DOUBLE=1", "-I", str(b.p.gen_dir), str(probe), "-o", str(exe)],
                   check=True)
    got = [int(v) for v in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()]
    st, inp, out = type(c.state), type(c.inp), type(c.out)
    assert got == [ctypes.sizeof(st), ctypes.sizeof(inp), ctypes.sizeof(out), st.dp_ref.offset, out.status.offset]


def test_bad_sample_keeps_the_gpc_on_the_callers_schedule(rodless_double):
    """Issue 11 item 5: after a BAD_INPUT call the GPC still runs on the calls k with k % m == 0,
    k counted by the caller, so its tick / m preview indexing stays aligned."""
    b = rodless_double
    m = b.spec.inner_rate_multiple
    c = b.controller()
    c.reset(0.0)
    rows = _random_run(b.spec, 60, seed=6)
    for k, row in enumerate(rows):
        if k == 17:
            row = [math.nan, row[1], row[2], row[3]]
        assert c.state.phase == k % m, f"call {k}: phase {c.state.phase}, caller's tick says {k % m}"
        out = c.step(*row)
        assert bool(out[3] & STATUS_BAD_INPUT) == (k == 17)   # neutral or the position predicted
    # the reference does the same
    r = b.reference()
    r.reset(0.0)
    for k, row in enumerate(rows):
        assert r.phase == k % m
        r.step(*([math.nan] + list(row[1:])) if k == 17 else row)
