"""The float controller on an emulated Cortex-M4F (qemu-system-arm -M mps2-an386, semihosting)
over a recorded closed-loop input sequence, against the host float build of the same code and
the same replay main (reference: the host x86-64 SSE float arithmetic; both builds use
-ffp-contract=off, so every operation rounds once and the outputs must be bit-identical),
and against the float64 Python reference within the documented float bound."""

from __future__ import annotations

import numpy as np
import pytest

from pneucascade.codegen import build
from tests.support import harness, replay
from pneucascade.codegen.reference import ReferenceController

from conftest import CONFIGS, require_tool, shortfall

FLOAT_STEP_VOLT = 5e-4  # V, as in test_codegen_numerics.py and docs/firmware.md


@pytest.mark.parametrize("config", ["paper_rodless", "paper_double_acting"])
def test_m4_matches_host_bit_for_bit(config, tmp_path):
    require_tool(build.ARM_GCC)
    require_tool("qemu-system-arm")
    p = harness.prepare(CONFIGS / f"{config}.toml", tmp_path)
    rec = replay.as_float32(replay.record_closed_loop(p.spec, p.plant, n_steps=300))
    main = tmp_path / "replay_main.c"
    main.write_text(replay.replay_main_source(p.spec, rec))
    m4 = replay.parse_replay_output(build.run_qemu(build.build_qemu_image(p.gen_dir, main, tmp_path / "m4")))
    host = replay.parse_replay_output(build.run_host(build.build_host_replay(p.gen_dir, main, tmp_path / "host")))
    assert m4.shape == (300, 4) and host.shape == (300, 4)
    assert np.array_equal(m4, host), np.abs(m4 - host).max(axis=0)
    # the run did something: the valve moved and the set-point steps were tracked
    assert np.ptp(m4[:, 0]) > 1.0
    ref = ReferenceController(p.spec, p.plant)
    volts = np.array([ref.step(*row).valve_voltage for row in zip(rec.position, rec.p1, rec.p2, rec.setpoint)])
    assert np.abs(m4[:, 0] - volts).max() <= FLOAT_STEP_VOLT


@pytest.fixture(scope="module")
def rodless_m4_paths(tmp_path_factory):
    """(prepared config, per-path M4 counts) of paper_rodless over a 60-call closed loop, counted once."""
    from tests.support import m4_paths

    require_tool(build.ARM_GCC)
    require_tool("qemu-system-arm")
    tmp = tmp_path_factory.mktemp("m4_paths")
    p = harness.prepare(CONFIGS / "paper_rodless.toml", tmp)
    return p, m4_paths.count_paths(p.spec, p.plant, p.gen_dir, tmp / "m4", n_steps=60)


def test_m4_path_counter_sees_every_path(rodless_m4_paths):
    """The per-path instruction counter of `make bench` (tests/support/m4_paths.py, bench_m4_paths.py):
    every path is reached and counted; the counts are those of the calls (independent check: one
    count per printed call, and a GPC call costs the inner call plus its 50-term preview, at
    least 2 instructions a term, a subtraction and a multiply-add, however the operands are
    loaded; a rejected call costs less than any call that runs the law)."""
    from tests.support import m4_paths

    p, c = rodless_m4_paths
    for name in m4_paths.PATHS:
        assert len(c.path(name)) > 0, name
    inner, gpc = c.path("inner"), c.path("gpc")
    assert gpc.min() >= inner.min() + 2 * p.spec.horizon
    assert c.path("bad_input").max() < inner.min()          # the rejected call skips the law
    assert len(c.closed_loop) == 60 and np.all(c.per_call > 0)


# The goal of issue 18 item 7 (the issue's text; bench_m4_paths.py's WORST_TARGET and MEAN_TARGET).
M4_WORST_GOAL, M4_MEAN_GOAL = 400, 250


@shortfall("measured on 2026-12-21 (session 5, with issue 16's sensor prediction), paper_rodless, `benchmarks/run "
           "m4_paths`: GPC call 499, saturated GPC 550, SINGULAR 564, GPC after 3 skipped samples 596 instructions against "
           "the goal worst <= 400, and a closed-loop mean of 323.0 against <= 250 (double-acting with its rest gains: 542, 594, 603, 634, "
           "342.8; before the prediction 491 / 506 GPC, 315.6 / 326.7 mean). A GPC call is the 284-instruction inner call plus 123 for the 50-term preview and about 90 for the rest of the GPC; issue 16's "
           "checks cost about 85-90 per call; spreading the preview was measured and not shipped (docs/benchmarks.md)")
def test_m4_worst_call_and_mean_meet_the_issue_18_goal(rodless_m4_paths):
    """Issue 18 item 7, on the timing reference: the worst call of every path (the issue's table and
    the GPC calls after gaps: the worst NAME_step call) <= 400 Cortex-M4 instructions and the
    closed-loop mean <= 250, N = 50, plausibility check armed. paper_rodless only (the cheaper
    config; double-acting costs 11-15 more a call), over the fixture's 60-call loop (the bench's
    mean is over 200 calls)."""
    from tests.support import m4_paths

    _, c = rodless_m4_paths
    worst = {name: int(c.path(name).max()) for name in m4_paths.PATHS}
    assert max(worst.values()) <= M4_WORST_GOAL, worst
    assert c.closed_loop.mean() <= M4_MEAN_GOAL, c.closed_loop.mean()
