#!/usr/bin/env python3
"""Build and run the libFuzzer harness tests/fuzz/fuzz_step.c against one generated controller.

Used by tests/test_fuzz.py (bounded, a few seconds per build) and on demand for long runs::

    .venv/bin/python tests/fuzz/build_fuzzer.py generated/paper_rodless --precision float --seconds 600

The fuzzer is clang -fsanitize=fuzzer,address,undefined with -fno-sanitize-recover=all, so any
sanitizer report or property violation (abort() in the harness) ends the run with a non-zero exit
code and a crash-* file holding the offending input. Exit code of this script: that of libFuzzer.
"""

from __future__ import annotations

import argparse
import shutil
import struct
import subprocess
import sys
from pathlib import Path
from typing import Literal

import numpy as np

HERE = Path(__file__).resolve().parent
HARNESS = HERE / "fuzz_step.c"
SANITIZE = ("-fsanitize=fuzzer,address,undefined,float-cast-overflow", "-fno-sanitize-recover=all")

Precision = Literal["float", "double"]


def controller_name(gen_dir: Path) -> str:
    """NAME of the controller in ``gen_dir`` (the folder holding NAME.h, NAME.c and NAME_fl.c)."""
    names = sorted(p.name[: -len("_fl.c")] for p in Path(gen_dir).glob("*_fl.c"))
    if len(names) != 1:
        raise FileNotFoundError(f"{gen_dir}: expected exactly one generated controller (NAME_fl.c)")
    return names[0]


def build_fuzzer(gen_dir: Path, precision: Precision, out_dir: Path, *, clang: str = "clang",
                 defines: tuple[str, ...] = ()) -> Path:
    """Compile the harness with the controller of ``gen_dir``; return the fuzzer executable."""
    gen_dir = Path(gen_dir).resolve()
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    name = controller_name(gen_dir)
    (out_dir / "fz_config.h").write_text(
        f"/* written by tests/fuzz/build_fuzzer.py */\n#define FZ_NAME {name}\n#define FZ_UNAME {name.upper()}\n"
        f'#include "{name}.c"\n')
    exe = out_dir / f"fuzz_{name}_{precision}"
    cmd = [clang, "-std=c99", "-g", "-O1", *SANITIZE, "-Wall", "-Wextra", "-Werror", "-Wno-unused-function",
           f"-D{name.upper()}_USE_DOUBLE={1 if precision == 'double' else 0}", *(f"-D{d}" for d in defines),
           "-I", str(out_dir), "-I", str(gen_dir), str(HARNESS), str(gen_dir / f"{name}_fl.c"), "-lm", "-o", str(exe)]
    subprocess.run(cmd, cwd=out_dir, check=True, capture_output=True, text=True)
    return exe


def seed_corpus(corpus: Path, precision: Precision) -> list[Path]:
    """A few hand-made inputs: a burst of garbage (NaN, Inf, denormals, huge) between valid runs."""
    corpus.mkdir(parents=True, exist_ok=True)
    def raw(v: float) -> bytes:  # the bits of NAME_real_t; 1e300 becomes inf in float
        if precision == "double":
            return struct.pack("<d", v)
        with np.errstate(over="ignore"):
            return np.array(v, dtype="<f4").tobytes()

    # every part plausible: position ~0, p1 ~4.0e5 Pa, p2 ~3.5e5 Pa (below the 7e5 Pa supply), ref a
    # quarter of the position limit away (a move: the valve leaves neutral, since the start itself
    # is bumpless, dp_ref seeded from the measured y)
    plausible_all = bytes([0b00_00_00_00, 0x00, 0x80, 0x00, 0x43, 0x00, 0x3A, 0x00, 0xA0])
    nominal = bytes([0b11_11_11_00, 0x00, 0x80])  # plausible position, nominal pressures, ref = position
    seeds = {
        "garbage_burst": plausible_all * 20 + b"".join(bytes([0b01_01_01_01, i, i, i, i]) for i in range(48))
        + plausible_all * 20,
        "raw_bits": plausible_all * 5 + b"".join(bytes([0b10_10_10_10]) + raw(v) * 3 + bytes([3]) + raw(v)
                                                for v in (float("nan"), float("inf"), -float("inf"), 1e300, 5e-324,
                                                          1e-45, -0.0, 3.4e38)) + plausible_all * 5,
        "reset_nan": bytes([0xFF, 1, 0]) + plausible_all * 10 + bytes([0xFF, 2]) + raw(float("nan")) + nominal * 10,
        "saturate": b"".join(bytes([0b00_00_00_00, 0xFF, 0xFF, 0, 0, 0xFF, 0xFF, 0, 0]) for _ in range(40)),
        # set_payload: plausible (about half the maximum), NaN, raw 1e9 and -1, then steps and a reset
        "payload": bytes([0xFE, 0, 0x00, 0x80]) + plausible_all * 10 + bytes([0xFE, 1, 0])
        + bytes([0xFE, 2]) + raw(1e9) + bytes([0xFE, 2]) + raw(-1.0) + plausible_all * 10
        + bytes([0xFF, 0, 0x00, 0x80]) + nominal * 10,
    }
    paths = []
    for name, data in seeds.items():
        path = corpus / name
        path.write_bytes(data)
        paths.append(path)
    return paths


def run_fuzzer(exe: Path, corpus: Path, seconds: float, *, workdir: Path | None = None,
               extra: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    """Run the fuzzer for ``seconds`` (libFuzzer -max_total_time) on ``corpus``; returns the process."""
    workdir = Path(workdir or exe.parent)
    cmd = [str(exe), f"-max_total_time={max(1, int(round(seconds)))}", "-max_len=4096", "-timeout=10",
           "-rss_limit_mb=1024", f"-artifact_prefix={workdir}/", "-print_final_stats=1", *extra, str(corpus)]
    return subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, check=False,
                          timeout=seconds + 120)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gen_dir", type=Path, help="generated/NAME")
    ap.add_argument("--precision", choices=("float", "double"), default="float")
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--out", type=Path, default=Path("build/fuzz"), help="build folder (corpus and crashes here)")
    args = ap.parse_args(argv)
    if shutil.which("clang") is None:
        print("clang is not installed (Debian: clang libclang-rt-14-dev)", file=sys.stderr)
        return 2
    out = args.out / f"{controller_name(args.gen_dir)}_{args.precision}"
    exe = build_fuzzer(args.gen_dir, args.precision, out)
    corpus = out / "corpus"
    seed_corpus(corpus, args.precision)
    proc = run_fuzzer(exe, corpus, args.seconds, workdir=out)
    sys.stdout.write(proc.stdout)
    sys.stderr.write(proc.stderr)
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
