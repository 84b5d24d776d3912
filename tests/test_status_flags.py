"""The outer anti-windup sees every saturation of the GPC period (issue 18 item 3), the GPC_RAN
flag, out.dp_ref on every path, and the docs' main-loop example against the code (item 6).

Independent expectations: the anti-windup rule as docs/firmware.md states it (a positive GPC move
is dropped when the valve saturated upwards on any call since the last GPC sample), checked
against a twin that got the same calls without the saturating one (so its move shows what the GPC
wanted); the friction feedforward written here from the manifest's formula; the reachable range
from the config's supply and atmospheric pressures; the caller's own tick in the docs example.
"""

from __future__ import annotations

import ctypes
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pneucascade.config import load_config
from tests.support import harness
from pneucascade.codegen.build import STRICT_FLAGS, build_shared_library
from pneucascade.codegen.ctypes_binding import Controller
from pneucascade.codegen.spec import STATUS_BAD_INPUT, STATUS_GPC_RAN, STATUS_SATURATED, STATUS_SINGULAR
from pneucascade.config import load_config

from conftest import CONFIGS, REPO, require_tool


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    require_tool("gcc")
    tmp = tmp_path_factory.mktemp("status")
    p = harness.prepare(CONFIGS / "paper_rodless.toml", tmp, ("codegen.precision=double",))
    lib = build_shared_library(p.gen_dir, "double", tmp / "lib")
    return p, (lambda: Controller.from_dir(p.gen_dir, lib, "double"))


def _copy(dst, src) -> None:
    ctypes.memmove(ctypes.byref(dst.state), ctypes.byref(src.state), ctypes.sizeof(src.state))


REST = (0.0, 3.2e5, 3.0e5)       # position [rad], p1, p2 [Pa]: plausible, unsaturated at rest
PUSH_UP = (0.0, 1.5e5, 6.5e5)    # y far below dp_ref: u_aux > 0, the valve saturates upwards
PUSH_DOWN = (0.0, 6.5e5, 1.5e5)  # y far above: downwards


@pytest.mark.parametrize("call", [1, 2, 3, 4])
def test_anti_windup_sees_every_saturation_of_the_period(built, call):
    """One inner call of the GPC period saturates upwards (call 1..4 of the 5); at the next GPC
    call the reference asks for a positive move. The move is dropped whichever call saturated
    (before issue 18 only call 4, the one just before, counted); a downward saturation does not
    drop it; the twin without the saturating call makes the move."""
    p, make = built
    m = p.spec.inner_rate_multiple
    assert m == 5
    c = make()
    assert c.reset(0.0) == 0
    for _ in range(10 * m):
        c.step(*REST, 0.0)
    assert c.state.phase == 0
    c.step(*REST, 0.0)                               # the GPC call that opens the period
    for kind, sample in (("up", PUSH_UP), ("down", PUSH_DOWN), ("none", REST)):
        d = make()
        _copy(d, c)
        for j in range(1, m):
            st = d.step(*(sample if j == call else REST), 0.0)[3]
            if j == call and kind != "none":
                assert st & STATUS_SATURATED, (kind, j, st)
                assert d.state.saturation == (1 if kind == "up" else 2)
        before = d.state.dp_ref
        v, dp, ua, st = d.step(*REST, 0.05)             # 0.05 rad ahead: the GPC pushes up
        assert st & STATUS_GPC_RAN
        move = d.state.dp_ref - before
        if kind == "none":
            wanted = move
            assert wanted > 1.0e3, wanted               # the GPC wanted a positive move [Pa]
        elif kind == "up":
            assert move == 0.0, move
        else:
            down_move = move
        # a new GPC period: the bits start again from this call's own saturation
        assert d.state.saturation == (1 if st & STATUS_SATURATED and v > 5.0 else 2 if st & STATUS_SATURATED else 0)
    assert down_move == pytest.approx(wanted, rel=1e-12)


def _ff(spec, ref) -> float:
    """The friction feedforward [Pa] of ``ref``: force * clip(gain * (ref[1] - ref[0]), -1, 1)."""
    return spec.ff_force * min(1.0, max(-1.0, spec.ff_gain * (ref[1] - ref[0])))


def test_dp_ref_means_the_same_on_every_path(built):
    """out.dp_ref = clamp(held dp_ref + ff, reachable range) on a plain call, on BAD_INPUT and on
    SINGULAR, and never beyond the reachable y (from the config: +-(ps - p0) for p1 - p2)."""
    p, make = built
    sp = p.spec
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    reach = cfg.supply.pressure_Pa - cfg.supply.atmospheric_Pa
    assert sp.ff_force > 0.0
    ramp = 0.1 + 1.0e-4 * np.arange(sp.horizon)        # a slow ramp: ff partly on
    c = make()
    assert c.reset(0.1) == 0
    for _ in range(3):
        c.step(0.1, 3.2e5, 3.0e5, ramp)
    c.step(0.1, 3.2e5, 3.0e5, ramp)                     # phase 4: not a GPC call
    ff = _ff(sp, ramp)
    assert 0.0 < ff < sp.ff_force
    plain = c.step(0.1, 3.2e5, 3.0e5, ramp)[1] if c.state.phase != 0 else None
    held = c.state.dp_ref
    for label, row in (("bad", (math.nan, 3.2e5, 3.0e5)), ("singular", (0.1, 1.40e6, 1.38e6))):
        d = make()
        _copy(d, c)
        d.state.phase = 1                               # a non-GPC call: dp_ref stays held
        v, dp, ua, st = d.step(*row, ramp)
        assert st & (STATUS_BAD_INPUT if label == "bad" else STATUS_SINGULAR), (label, st)
        assert dp == pytest.approx(held + ff, rel=1e-12), label
    if plain is not None:
        assert plain == pytest.approx(held + ff, rel=1e-12)
    # at the top: a measured y beyond the reachable range seeds dp_ref at the top of the GPC's
    # range, which leaves room for the full feedforward: dp_ref + ff is the reachable maximum, not
    # beyond it, on every path (float rounding included: checked at generation)
    steep = 0.1 + 0.01 * np.arange(sp.horizon)          # ff at its full force
    for label, row in (("plain", (0.1, 3.2e5, 3.0e5)), ("bad", (math.nan, 3.2e5, 3.0e5)),
                       ("singular", (0.1, 1.40e6, 1.38e6))):
        d = make()
        assert d.reset(0.1) == 0
        d.state.phase = 1                               # not a GPC call: dp_ref stays as seeded
        d.step(0.1, 1.2e6, 1.0e5, steep)                # y = 1.1 MPa, beyond the supply's reach
        assert d.state.dp_ref == pytest.approx(reach - sp.ff_force, rel=1e-6)   # stepped in by ulps
        d.state.phase = 1
        dp = d.step(*row, steep)[1]
        assert dp <= sp.ref_max and dp == pytest.approx(reach, rel=1e-6), (label, dp)


EXAMPLE_STUBS = r"""
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <stdint.h>
static uint32_t stub_tick_reads;
static unsigned sensor_fault_count, gpc_samples, misaligned;
static uint32_t tick;
static paper_rodless_real_t encoder_angle_rad(void)
{
    /* read 0 is reset's; read t + 1 is tick t's: a dropout on a GPC tick (15), one between
     * (33), and ticks 60 .. 81 (a long gap) */
    const uint32_t t = stub_tick_reads++;
    if (t == 16u || t == 34u || (t >= 61u && t < 83u)) {
        return (paper_rodless_real_t)NAN;
    }
    return (paper_rodless_real_t)(0.001 * (double)t);
}
static paper_rodless_real_t pressure_sensor_pa(int i) { return (paper_rodless_real_t)(i == 0 ? 3.2e5 : 3.0e5); }
static paper_rodless_real_t trajectory_rad(uint32_t k) { return (paper_rodless_real_t)(0.005 * (double)k); }
static int gripper_changed(void) { return 0; }
static paper_rodless_real_t gripper_payload_kg(void) { return (paper_rodless_real_t)0.0; }
static void dac_write_volts(paper_rodless_real_t v) { if (!(v >= 0.0f && v <= 10.0f)) { exit(3); } }
static void log_gpc_sample(uint32_t k, paper_rodless_real_t dp_ref)
{
    (void)dp_ref;
    gpc_samples++;
    if (tick % PAPER_RODLESS_INNER_RATE_MULTIPLE != 0u || k != tick / PAPER_RODLESS_INNER_RATE_MULTIPLE) {
        misaligned++;
    }
}
"""

EXAMPLE_MAIN = r"""
int main(void)
{
    unsigned n;
    control_init();
    for (n = 0u; n < 200u; ++n) {
        control_tick();
        if (ctl.phase != tick % PAPER_RODLESS_INNER_RATE_MULTIPLE) {
            return 4;
        }
    }
    printf("%u %u %u\n", sensor_fault_count, gpc_samples, misaligned);
    return 0;
}
"""


def test_the_docs_main_loop_example_agrees_with_the_code(tmp_path: Path):
    """docs/firmware.md's 1 kHz example, compiled as printed (strict flags) against the shipped
    paper_rodless, with stub sensors that drop out: its tick advances on every call, BAD_INPUT
    ones included, and stays equal to the controller's phase; every GPC sample (GPC_RAN) falls
    on a tick with tick % 5 == 0 whose k is tick / 5; the dropouts are counted as sensor faults."""
    require_tool("gcc")
    text = (REPO / "docs" / "firmware.md").read_text()
    section = text.split("## Example: a 1 kHz main loop", 1)[1]
    code = re.search(r"```c\n(.*?)```", section, flags=re.S).group(1)
    head, body = code.split("static paper_rodless_t ctl;", 1)
    body = "static paper_rodless_t ctl;" + body.replace("static uint32_t tick;", "")
    body = body.replace("void control_init(void)", "static void control_init(void)")
    body = body.replace("void control_tick(void)", "static void control_tick(void)")
    src = tmp_path / "example.c"
    src.write_text(head + EXAMPLE_STUBS + body + EXAMPLE_MAIN)
    gen = REPO / "generated" / "paper_rodless"
    exe = tmp_path / "example"
    subprocess.run(["gcc", *STRICT_FLAGS, "-O2", "-Wno-unused-function", "-I", str(gen), str(src),
                    str(gen / "paper_rodless.c"), str(gen / "paper_rodless_fl.c"), "-o", str(exe)],
                   cwd=tmp_path, check=True)
    res = subprocess.run([str(exe)], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, (res.returncode, res.stdout, res.stderr)
    faults, gpc, misaligned = (int(x) for x in res.stdout.split())
    assert faults == 1 + 1 + 22 and misaligned == 0
    codegen = load_config(CONFIGS / "paper_rodless.toml").codegen
    if codegen.sensor_predict_s >= 0.022 and codegen.sensor_predict_position:
        # the stub arm moves at 1 rad/s, so every dropout (the longest 22 ms) is bridged by
        # predicted positions (docs/firmware.md "Faults"): all 40 GPC ticks in 200 take their sample
        assert gpc == 40
    else:
        # 40 GPC ticks in 200; not a sample: the dropout on tick 15, the 5 GPC ticks inside the long
        # gap (60 .. 80), and the first GPC tick after it (85: the anchor of the restart)
        assert gpc == 40 - 1 - 5 - 1
