"""The closed loop of the cascade in compiled C: one foreign call per run.

``csrc/loop.c`` (``pc_run_cascade``) does, for every sample, what :func:`cosim.loop.run_loop`'s
Python loop does with :class:`cosim.cascade.CascadeInLoop` and the generated C: encoder, pressure
noise, the reference window, ``NAME_step`` (called through its address in the controller's own
shared library, on the same ``NAME_t`` instance the ctypes binding owns), the log, the plant's
RK4 advance with the previous sample's DAC output, and the DAC. It is compiled into the plant's
library (:class:`cosim.plant.CompiledPlant`), so the plant advance is a direct C call.

The Python side only prepares arrays (parameters, noise, extended reference) and reads the log;
``tests/test_cosim_cloop.py`` checks that both loops give the same trajectories.
"""

from __future__ import annotations

import ctypes
import time

import numpy as np

from pneucascade.codegen.ctypes_binding import CHandles

from .plant import CompiledPlant
from .sensors import SensorModel

# theta, theta_measured, p1, p2, y_ref, volts, volts_applied, p1_measured, p2_measured, status
# (cosim.loop.LOG_NAMES; csrc/loop.c writes the same row)
LOG_COLUMNS = 10


class CtrlLayout(ctypes.Structure):
    """Mirror of ``pc_ctrl_layout_t`` (csrc/loop.c): byte offsets in NAME_in_t / NAME_out_t."""

    _fields_ = [(name, ctypes.c_int64) for name in
                ("real_bytes", "horizon", "multiple", "in_position", "in_p1", "in_p2", "in_ref",
                 "out_voltage", "out_dp_ref", "out_status")]


class LoopIo(ctypes.Structure):
    """Mirror of ``pc_io_t`` (csrc/loop.c): geometry, encoder and DAC numbers, SI."""

    _fields_ = [(name, ctypes.c_double) for name in
                ("scale", "coord", "encoder_q", "neutral_V", "dac_min_V", "dac_max_V", "dac_lsb_V", "v_applied0")]


def _function(plant: CompiledPlant):
    fn = plant.library.pc_run_cascade
    if fn.argtypes is None:
        vp = ctypes.c_void_p
        fn.argtypes = (vp, ctypes.c_int, vp, ctypes.c_int, vp, vp, ctypes.POINTER(LoopIo), vp, vp, vp, vp,
                       ctypes.POINTER(CtrlLayout), ctypes.c_double, ctypes.c_int, vp,
                       ctypes.POINTER(ctypes.c_uint32))
        fn.restype = ctypes.c_int
    return fn


def run_compiled(plant: CompiledPlant, handles: CHandles, multiple: int, x: np.ndarray, params: np.ndarray,
                 noise: np.ndarray, ref_ext: np.ndarray, sensors: SensorModel, scale: float, coord: float,
                 neutral_V: float, v_applied0: float, log: np.ndarray) -> tuple[int, int, float]:
    """Run ``len(log)`` samples of the cascade in C.

    ``x`` (float64, the plant state at t_0) is advanced in place; ``params`` (n, n_params) and
    ``noise`` (n, 2) [Pa] are per sample; ``ref_ext`` [load units] is the reference on the loop's
    grid extended by the preview (``multiple * (horizon + 1)`` samples); ``log`` (n, LOG_COLUMNS) is
    filled, row by row as :data:`cosim.loop.LOG_NAMES` (the status word as a double).
    The controller must already be reset. Returns (samples completed: n, or the index of the
    sample at which the plant state became non-finite; OR of the status words; wall time [s]).
    """
    n = log.shape[0]
    arrays = {"x": x, "params": params, "noise": noise, "ref_ext": ref_ext, "log": log}
    for name, a in arrays.items():
        if a.dtype != np.float64 or not a.flags.c_contiguous:
            raise ValueError(f"{name} must be a C-contiguous float64 array")
    if params.shape[0] < n or noise.shape != (n, 2) or ref_ext.shape[0] < n + multiple * (handles.horizon + 1) \
            or log.shape[1] != LOG_COLUMNS or x.shape[0] != plant.spec.n_states:
        raise ValueError("array shapes do not match the run")
    lay = CtrlLayout(real_bytes=handles.real_bytes, horizon=handles.horizon, multiple=multiple,
                     in_position=handles.in_position, in_p1=handles.in_p1, in_p2=handles.in_p2,
                     in_ref=handles.in_ref, out_voltage=handles.out_voltage, out_dp_ref=handles.out_dp_ref,
                     out_status=handles.out_status)
    io = LoopIo(scale=scale, coord=coord, encoder_q=sensors.encoder_resolution, neutral_V=neutral_V,
                dac_min_V=sensors.dac_min_V, dac_max_V=sensors.dac_max_V, dac_lsb_V=sensors.dac_lsb_V,
                v_applied0=v_applied0)
    status = ctypes.c_uint32(0)
    fn = _function(plant)
    _, h, n_sub = plant.advance_ptr()
    start = time.perf_counter()
    done = fn(x.ctypes.data, n, params.ctypes.data, params.shape[1], noise.ctypes.data, ref_ext.ctypes.data,
              ctypes.byref(io), handles.step, handles.state, handles.inp, handles.out, ctypes.byref(lay), h, n_sub,
              log.ctypes.data, ctypes.byref(status))
    wall = time.perf_counter() - start
    return done, int(status.value), wall
