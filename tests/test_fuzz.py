"""libFuzzer + ASan + UBSan on the generated NAME_step of both shipped configs (tests/fuzz/).

The properties are asserted inside the harness (tests/fuzz/fuzz_step.c, abort() on violation):
valve_voltage finite and within [VALVE_MIN_V, VALVE_MAX_V]; BAD_INPUT on NaN, Inf or out-of-limit
inputs, with the neutral voltage and the state unchanged; SINGULAR -> neutral, SATURATED -> a rail;
a finite state; and after the garbage a run of valid samples that is accepted and matches, bit
for bit, a shadow controller that never saw the garbage.

Bounded: about 5 s of fuzzing per (config, precision), 20 s in all; set PNEUCASCADE_FUZZ_SECONDS
for longer runs, or see docs/benchmarks.md for the on-demand command.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import CONFIGS, REPO, require_tool

sys.path.insert(0, str(REPO / "tests" / "fuzz"))
import build_fuzzer  # noqa: E402  (tests/fuzz/build_fuzzer.py)

SECONDS = float(os.environ.get("PNEUCASCADE_FUZZ_SECONDS", "5"))
SHIPPED = ("paper_rodless", "paper_double_acting")


@pytest.fixture(scope="module")
def gen_dirs(tmp_path_factory) -> dict[str, Path]:
    """generated/NAME when committed, else a fresh generation into a temporary folder."""
    out = {}
    for name in SHIPPED:
        committed = REPO / "generated" / name
        if (committed / f"{name}.h").is_file() and (committed / f"{name}_fl.c").is_file():
            out[name] = committed
        else:
            from pneucascade.codegen.generate import generate
            from pneucascade.config import load_config

            target = tmp_path_factory.mktemp("gen") / name
            generate(load_config(CONFIGS / f"{name}.toml"), target)
            out[name] = target
    return out


def _executed_units(stderr: str) -> int:
    m = re.search(r"stat::number_of_executed_units:\s*(\d+)", stderr)
    return int(m.group(1)) if m else 0


@pytest.mark.parametrize("precision", ["float", "double"])
@pytest.mark.parametrize("name", SHIPPED)
def test_fuzz_step_finds_nothing(name: str, precision: str, gen_dirs, tmp_path: Path) -> None:
    require_tool("clang")
    exe = build_fuzzer.build_fuzzer(gen_dirs[name], precision, tmp_path)
    corpus = tmp_path / "corpus"
    build_fuzzer.seed_corpus(corpus, precision)
    proc = build_fuzzer.run_fuzzer(exe, corpus, SECONDS, workdir=tmp_path)
    tail = proc.stderr[-3000:]
    assert "property violated" not in proc.stderr, tail
    assert "ERROR: AddressSanitizer" not in proc.stderr and "runtime error" not in proc.stderr, tail
    assert proc.returncode == 0, tail
    assert not list(tmp_path.glob("crash-*")) and not list(tmp_path.glob("leak-*")), tail
    # it really ran: thousands of inputs (each a sequence of up to 2048 calls)
    assert _executed_units(proc.stderr) > 1000, tail


def test_harness_detects_a_violation(gen_dirs, tmp_path: Path) -> None:
    """The same harness with the voltage bound narrowed to neutral +- 0.5 V must abort on the seeds:
    its assertions are live, and the seeds drive the controller away from neutral."""
    require_tool("clang")
    exe = build_fuzzer.build_fuzzer(gen_dirs["paper_rodless"], "float", tmp_path, defines=("FZ_SELFTEST_BAND=0.5",))
    seeds = build_fuzzer.seed_corpus(tmp_path / "corpus", "float")
    failures = 0
    for seed in seeds:
        proc = subprocess.run([str(exe), str(seed)], cwd=tmp_path, capture_output=True, text=True, timeout=60)
        if proc.returncode != 0:
            # the voltage-range property fires, in the garbage part (P1, or P8 for the instance
            # with the plausibility check active, stepped first) or in the recovery tail
            assert ("property violated: P1 valve_voltage within [min, max]" in proc.stderr
                    or "property violated: P8 valve_voltage finite and in range with the check active" in proc.stderr
                    or "property violated: recovery: valve_voltage valid" in proc.stderr), proc.stderr[-2000:]
            failures += 1
    assert failures == len(seeds)


def test_seeds_exercise_bad_input_and_recovery(gen_dirs, tmp_path: Path) -> None:
    """The unmodified harness accepts its own seeds (garbage bursts between valid runs)."""
    require_tool("clang")
    exe = build_fuzzer.build_fuzzer(gen_dirs["paper_double_acting"], "float", tmp_path)
    for seed in build_fuzzer.seed_corpus(tmp_path / "corpus", "float"):
        proc = subprocess.run([str(exe), str(seed)], cwd=tmp_path, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr[-2000:]


REGRESSIONS = REPO / "tests" / "fuzz" / "regressions"


@pytest.mark.parametrize("case", sorted(p.name for p in REGRESSIONS.glob("*.bin")))
def test_fuzz_regressions_pass(case: str, gen_dirs, tmp_path: Path) -> None:
    """Inputs the fuzzer once failed on, replayed (tests/fuzz/regressions/NAME-PRECISION-what.bin).
    paper_double_acting-float-rest-exit-on-a-rejected-call: a long gap left the rest gains inside
    NAME_gpc_skip, on a BAD_INPUT call, and cleared the GPC's filtered histories there (P2: a
    rejected call changes nothing but the gap); the switch now happens at the gap's anchor."""
    require_tool("clang")
    name, precision = next((n, case[len(n) + 1:].split("-", 1)[0]) for n in SHIPPED if case.startswith(n + "-"))
    exe = build_fuzzer.build_fuzzer(gen_dirs[name], precision, tmp_path)
    proc = subprocess.run([str(exe), str(REGRESSIONS / case)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
