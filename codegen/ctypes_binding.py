"""ctypes binding of a generated controller: NAME_init, NAME_reset, NAME_set_payload and NAME_step.

``Controller(lib, manifest, precision)`` loads a shared library built by
:func:`codegen.build.build_shared_library` and mirrors NAME_t, NAME_in_t and NAME_out_t from
the sizes in manifest.json ("embedded"). One in and one out struct are allocated once and
reused, and the argument types are declared, so a :meth:`Controller.step` costs one foreign
call plus a few field writes (a few microseconds): cheap enough for co-simulation at every
sample. Units as in NAME.h: position [rad or m], pressures [Pa abs], ref [rad or m].

Example::

    lib = build_shared_library(Path("generated/paper_rodless"), "double", Path("build"))
    ctl = Controller.from_dir(Path("generated/paper_rodless"), lib, "double")
    ctl.reset(0.0)
    volts, dp_ref, u_aux, status = ctl.step(theta, p1, p2, ref)   # ref: float or HORIZON floats
"""

from __future__ import annotations

import ctypes
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .render import Precision


def struct_types(manifest: dict[str, Any], precision: Precision) -> tuple[type, type, type]:
    """ctypes mirrors of (NAME_t, NAME_in_t, NAME_out_t) for one generated controller."""
    real = ctypes.c_double if precision == "double" else ctypes.c_float
    emb = manifest["embedded"]
    n = len(emb["hinf_discrete"]["Bd"])
    safe = emb["gpc_safe"]
    n_dtheta = int(safe.get("n_dtheta", len(safe["c_dy"]) - 1))
    n_r = int(safe.get("n_ddp", len(safe["r"])))
    horizon = int(emb["horizon"])
    state: list[tuple[str, Any]] = [("hinf_x", real * n), ("s_prev", real), ("velocity", real), ("theta_prev", real)]
    if n_dtheta > 0:
        state.append(("dtheta", real * n_dtheta))
    if n_r > 0:
        state.append(("ddp", real * n_r))
    state.append(("dp_ref", real))
    n_c = len(safe["c_dy"])
    state += [("gpc_ke", real * horizon)]
    if "rest" in safe:   # the rest gains (codegen/rest_gpc.py): row 0 the payload's c_dy and r, row 1 the rest gains'
        state.append(("gpc_cr", real * (2 * (n_c + len(safe["r"])))))
    else:
        state.append(("gpc_c", real * n_c))
        if len(safe["r"]) > 0:
            state.append(("gpc_r", real * len(safe["r"])))
    state += [("gpc_ke_sum", real), ("payload_kg", real), ("saturation", ctypes.c_uint32), ("phase", ctypes.c_uint32),
              ("sync", ctypes.c_uint32), ("missed", ctypes.c_uint32), ("gpc_skipped", ctypes.c_uint32),
              ("res_y", real), ("res_z", real), ("res_q", real),
              ("res_count", ctypes.c_uint32), ("res_skip", ctypes.c_uint32), ("res_wide", ctypes.c_uint32), ("res_latched", ctypes.c_uint32),
              ("res_p1", real), ("res_p2", real), ("res_n", ctypes.c_uint32),
              ("res_enc", real), ("res_ds", real), ("res_ds2", real), ("pred_s0", real), ("gpc_quiet", ctypes.c_uint32)]
    if "rest" in safe:
        state.append(("gpc_rest", ctypes.c_uint32))

    class State(ctypes.Structure):
        _fields_ = state

    class In(ctypes.Structure):
        _fields_ = [("position", real), ("p1", real), ("p2", real), ("ref", real * horizon)]

    class Out(ctypes.Structure):
        _fields_ = [("valve_voltage", real), ("dp_ref", real), ("u_aux", real), ("status", ctypes.c_uint32)]

    return State, In, Out


@dataclass(frozen=True)
class CHandles:
    """What a C caller of NAME_step needs (cosim/csrc/loop.c): the address of NAME_step, of this
    instance's NAME_t, NAME_in_t and NAME_out_t, the width of a real [bytes], the horizon, and
    the byte offsets of the fields, taken from the ctypes mirrors of :func:`struct_types`."""

    step: int
    state: int
    inp: int
    out: int
    real_bytes: int
    horizon: int
    in_position: int
    in_p1: int
    in_p2: int
    in_ref: int
    out_voltage: int
    out_dp_ref: int
    out_status: int


class Controller:
    """One NAME_t instance inside a loaded shared library."""

    def __init__(self, lib_path: Path, manifest: dict[str, Any], precision: Precision) -> None:
        self.name = manifest["name"]
        self.precision = precision
        self.horizon = int(manifest["horizon"])
        self.lib = ctypes.CDLL(str(lib_path))
        State, In, Out = struct_types(manifest, precision)
        self.state, self.inp, self.out = State(), In(), Out()
        self._real = ctypes.c_double if precision == "double" else ctypes.c_float
        self._dtype = np.float64 if precision == "double" else np.float32
        self._init = getattr(self.lib, f"{self.name}_init")
        self._init.argtypes, self._init.restype = [ctypes.POINTER(State)], None
        self._reset = getattr(self.lib, f"{self.name}_reset")
        self._reset.argtypes, self._reset.restype = [ctypes.POINTER(State), self._real], ctypes.c_uint32
        self._set_payload = getattr(self.lib, f"{self.name}_set_payload")
        self._set_payload.argtypes, self._set_payload.restype = [ctypes.POINTER(State), self._real], ctypes.c_uint32
        self._step = getattr(self.lib, f"{self.name}_step")
        self._step.argtypes = [ctypes.POINTER(State), ctypes.POINTER(In), ctypes.POINTER(Out)]
        self._step.restype = None
        self._pstate, self._pin, self._pout = ctypes.byref(self.state), ctypes.byref(self.inp), ctypes.byref(self.out)
        self._ref = np.frombuffer(self.inp.ref, dtype=self._dtype)  # a view: writes go to the struct
        self.init()

    @classmethod
    def from_dir(cls, gen_dir: Path, lib_path: Path, precision: Precision) -> "Controller":
        """Bind ``lib_path`` using ``gen_dir/manifest.json``."""
        manifest = json.loads((Path(gen_dir) / "manifest.json").read_text())
        return cls(lib_path, manifest, precision)

    def init(self) -> None:
        self._init(self._pstate)

    def c_handles(self) -> CHandles:
        """Raw addresses and layout for calling NAME_step from C on this instance (valid while
        this object lives)."""
        In, Out = type(self.inp), type(self.out)
        return CHandles(step=ctypes.cast(self._step, ctypes.c_void_p).value,
                        state=ctypes.addressof(self.state), inp=ctypes.addressof(self.inp),
                        out=ctypes.addressof(self.out), real_bytes=ctypes.sizeof(self._real),
                        horizon=self.horizon, in_position=In.position.offset, in_p1=In.p1.offset,
                        in_p2=In.p2.offset, in_ref=In.ref.offset, out_voltage=Out.valve_voltage.offset,
                        out_dp_ref=Out.dp_ref.offset, out_status=Out.status.offset)

    def reset(self, position: float) -> int:
        """NAME_reset: at rest at ``position`` [rad or m]; returns the status (0, or BAD_INPUT
        for a bad position: then the first plausible sample gives the position)."""
        return int(self._reset(self._pstate, position))

    def set_payload(self, kg: float) -> int:
        """NAME_set_payload: the payload [kg] at the tip; returns the status (0 or BAD_INPUT)."""
        return int(self._set_payload(self._pstate, kg))

    def step(self, position: float, p1: float, p2: float, ref: Any) -> tuple[float, float, float, int]:
        """NAME_step; returns (valve_voltage [V], dp_ref [Pa or N], u_aux, status).

        ``ref`` is one set-point (fills every entry) or HORIZON future references."""
        inp = self.inp
        inp.position, inp.p1, inp.p2 = position, p1, p2
        self._ref[:] = ref
        self._step(self._pstate, self._pin, self._pout)
        out = self.out
        return out.valve_voltage, out.dp_ref, out.u_aux, out.status
