"""The vector-kernel pin of pneucascade/__init__.py, which keeps generated/ byte-identical across
x86-64 processors (docs/testing.md "Byte-identical generation"). Each case runs a fresh
interpreter, because the pin only acts before numpy loads."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

PROBE = (
    "import json, os, sys\n"
    "{first}\n"
    "import numpy._core._multiarray_umath as m\n"
    "print(json.dumps({{'x86_v4': bool(m.__cpu_features__.get('X86_V4')),"
    " 'coretype': os.environ.get('OPENBLAS_CORETYPE'),"
    " 'npy': os.environ.get('NPY_DISABLE_CPU_FEATURES')}}))\n"
)


def _probe(first: str, **env: str) -> dict:
    clean = {k: v for k, v in os.environ.items()
             if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES",
                          "PNEUCASCADE_NATIVE_KERNELS")}
    clean.update(env)
    out = subprocess.run([sys.executable, "-c", PROBE.format(first=first)], env=clean,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def _cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            return set(next((ln for ln in f if ln.startswith("flags")), "").split())
    except OSError:
        return set()


AVX2_X86 = platform.machine().lower() in ("x86_64", "amd64") and {"avx2", "fma"} <= _cpu_flags()


def test_importing_pneucascade_first_pins_avx2_kernels():
    got = _probe("import pneucascade")
    if not AVX2_X86:   # elsewhere the Haswell kernels could not run: nothing is set
        assert got["coretype"] is None and got["npy"] is None
        return
    assert got["coretype"] == "Haswell"
    assert got["npy"] == "X86_V4 AVX512_ICL AVX512_SPR"
    # numpy's own registry reports its AVX-512 dispatch target off (not just our variable)
    assert got["x86_v4"] is False


def test_the_pin_never_overrides_the_user():
    got = _probe("import pneucascade", OPENBLAS_CORETYPE="Prescott", NPY_DISABLE_CPU_FEATURES="")
    assert got["coretype"] == "Prescott" and got["npy"] == ""


def test_the_pin_can_be_turned_off_and_is_too_late_after_numpy():
    assert _probe("import pneucascade", PNEUCASCADE_NATIVE_KERNELS="1")["coretype"] is None
    assert _probe("import numpy, pneucascade")["coretype"] is None
