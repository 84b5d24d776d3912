"""NAME_step's input validation, field by field and on both sides (issue 17).

For every field of NAME_in_t (position, p1, p2, each ref[i]) and both signs: a finite value just
beyond the plausibility limit, NaN, +Inf and -Inf must give BAD_INPUT, the neutral voltage,
u_aux = 0, the held dp_ref and a byte-for-byte unchanged state; a value just inside the limit
must not. Limits (docs/firmware.md, status flags), taken from the controller spec:

* position: ``|position| <= position_limit`` [rad];
* p1, p2: ``[pressure_min_Pa, pressure_max_Pa]`` [Pa abs];
* ref[i] (issue 18: a reference fault is not a sensor fault): on GPC calls (the only calls that
  read ref), a NaN or Inf entry gives REF_LIMITED, never BAD_INPUT: the GPC sample is skipped
  (its state, theta_prev, dtheta, ddp and dp_ref, unchanged), the inner loop runs. A finite
  reference is limited when its ke-weighted mean ``position + sum_i ke[i] (ref[i] - position) /
  sum(ke)`` lies beyond ``+-(1 - codegen.reference_margin) * stroke/2`` (from the config, in rad
  through the pulley radius): with every other entry at the position, one entry moved by ``d``
  moves the mean by ``ke[i] d / sum(ke)``, so (analytic) the mean lands at ``m`` for
  ``d = (m - position) sum(ke) / ke[i]``; ``m = +-limit (1 + BEYOND)`` is limited (REF_LIMITED,
  not BAD_INPUT), ``m = +-limit (1 - BEYOND)`` is not.

Checked for the generated C (double and float builds, through ctypes) and for the float64
reference, with the sensor prediction off (``codegen.sensor_predict_s = 0``: the neutral response;
with it on, a bad position or one bad pressure runs on predicted values, tests/test_sensor_predict.py). ``FIELDS`` must name every field of NAME_in_t: a new input (the payload, from the
payload issue) fails ``test_every_input_field_is_covered`` until its cases are added here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneucascade.codegen import build
from tests.support import harness
from pneucascade.codegen.ctypes_binding import Controller
from pneucascade.codegen.reference import ReferenceController
from pneucascade.codegen.spec import STATUS_BAD_INPUT, STATUS_REF_LIMITED
from pneucascade.config import load_config

from conftest import CONFIGS, require_tool

_CFG = load_config(CONFIGS / "paper_rodless.toml")
# the usable reference range [rad], from the config alone
REF_LIMIT = (1 - _CFG.codegen.reference_margin) * _CFG.cylinder.stroke_m / 2 / _CFG.arm.pulley_radius_m

FIELDS = ("position", "p1", "p2", "ref")   # hook: add "payload" (and its cases below) when NAME_in_t gets it
BEYOND = 1e-3   # relative step beyond (or inside) a limit: well clear of float32 rounding (6e-8)
P_OK = 3e5      # Pa, a plausible pressure
WARMUP = 50     # good calls before the bad ones; a multiple of the inner-rate multiple (5), so
                # that the next call is a GPC call


@pytest.fixture(scope="module", params=["double", "float"])
def built(request, tmp_path_factory):
    require_tool("gcc")
    precision = request.param
    tmp = tmp_path_factory.mktemp(f"badin-{precision}")
    # the neutral response: the sensor prediction off (it runs through single-sensor faults; its own
    # tests are tests/test_sensor_predict.py)
    p = harness.prepare(CONFIGS / "paper_rodless.toml", tmp / "gen",
                        (f"codegen.precision={precision}", "codegen.sensor_predict_s=0"))
    lib = build.build_shared_library(p.gen_dir, precision, tmp / "lib")
    return p, lib, precision


def _row(spec, **change):
    """(position, p1, p2, ref) at rest with every ref entry at the position, then ``change``."""
    row = {"position": 0.01, "p1": P_OK, "p2": P_OK + 1e4, "ref": np.full(spec.horizon, 0.01)}
    for k, v in change.items():
        if k.startswith("ref"):
            row["ref"] = row["ref"].copy()
            row["ref"][int(k[3:])] = row["position"] + v if math.isfinite(v) else v
        else:
            row[k] = v
    return row["position"], row["p1"], row["p2"], row["ref"]


def _cases(spec):
    """(id, change, expected) for every field, sign and special value; expected is True
    (BAD_INPUT), False (accepted, no flag) or "ref" (REF_LIMITED, accepted)."""
    lim, pmin, pmax = spec.position_limit, spec.pressure_min_Pa, spec.pressure_max_Pa
    ke_sum = float(np.sum(spec.gpc_ke))   # payload 0, as after init
    pos = _row(spec)[0]
    out = []
    specials = [("nan", math.nan), ("+inf", math.inf), ("-inf", -math.inf)]
    out += [("position+beyond", {"position": lim * (1 + BEYOND)}, True),
            ("position-beyond", {"position": -lim * (1 + BEYOND)}, True),
            ("position+inside", {"position": lim * (1 - BEYOND)}, False),
            ("position-inside", {"position": -lim * (1 - BEYOND)}, False)]
    out += [(f"position{n}", {"position": v}, True) for n, v in specials]
    for f in ("p1", "p2"):
        out += [(f"{f}+beyond", {f: pmax * (1 + BEYOND)}, True), (f"{f}-beyond", {f: pmin * (1 - BEYOND)}, True),
                (f"{f}-negative", {f: -P_OK}, True),
                (f"{f}+inside", {f: pmax * (1 - BEYOND)}, False), (f"{f}-inside", {f: pmin * (1 + BEYOND)}, False)]
        out += [(f"{f}{n}", {f: v}, True) for n, v in specials]
    for i, ke in enumerate(spec.gpc_ke):
        out += [(f"ref{i}{n}", {f"ref{i}": v}, "ref") for n, v in specials]
        if ke != 0.0:
            def move(m):   # the change of entry i (relative to the position) that puts the mean at m
                return (m - pos) * ke_sum / ke
            out += [(f"ref{i}+beyond", {f"ref{i}": move(REF_LIMIT * (1 + BEYOND))}, "ref"),
                    (f"ref{i}-beyond", {f"ref{i}": move(-REF_LIMIT * (1 + BEYOND))}, "ref"),
                    (f"ref{i}+inside", {f"ref{i}": move(REF_LIMIT * (1 - BEYOND))}, False),
                    (f"ref{i}-inside", {f"ref{i}": move(-REF_LIMIT * (1 - BEYOND))}, False)]
    return out


GPC_STATE = ("theta_prev", "dtheta", "ddp", "dp_ref")   # what a skipped GPC sample leaves as it was


def test_every_input_field_is_covered(built):
    p, lib, precision = built
    c = Controller.from_dir(p.gen_dir, lib, precision)
    names = tuple(name for name, _ in type(c.inp)._fields_)
    assert names == FIELDS, f"NAME_in_t has {names}; add the cases of the new fields to this file"
    ids = {cid for cid, _, _ in _cases(p.spec)}
    for f in ("position", "p1", "p2", *(f"ref{i}" for i in range(p.spec.horizon))):
        for kind in ("+beyond", "-beyond", "nan", "+inf", "-inf"):
            if f.startswith("ref") and "beyond" in kind and p.spec.gpc_ke[int(f[3:])] == 0.0:
                continue   # a zero-weight entry (i < N1 - 1) has no finite limit: only NaN/Inf are bad
            assert f + kind in ids, f + kind


def _warm(step, spec):
    rng = np.random.default_rng(11)
    for k in range(WARMUP):
        theta = 0.01 + 0.002 * math.sin(k / 7)
        step(theta, P_OK + rng.uniform(-1e4, 1e4), P_OK + rng.uniform(-1e4, 1e4), np.full(spec.horizon, 0.02))


def test_generated_c_rejects_each_field_on_both_sides(built):
    p, lib, precision = built
    spec = p.spec
    c = Controller.from_dir(p.gen_dir, lib, precision)
    _warm(c.step, spec)
    assert c.state.phase == 0
    wrong = []
    for cid, change, bad in _cases(spec):
        before = bytes(c.state)
        held = {f: bytes(getattr(c.state, f)) if hasattr(getattr(c.state, f), "_length_") else getattr(c.state, f)
                for f in GPC_STATE}
        row = _row(spec, **change)
        v, dp, ua, st = c.step(*row)
        if bad == "ref":
            skipped = not all(np.isfinite(row[3]))
            now = {f: bytes(getattr(c.state, f)) if hasattr(getattr(c.state, f), "_length_") else getattr(c.state, f)
                   for f in GPC_STATE}
            ok = (st & STATUS_REF_LIMITED and not st & STATUS_BAD_INPUT and math.isfinite(v)
                  and spec.neutral_V + spec.u_min_V <= v <= spec.neutral_V + spec.u_max_V
                  and (now == held) == skipped and c.state.phase == 1 % spec.inner_rate_multiple)
        elif bad:
            # the state is unchanged but the phase, which counts the call (time moves on), and
            # the gap it took (sync bit 4, missed + 1, one more skipped GPC sample on this GPC call)
            advanced = c.state.phase == 1 % spec.inner_rate_multiple
            gap = (c.state.sync, c.state.missed, c.state.gpc_skipped) == (4, 1, 1)
            c.state.phase, c.state.sync, c.state.missed, c.state.gpc_skipped = 0, 0, 0, 0
            # and the plausibility check (issue 16) restarts its wait: a call at neutral, q = 0
            old = type(c.state).from_buffer_copy(before)
            gap = gap and c.state.res_skip == spec.plausibility.plaus_wait and c.state.res_q == 0.0
            c.state.res_skip, c.state.res_z, c.state.res_q = old.res_skip, old.res_z, old.res_q
            ok = gap and (st == STATUS_BAD_INPUT and v == spec.neutral_V and ua == 0.0 and bytes(c.state) == before
                  and dp == c.state.dp_ref and advanced)
        else:
            ok = not st & (STATUS_BAD_INPUT | STATUS_REF_LIMITED)
        ctypes_restore(c, before)   # every case starts from the same state, on a GPC call
        if not ok:
            wrong.append(f"{cid}: status {st}, volts {v}")
    assert not wrong, f"{precision} build:\n" + "\n".join(wrong)


def ctypes_restore(c: Controller, raw: bytes) -> None:
    import ctypes

    ctypes.memmove(ctypes.byref(c.state), raw, len(raw))


@pytest.fixture(scope="module")
def prepared_double(tmp_path_factory):
    return harness.prepare(CONFIGS / "paper_rodless.toml", tmp_path_factory.mktemp("badin-ref") / "gen",
                           ("codegen.precision=double", "codegen.sensor_predict_s=0"))


def test_reference_rejects_each_field_on_both_sides(prepared_double):
    p = prepared_double
    spec = p.spec
    r = ReferenceController(spec, p.plant)
    _warm(r.step, spec)
    assert r.phase == 0
    wrong = []
    for cid, change, bad in _cases(spec):
        snapshot = {k: (v.copy() if isinstance(v, np.ndarray) else list(v) if isinstance(v, list) else v)
                    for k, v in vars(r).items() if not k.startswith("_") and k != "spec"}
        row = _row(spec, **change)
        out = r.step(*row)
        if bad == "ref":
            skipped = not all(np.isfinite(row[3]))
            same_gpc = all(np.array_equal(getattr(r, k), snapshot[k]) for k in GPC_STATE)
            ok = (out.status & STATUS_REF_LIMITED and not out.status & STATUS_BAD_INPUT
                  and math.isfinite(out.valve_voltage) and same_gpc == skipped)
        elif bad:
            advanced = r.phase == 1 % spec.inner_rate_multiple    # the phase counts the call
            gap = (r.sync, r.missed, r.gpc_skipped) == (4, 1, 1)    # and the gap it took
            r.phase, r.sync, r.missed, r.gpc_skipped = 0, 0, 0, 0
            # and the plausibility check (issue 16) restarts its wait: a call at neutral, q = 0
            gap = gap and r.res_skip == spec.plausibility.plaus_wait and r.res_q == 0.0
            r.res_skip, r.res_z, r.res_q = snapshot["res_skip"], snapshot["res_z"], snapshot["res_q"]
            same = gap and all(np.array_equal(getattr(r, k), v) for k, v in snapshot.items())
            ok = (out.status == STATUS_BAD_INPUT and out.valve_voltage == spec.neutral_V and out.u_aux == 0.0
                  and same and advanced)
        else:
            ok = not out.status & (STATUS_BAD_INPUT | STATUS_REF_LIMITED)
        for k, v in snapshot.items():
            setattr(r, k, v)
        if not ok:
            wrong.append(f"{cid}: status {out.status}")
    assert not wrong, "reference:\n" + "\n".join(wrong)
