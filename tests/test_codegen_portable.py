"""The generated C's path for compilers that are not gcc or clang, built by gcc with
``-U__GNUC__``: no builtins, no always_inline, no inline assembly, and the sensor bit patterns
read by a byte copy through ``unsigned char`` (NAME_bits; a union read would be undefined in
C++). Reference: the GNU build of the same sources and the same replay main, which
tests/test_codegen_qemu.py checks against the Cortex-M4 bit for bit; the two must agree bit for
bit on every output, over a closed loop with out-of-range readings in it (the bit-pattern range
checks reject them)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pneucascade.codegen import build
from tests.support import harness, replay

from conftest import CONFIGS, REPO

# -Wno-unused-parameter: CasADi's fixed signature passes iw, w and mem, and NAME.c silences that
# with a `#pragma GCC diagnostic` under __GNUC__ only (docs/firmware.md, the MISRA table).
PORTABLE = ("-U__GNUC__", "-Wno-unused-parameter")
STATUS_BAD_INPUT = 2


BAD_CALLS = (40, 41, 60, 90, 150, 170)


def _above(x: float) -> float:
    """The next float32 above float32(x): one ulp beyond a limit, where a wrong low byte of the
    bit pattern decides."""
    return float(np.nextafter(np.float32(x), np.float32(np.inf)))


def _with_bad_readings(rec: replay.Recording, spec) -> replay.Recording:
    """The recording with finite out-of-range readings at BAD_CALLS: positions beyond the limit
    (both signs, one of them by one ulp), pressures above P_MAX (one by one ulp) and below P_MIN."""
    pos, p1, p2 = rec.position.copy(), rec.p1.copy(), rec.p2.copy()
    lim = spec.position_limit
    pos[40], pos[41], pos[60] = 1.5 * lim, -1.5 * lim, _above(lim)
    p1[90], p2[150], p1[170] = 2.0e6, 5.0e3, _above(spec.pressure_max_Pa)
    return dataclasses.replace(rec, position=pos, p1=p1, p2=p2)


@pytest.mark.parametrize("config", ["paper_rodless", "paper_double_acting"])
def test_portable_path_matches_the_gnu_build_bit_for_bit(config, tmp_path):
    p = harness.prepare(CONFIGS / f"{config}.toml", tmp_path)
    rec = replay.as_float32(replay.record_closed_loop(p.spec, p.plant, n_steps=240))
    rec = _with_bad_readings(rec, p.spec)
    main = tmp_path / "replay_main.c"
    main.write_text(replay.replay_main_source(p.spec, rec))
    gnu = replay.parse_replay_output(build.run_host(build.build_host_replay(p.gen_dir, main, tmp_path / "gnu")))
    portable = replay.parse_replay_output(build.run_host(
        build.build_host_replay(p.gen_dir, main, tmp_path / "portable", controller_flags=PORTABLE)))
    assert gnu.shape == (240, 4) and portable.shape == (240, 4)
    assert np.array_equal(gnu, portable), np.argwhere(gnu != portable)[:5]
    status = gnu[:, 3].astype(np.uint32)
    # the injected readings were rejected and the others were not all rejected: the check acted
    assert all(status[k] & STATUS_BAD_INPUT for k in BAD_CALLS)
    assert (status & STATUS_BAD_INPUT == 0).sum() > 200


def test_portable_path_compiles_as_cplusplus(tmp_path):
    gen = REPO / "generated" / "paper_rodless"
    for src in build.sources(gen):
        build.compile_in([build.tool("g++"), "-x", "c++", "-std=c++11", "-Wall", "-Wextra", "-Wpedantic",
                          "-Werror", *PORTABLE, "-O2", "-I", str(gen), "-c", str(src),
                          "-o", str(tmp_path / (src.stem + ".o"))], cwd=tmp_path)
        assert (tmp_path / (src.stem + ".o")).stat().st_size > 0
