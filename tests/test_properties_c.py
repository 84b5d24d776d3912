"""Hypothesis properties of the generated NAME_step through the ctypes binding (both shipped
configs, float and double builds) - the same ground as the libFuzzer harness, from Python.

Properties of every call (docs: generated NAME.h, status flags):
  * valve_voltage is finite and within [valve.min_voltage_V, valve.max_voltage_V] of the config;
  * a NaN, Inf or out-of-limit position/p1/p2 (a sensor fault) gives BAD_INPUT. Without a
    prediction flag (POSITION_PREDICTED, PRESSURE_PREDICTED: codegen.sensor_predict_s) it comes
    alone, with the neutral voltage, and leaves the state bytes unchanged but the phase, which
    advances by one call (time moves on: the GPC keeps the caller's schedule), and the gap it took
    (sync, missed, gpc_skipped: what the next plausible sample re-synchronises); with one, the
    call ran on predicted values and the shadow gets the same call (as tests/fuzz/fuzz_step.c P2);
  * a non-finite ref on a GPC call with valid sensors (a reference fault, issue 18) is never
    BAD_INPUT: REF_LIMITED, the GPC state (theta_prev, dtheta, ddp, dp_ref) unchanged, the inner
    loop runs (a valid voltage); a ref equal to a position within the usable stroke
    (1 - codegen.reference_margin) * stroke/2, from the config, is never REF_LIMITED, and a
    non-GPC call never is;
  * SINGULAR gives the neutral voltage, SATURATED exactly a rail;
  * the state stays finite;
  * NAME_set_payload(kg), interleaved with the steps: BAD_INPUT with the state bytes unchanged
    exactly when kg is non-finite or outside [0, load.max_payload_kg] (from the config), else OK;
  * recovery: after the sequence, valid samples are accepted (no BAD_INPUT), and every output
    equals bit for bit that of a second controller that received only the accepted calls and,
    for each rejected one, the gap it took.
The model-based plausibility check (issue 16, SENSOR_FAULT) is suspended in these two controllers
(``res_skip`` held at RES_WAIT or above before every call: random sequences are physically implausible
and would latch it within K calls) and "the state" is NAME_t up to the check's own bookkeeping
(``res_*``, the last fields). A third instance, ``live``, runs every sequence with the check active:
its voltage is always finite and in range, and SENSOR_FAULT gives the neutral voltage.
tests/test_plausibility.py tests the check itself.
The voltage range comes from the config (an independent source); the plausibility limits from
manifest.json, rounded to float as the C literals are.
"""

from __future__ import annotations

import ctypes
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import CONFIGS, REPO, require_tool

SHIPPED = ("paper_rodless", "paper_double_acting")
SPECIALS = [math.nan, -math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, 1.4e-45, -1.4e-45, 1e-40,
            3.4028235e38, -3.4028235e38, 1e300, -1e300, 1e30]


def _gen_dir(name: str, tmp_root: Path) -> Path:
    committed = REPO / "generated" / name
    if (committed / f"{name}.h").is_file() and (committed / "manifest.json").is_file():
        return committed
    from pneucascade.codegen.generate import generate
    from pneucascade.config import load_config

    generate(load_config(CONFIGS / f"{name}.toml"), tmp_root / name)
    return tmp_root / name


class Pair:
    """A controller under test and its shadow (same library, two NAME_t instances)."""

    def __init__(self, gen_dir: Path, lib: Path, precision: str, cfg) -> None:
        from pneucascade.codegen.ctypes_binding import Controller

        self.ctl = Controller.from_dir(gen_dir, lib, precision)
        self.shadow = Controller.from_dir(gen_dir, lib, precision)
        self.live = Controller.from_dir(gen_dir, lib, precision)
        self.FAULT = json.loads((gen_dir / "manifest.json").read_text())["status_flags"]["SENSOR_FAULT"]
        self.precision = precision
        manifest = json.loads((gen_dir / "manifest.json").read_text())
        lim = manifest["embedded"]["limits"]
        self.pos_lim = float(np.float32(lim["position"]))
        self.p_min = float(np.float32(lim["pressure_min_Pa"]))
        self.p_max = float(np.float32(lim["pressure_max_Pa"]))
        self.vmin, self.vmax = cfg.valve.min_voltage_V, cfg.valve.max_voltage_V
        self.max_payload = cfg.load.max_payload_kg
        self.neutral = cfg.valve.neutral_voltage_V
        flags = manifest["status_flags"]
        self.SAT, self.BAD, self.SING = flags["SATURATED"], flags["BAD_INPUT"], flags["SINGULAR"]
        self.REF = flags["REF_LIMITED"]
        # a call that ran on a predicted position or pressure (codegen.sensor_predict_s, docs/firmware.md
        # "Faults"): 0 where the config generates no prediction
        self.PRED = flags.get("POSITION_PREDICTED", 0) | flags.get("PRESSURE_PREDICTED", 0)
        self.PRESSURE_PRED = flags.get("PRESSURE_PREDICTED", 0)
        half = (1 - cfg.codegen.reference_margin) * cfg.cylinder.stroke_m / 2
        # rad through the pulley radius for a rotary arm, m for a linear axis; a little inside
        # (float rounding of the limit and of the sum of the gains)
        self.ref_limit = 0.999 * (half / cfg.arm.pulley_radius_m if cfg.arm.type == "rotary" else half)
        self.multiple = int(manifest["embedded"]["inner_rate_multiple"])

    def advance(self, ctl) -> None:
        """A rejected call on ``ctl``, as docs/firmware.md specifies it: the gap is remembered
        (sync bit 4, missed + 1 up to 2**32 - 1, and on a GPC call one more skipped GPC sample,
        capped at GPC_INTERP_MAX + 1 = 4, a pending fill included), and the phase advances."""
        st = ctl.state
        if not st.sync & 4:
            st.missed = 0   # a gap counts from the last call that set s_prev (NAME_miss)
        st.sync |= 4
        st.missed = min(st.missed + 1, 0xFFFFFFFF)
        if st.phase == 0:
            st.gpc_skipped = 4 if st.gpc_skipped >= 3 else st.gpc_skipped + 1
        st.phase = 0 if st.phase + 1 >= self.multiple else st.phase + 1

    def as_real(self, v: float) -> float:
        """``v`` as the C real type holds it (float overflows to inf)."""
        if self.precision == "double":
            return v
        with np.errstate(over="ignore"):
            return float(np.float32(v))


@pytest.fixture(scope="module")
def pairs(tmp_path_factory) -> dict[tuple[str, str], Pair]:
    require_tool("gcc")
    from pneucascade.codegen.build import build_shared_library
    from pneucascade.config import load_config

    root = tmp_path_factory.mktemp("props")
    out = {}
    for name in SHIPPED:
        gen = _gen_dir(name, root)
        cfg = load_config(CONFIGS / f"{name}.toml")
        for precision in ("float", "double"):
            lib = build_shared_library(gen, precision, root / f"{name}_{precision}")
            out[(name, precision)] = Pair(gen, lib, precision, cfg)
    return out


def state_bytes(ctl) -> bytes:
    """NAME_t up to the plausibility check's bookkeeping (res_y and after)."""
    return ctypes.string_at(ctypes.addressof(ctl.state), type(ctl.state).res_y.offset)


def suspend_check(*ctls) -> None:
    """Hold the plausibility check off for the next call (res_skip at RES_WAIT or above)."""
    for c in ctls:
        c.state.res_skip = 0xFFFFFFFF


def gpc_state(ctl) -> tuple:
    """The GPC's own state (a skipped GPC sample leaves it as it was), as bytes."""
    return tuple(bytes(memoryview(getattr(ctl.state, f)).cast("B")) if hasattr(getattr(ctl.state, f), "_length_")
                 else getattr(ctl.state, f) for f in ("theta_prev", "dtheta", "ddp", "dp_ref"))


def state_finite(ctl) -> bool:
    return all(np.all(np.isfinite(np.asarray(getattr(ctl.state, f), dtype=float)))
               for f, _ in ctl.state._fields_ if f not in ("saturation", "phase") and not f.startswith("res_"))


special = st.sampled_from(SPECIALS)
positions = st.one_of(st.floats(-1.8, 1.8), special)
pressures = st.one_of(st.floats(5.0e3, 1.6e6), st.floats(1.0e5, 7.0e5), special)
refs = st.one_of(st.none(), st.floats(-1.8, 1.8), special,
                 st.tuples(st.integers(0, 49), st.one_of(st.floats(-1e6, 1e6), special)))
payloads = st.tuples(st.just("payload"), st.one_of(st.floats(0.0, 5.0), st.floats(-10.0, 10.0), special))
samples = st.one_of(st.tuples(positions, pressures, pressures, refs), payloads)


@pytest.mark.parametrize("precision", ["float", "double"])
@pytest.mark.parametrize("name", SHIPPED)
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seq=st.lists(samples, min_size=1, max_size=40), tail_frac=st.floats(-0.95, 0.95))
def test_step_properties(pairs, name: str, precision: str, seq, tail_frac: float) -> None:
    with np.errstate(over="ignore"):  # 1e300 into a float32 is inf, as in C
        pr = pairs[(name, precision)]
        run_sequence(pr, seq, tail_frac * pr.pos_lim)  # the tail stays inside the position limit


def run_sequence(pr: Pair, seq, tail_pos: float) -> None:
    ctl, shadow, live = pr.ctl, pr.shadow, pr.live
    ctl.init()
    shadow.init()
    live.init()
    horizon = ctl.horizon
    for k, item in enumerate(seq):
        if item[0] == "payload":
            kg = item[1]
            rkg = pr.as_real(kg)
            before = state_bytes(ctl)
            status = ctl.set_payload(kg)
            live.set_payload(kg)
            where = f"call {k}: set_payload({kg!r}) -> {status}"
            if math.isfinite(rkg) and 0.0 <= rkg <= pr.max_payload:
                assert status == 0, where
                assert shadow.set_payload(kg) == 0 and state_bytes(ctl) == state_bytes(shadow), where
            else:
                assert status == pr.BAD and state_bytes(ctl) == before, where
            assert state_finite(ctl), where
            continue
        pos, p1, p2, ref = item
        if ref is None:
            ref_vec = np.full(horizon, pos)
        elif isinstance(ref, tuple):
            ref_vec = np.full(horizon, pos)
            ref_vec[ref[0]] = ref[1]
        else:
            ref_vec = np.full(horizon, ref)
        rpos, rp1, rp2 = pr.as_real(pos), pr.as_real(p1), pr.as_real(p2)
        ref_real = np.array([pr.as_real(v) for v in ref_vec])
        gpc_call = ctl.state.phase == 0
        bad_expected = (not (-pr.pos_lim <= rpos <= pr.pos_lim) or not (pr.p_min <= rp1 <= pr.p_max)
                        or not (pr.p_min <= rp2 <= pr.p_max))
        ref_fault = not bad_expected and gpc_call and not np.all(np.isfinite(ref_real))
        phase_before = ctl.state.phase
        before = state_bytes(ctl)
        gpc_before = gpc_state(ctl)
        lv, _, _, lstatus = live.step(pos, p1, p2, ref_vec)
        assert math.isfinite(lv) and pr.vmin <= lv <= pr.vmax, f"call {k}: live check -> V={lv!r}"
        if lstatus & pr.FAULT and not lstatus & pr.PRED:
            assert lv == pr.neutral, f"call {k}: SENSOR_FAULT without a prediction gives the neutral voltage"
        suspend_check(ctl, shadow)
        before_all = type(ctl.state).from_buffer_copy(ctl.state)   # with the check's bookkeeping
        # the first plausible sample seeds theta_prev (1) / dp_ref (2); after predicted positions (8)
        # it shifts theta_prev by the prediction's error (NAME_resync)
        seeds = ctl.state.sync & 11
        v, dp_ref, u_aux, status = ctl.step(pos, p1, p2, ref_vec)
        where = f"call {k}: in={pos!r},{p1!r},{p2!r} -> V={v!r} status={status}"
        assert math.isfinite(v) and pr.vmin <= v <= pr.vmax, where
        if bad_expected:
            assert status & pr.BAD and (status == pr.BAD or status & pr.PRED), where
        if status & pr.PRED:
            assert status & (pr.BAD | pr.FAULT), where + ": a prediction comes with a sensor fault"
        if status & pr.BAD and not status & pr.PRED:
            assert status == pr.BAD and v == pr.neutral, where
            assert ctl.state.phase == (phase_before + 1) % pr.multiple, where + ": BAD_INPUT kept the phase"
            after = state_bytes(ctl)
            ctypes.memmove(ctypes.addressof(ctl.state), before, len(before))
            pr.advance(ctl)
            assert state_bytes(ctl) == after, where + ": BAD_INPUT changed the state beyond the gap it took"
            pr.advance(shadow)
        else:
            # the shadow sees the accepted calls and those that ran on predicted values; a predicted y
            # comes from the check's bookkeeping (res_y and after), which rejected calls moved in ctl
            # alone: the shadow takes ctl's before such a call
            if status & pr.PRESSURE_PRED:
                off = type(ctl.state).res_y.offset
                ctypes.memmove(ctypes.addressof(shadow.state) + off, ctypes.addressof(before_all) + off,
                               ctypes.sizeof(ctl.state) - off)
            got = shadow.step(pos, p1, p2, ref_vec)
            assert got == (v, dp_ref, u_aux, status), where + ": the shadow disagrees"
            assert state_bytes(ctl) == state_bytes(shadow), where
        if ref_fault:
            assert status & pr.REF and not status & pr.BAD, where + ": a bad ref is a reference fault"
            seeded = {0: seeds & 9, 3: seeds & 2}      # theta_prev, dp_ref: the resync's, not the GPC's
            assert all(a == b for i, (a, b) in enumerate(zip(gpc_state(ctl), gpc_before)) if not seeded.get(i)), \
                where + ": a bad ref moved the GPC state"
        if not gpc_call:
            assert not status & pr.REF, where
        elif ref is None and not bad_expected and abs(rpos) <= pr.ref_limit:
            assert not status & pr.REF, where + ": a reference at the position is within the stroke"
        if status & pr.SING:
            assert v == pr.neutral, where
        if status & pr.SAT:
            assert v in (pr.vmin, pr.vmax), where
        assert state_finite(ctl), where
    # recovery: valid samples at rest are accepted and match the shadow that never saw garbage
    mid = 0.5 * (1.0e5 + 7.0e5)
    for _ in range(20):
        suspend_check(ctl, shadow)
        v, dp_ref, u_aux, status = ctl.step(tail_pos, mid, mid, tail_pos)
        assert not status & pr.BAD and math.isfinite(v) and pr.vmin <= v <= pr.vmax
        assert shadow.step(tail_pos, mid, mid, tail_pos) == (v, dp_ref, u_aux, status)


@pytest.mark.parametrize("name", SHIPPED)
def test_each_bad_value_is_flagged_alone(pairs, name: str) -> None:
    """Each special value in each input, on its own, in an otherwise valid sample."""
    pr = pairs[(name, "float")]
    ctl = pr.ctl
    for bad in (math.nan, math.inf, -math.inf, 1e300):
        for which in range(4):
            ctl.init()
            args = [0.0, 4.0e5, 3.5e5, 0.0]
            args[which] = bad
            with np.errstate(over="ignore"):
                v, _, _, status = ctl.step(*args)
            if which == 3:   # the reference: REF_LIMITED (clamped or, non-finite, the GPC sample skipped)
                assert status & pr.REF and not status & pr.BAD and pr.vmin <= v <= pr.vmax, (bad, status, v)
            else:
                assert status == pr.BAD and v == pr.neutral, (which, bad, status, v)
            v, _, _, status = ctl.step(0.0, 4.0e5, 3.5e5, 0.0)
            assert not status & pr.BAD and math.isfinite(v)


@pytest.mark.parametrize("precision", ["float", "double"])
@pytest.mark.parametrize("name", SHIPPED)
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(p1=st.floats(1.0e4, 1.5e6), p2=st.floats(1.0e4, 1.5e6))
def test_command_never_pushes_the_error_the_wrong_way(pairs, name: str, precision: str, p1: float, p2: float) -> None:
    """At rest at the set-point, with a large pressure (force) error, the valve command opposes it.

    Independent of the controller's own tables: the sign follows from the physics of eq. (7)
    (u > 0 fills chamber 1 and exhausts chamber 2, so it raises p1 - p2 and A1 p1 - A2 p2).
    With dp_ref = 0 on the first call, e = y and |u_aux| = |Dd e| dominates the drift f1, so a
    command that is neither neutral (SINGULAR) nor opposite to e would drive the error further.
    The pressures span the whole plausibility range, beyond the valve fit where psi flips sign.
    """
    from pneucascade.config import load_config

    pr = pairs[(name, precision)]
    cyl = load_config(CONFIGS / f"{name}.toml").cylinder
    force = cyl.type == "double_acting"
    e = cyl.area_1_m2 * p1 - cyl.area_2_m2 * p2 if force else p1 - p2
    threshold = 100.0 if force else 1.0e5          # N or Pa: |Dd e| >> |f1| (docs/linearization.md)
    if abs(e) < threshold:
        return
    ctl = pr.ctl
    ctl.init()
    ctl.reset(0.0)
    ctl.state.sync = 0    # dp_ref = 0 held, not seeded from this y (reset's bumpless start would make e = 0)
    v, _, _, status = ctl.step(0.0, pr.as_real(p1), pr.as_real(p2), 0.0)
    assert not status & pr.BAD
    if status & pr.SING:
        assert v == pr.neutral
    else:
        assert (v - pr.neutral) * e < 0, (p1, p2, e, v, status)
