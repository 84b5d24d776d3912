"""The simulated testbed, compiled: model/'s ``sim_ode`` integrated by fixed-step RK4 in C.

Integrator: classical 4th-order Runge-Kutta with a fixed step ``h = Ts / n_sub`` and the valve
command held over the controller sample (zero-order hold, as the DAC does). One RK4 step is
generated from the CasADi SX expression of ``sim_ode`` with CasADi's CodeGenerator;
``csrc/plant_advance.c`` loops over the ``n_sub`` substeps, so each controller sample costs one
ctypes call; the same library holds ``csrc/loop.c``, the whole closed loop of the cascade in one
call (:mod:`cosim.cloop`). The shared library is built by the one compiler wrapper,
:func:`codegen.build.cached_library`, into the one cache, under a hash of its C sources and flags.

Why RK4 at a fixed step: the stiffest modes of the testbed are the smoothed friction at rest
(``Fs / v_eps / M``, about 2.5e3 1/s), the chamber pressure near a laminar valve edge at the end
of stroke and the 90 Hz spool; RK4's real stability bound is ``|lambda| h < 2.78``. The step is
chosen by the halving test in tests/test_cosim_plant.py (see docs/cosim.md).
"""

from __future__ import annotations

import ctypes
import functools
import math
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from pneucascade.codegen.build import cached_library
from pneucascade.config import Config, config_hash

CSRC = Path(__file__).resolve().parent / "csrc"


def rk4_step_function(sim_ode: ca.Function, name: str = "pc_rk4") -> ca.Function:
    """``name(x, u, p, h) -> x_next``: one classical RK4 step of ``sim_ode`` (CasADi SX).

    Built with CasADi's common-subexpression elimination (``cse``): the four stages share the
    valve's edge flows, which the supply meter and the chambers also share; 2049 -> 1394
    operations per step for the shipped configs, the same arithmetic on every value kept."""
    nx = sim_ode.size1_in(0)
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u")
    p = ca.SX.sym("p", sim_ode.size1_in(2))
    h = ca.SX.sym("h")
    k1 = sim_ode(x, u, p)
    k2 = sim_ode(x + 0.5 * h * k1, u, p)
    k3 = sim_ode(x + 0.5 * h * k2, u, p)
    k4 = sim_ode(x + h * k3, u, p)
    return ca.Function(name, [x, u, p, h], [x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)],
                       ["x", "u", "p", "h"], ["x_next"], {"cse": True})


# glibc's fmax/fmin return x when x and y compare equal (so fmax(-0, +0) = -0) and the other operand
# when one is NaN. Written as below they give the same bits for every input (checked against libm
# in tests/test_testbed_fast_forms.py), and gcc can inline them: a libm call each was 17 % of the
# testbed's instructions (callgrind, docs/cosim.md).
_MIN_MAX = {"return fmax(x, y);": "return (x >= y || y != y) ? x : y;",
            "return fmin(x, y);": "return (x <= y || y != y) ? x : y;"}


# The generated RK4 step divides by constants (s / r, v / v_eps, the pressure ratios, ... : 70
# divisions per step) and by values shared between the stages. ``reciprocal-math`` lets gcc
# multiply by the reciprocal instead, for this file only (not loop.c, whose encoder rounding must
# stay the Python loop's arithmetic). The results move by rounding only (about 1e-16 relative per
# operation; over a pulse run 2e-14 deg on the angle, the same valve voltages); the accuracy against
# CVODES is unchanged (tests/test_cosim_plant.py) and a run is about 10 % faster (docs/cosim.md).
# It also applies to pc_tanh (csrc/pc_tanh.h, included there), as tested.
RECIPROCAL_PRAGMA = '#pragma GCC optimize ("reciprocal-math")\n'


def use_pc_tanh(source: str) -> str:
    """The generated step with libm's ``tanh`` replaced by ``pc_tanh`` (csrc/pc_tanh.h: the
    friction's tanh near rest costs half; at most 2.3 ulp from the exact value, glibc's 2.1)."""
    source = re.sub(r"\btanh\(", "pc_tanh(", source)
    return source.replace("#include <math.h>\n", '#include <math.h>\n#include "pc_tanh.h"\n', 1)


def inline_min_max(source: str) -> str:
    """CasADi's generated ``casadi_fmax``/``casadi_fmin`` bodies without the libm call (same values)."""
    for old, new in _MIN_MAX.items():
        if source.count(old) == 1:
            source = source.replace(old, new)
    return source


@dataclass(frozen=True)
class PlantSpec:
    """What the compiled plant was built from."""

    n_states: int
    n_params: int
    sample_time_s: float
    substeps: int
    library: Path

    @property
    def step_s(self) -> float:
        """The RK4 step h [s]."""
        return self.sample_time_s / self.substeps


class CompiledPlant:
    """The testbed ODE advanced one controller sample per call (RK4 in compiled C).

    Parameters
    ----------
    sim_ode : casadi.Function
        ``sim_ode(x, u, p) -> xdot`` from model/ (SX; x, p in model/'s documented order).
    sample_time_s : float
        The controller sample Ts [s].
    substeps : int
        RK4 steps per sample; ``h = Ts / substeps``.
    """

    def __init__(self, sim_ode: ca.Function, sample_time_s: float, substeps: int) -> None:
        fn = rk4_step_function(sim_ode)
        with tempfile.TemporaryDirectory(prefix="pneucascade-gen-") as tmp:
            cg = ca.CodeGenerator("pc_plant.c", {"with_header": True, "casadi_real": "double"})
            cg.add(fn)
            cg.generate(tmp + os.sep)
            sources = {name: (Path(tmp) / name).read_text() for name in ("pc_plant.c", "pc_plant.h")}
        sources["pc_plant.c"] = RECIPROCAL_PRAGMA + use_pc_tanh(inline_min_max(sources["pc_plant.c"]))
        sources["pc_tanh.h"] = (CSRC / "pc_tanh.h").read_text()
        sources["plant_advance.c"] = (CSRC / "plant_advance.c").read_text()
        sources["loop.c"] = (CSRC / "loop.c").read_text()   # the compiled closed loop, cosim/cloop.py
        nx = sim_ode.size1_in(0)
        lib_path = cached_library(sources, {"PC_NX": str(nx)}, "plant")
        self._lib = ctypes.CDLL(str(lib_path))
        self._lib.pc_advance.argtypes = (ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p,
                                         ctypes.c_double, ctypes.c_int)
        self._lib.pc_advance.restype = ctypes.c_int
        if self._lib.pc_check_work() != 0 or self._lib.pc_nx() != nx:
            raise RuntimeError("generated plant work arrays exceed the static buffers of plant_advance.c")
        self.spec = PlantSpec(n_states=nx, n_params=sim_ode.size1_in(2), sample_time_s=sample_time_s,
                              substeps=substeps, library=lib_path)
        self._h = sample_time_s / substeps
        self._n = substeps
        self._advance = self._lib.pc_advance

    @property
    def library(self) -> ctypes.CDLL:
        """The loaded library: ``pc_advance`` and the compiled loop ``pc_run_cascade``."""
        return self._lib

    def advance(self, x: np.ndarray, u_V: float, p: np.ndarray) -> None:
        """Advance ``x`` (float64, C-contiguous; updated in place) by one sample with the valve
        command ``u_V`` [V rel. neutral] and the parameter vector ``p`` (float64) held.

        Raises
        ------
        FloatingPointError
            When the state becomes non-finite (a blown-up simulation).
        """
        if self._advance(x.ctypes.data, u_V, p.ctypes.data, self._h, self._n):
            raise FloatingPointError("the plant state became non-finite")

    def advance_ptr(self):
        """The raw C function and its fixed arguments (h, n_sub), for the hot loop."""
        return self._advance, self._h, self._n


@functools.lru_cache(maxsize=16)
def _plant_model(cfg_hash: str, cfg: Config):
    from pneucascade.model.plant import build_plant

    return build_plant(cfg)


def plant_model(cfg: Config):
    """``model.build_plant(cfg)``, cached per resolved config."""
    return _plant_model(config_hash(cfg), cfg)


@functools.lru_cache(maxsize=16)
def _compiled(cfg_hash: str, cfg: Config) -> CompiledPlant:
    c = cfg.controller
    per_step = max(1, math.ceil(cfg.simulation.plant_substeps / c.inner_rate_multiple))
    return CompiledPlant(plant_model(cfg).sim_ode, c.inner_sample_time_s, per_step)


def compiled_plant(cfg: Config) -> CompiledPlant:
    """The compiled testbed of ``cfg`` (cached per resolved config)."""
    return _compiled(config_hash(cfg), cfg)
