"""pneucascade: GPC / H-infinity cascade position control for electropneumatic cylinders.

Stages (each a sub-package, in its own top-level folder of the repository):

* ``pneucascade.model``      -- symbolic CasADi model of valve, chambers, mechanics; the
  feedback-linearization law (model/).
* ``pneucascade.synthesis``  -- LMI regions, H-infinity synthesis, cascade model and GPC (synthesis/).
* ``pneucascade.codegen``    -- static C from CasADi and jinja2 templates (codegen/).
* ``pneucascade.cosim``      -- nonlinear testbed co-simulating the generated C (cosim/).

Stages hand each other frozen dataclasses; none reaches into another's internals.
"""

__version__ = "0.1.0"


def _pin_vector_kernels() -> None:
    """Make numpy and OpenBLAS use the AVX2 kernels on every x86-64 processor that has AVX2.

    The last bits of the valve fit, the LMI synthesis and the GPC algebra depend on the vector
    kernels chosen at run time: on 2026-12-21 an AVX-512 machine (Intel Xeon, numpy dispatching
    X86_V4, OpenBLAS SkylakeX) generated an H-infinity coefficient 0.859158933 where the machine
    that generated the committed files gave 0.859158993, and `generate --check` failed. With
    OpenBLAS forced to its Haswell kernels and numpy's AVX-512 dispatch off, the AVX-512 machine
    repeats the committed generated/ byte for byte (docs/testing.md "Byte-identical generation").

    Both settings are read when numpy loads, so this only acts if numpy is not loaded yet; it
    never overrides a value the user set, and ``PNEUCASCADE_NATIVE_KERNELS=1`` turns it off.
    """
    import os
    import platform
    import sys

    if "numpy" in sys.modules or os.environ.get("PNEUCASCADE_NATIVE_KERNELS") == "1":
        return
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            flags = next((ln for ln in f if ln.startswith("flags")), "").split()
    except OSError:
        return
    if "avx2" not in flags or "fma" not in flags:
        return  # the Haswell kernels would not run here
    os.environ.setdefault("OPENBLAS_CORETYPE", "Haswell")
    # numpy 2.4's dispatch targets above X86_V3 (AVX2 + FMA3)
    os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", "X86_V4 AVX512_ICL AVX512_SPR")


_pin_vector_kernels()
