"""The sampled closed loop: plant, sensors, controller, DAC, one-sample computation delay.

Timing of sample ``k`` (``t_k = k Ts``):

1. the sensors read the plant state at ``t_k``: the encoder (quantised angle), both pressure
   sensors (noise and offset, drawn from the seeded generator);
2. the controller computes its voltage ``V_k`` from these readings and the reference preview;
3. the valve receives, over ``[t_k, t_{k+1})``, the DAC output of ``V_{k-1}``, computed one
   sample earlier (one-sample computation delay; ``V_{-1}`` is the neutral voltage);
4. the plant advances one sample (compiled RK4, :mod:`cosim.plant`).

The logged output is the true plant state at ``t_k``, beside what the controller saw (the
encoder reading, the measured pressures) and its status word of sample ``k``.

Payload (issue 10): ``payload_kg`` is put at the tip in the testbed (on top of the scenario's and
``[plant]``'s added mass) and told to the controller through its optional ``set_payload(kg)``,
called after ``reset`` and before the first step. A controller without it is not told.

Two engines run these steps: a Python loop (any :class:`LoopController`: the baselines, the
Python reference) and, for the cascade in generated C, the compiled loop of :mod:`cosim.cloop`
(one foreign call per run, same trajectories). ``engine="auto"`` picks the compiled one
whenever the controller offers it (``c_target()`` not None).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal, Protocol

import casadi as ca
import numpy as np

from pneucascade.config import Config

from .faults import NAN, OFFSET, STUCK, FaultSchedule
from .plant import CompiledPlant
from .scenarios import Scenario
from .sensors import SensorModel

Impl = Literal["generated-c", "python", "pil"]   # pil: the M4 image in qemu (cosim/pil.py)
# columns of the per-sample log, the same in the compiled loop (csrc/loop.c, cloop.py)
LOG_NAMES = ("theta", "theta_measured", "p1", "p2", "y_ref", "volts", "volts_applied", "p1_measured",
             "p2_measured", "status")
LOG_COLUMNS = len(LOG_NAMES)
Engine = Literal["auto", "c", "python"]


class LoopController(Protocol):
    """A controller in the loop. Positions in the load coordinate [rad or m], pressures [Pa abs]."""

    name: str
    impl: Impl

    def reset(self, position: float) -> None:
        """Start from rest at ``position``."""

    def step(self, k: int, position: float, p1: float, p2: float) -> tuple[float, float]:
        """Sample ``k``: return (valve voltage [V, absolute], inner reference or NaN)."""

    # Optional, looked up with getattr:
    #   set_payload(kg: float) -> None   the payload [kg] at the tip, called after reset
    #   status_or: int                   OR of the status words; the Python loop reads the word
    #                                    of each sample by zeroing it before the step


@dataclass(frozen=True)
class SimResult:
    """The logged trajectories of one run, one row per controller sample.

    ``theta`` [rad] is the true arm angle (``s / r``; for a linear axis ``s`` [m] divided by the
    pulley radius, so that metrics in degrees stay comparable), ``reference`` the same unit.
    ``y`` is the linearized output (``p1 - p2`` [Pa] or ``A1 p1 - A2 p2`` [N]) of the true
    pressures, ``y_ref`` the controller's inner reference (NaN for the baselines), ``volts`` the
    commanded and ``volts_applied`` the DAC output applied over the sample [V, absolute].
    ``theta_measured`` [rad] is the encoder reading (same scaling as ``theta``), ``p1_measured``,
    ``p2_measured`` [Pa abs] the pressures the controller saw (noise and offset included),
    ``status`` the controller's status word of each sample (0 for a controller without one).
    ``supply_air_kg`` [kg] is the air drawn from the supply over the run (the testbed's meter
    state at the end), ``payload_kg`` [kg] the payload put at the tip and told to the controller,
    ``payload_told`` whether the controller had ``set_payload``.
    ``engine`` says which loop ran ("c" or "python"); ``wall_seconds`` times the loop only.
    """

    t: np.ndarray
    reference: np.ndarray
    theta: np.ndarray
    theta_measured: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    y: np.ndarray
    y_ref: np.ndarray
    volts: np.ndarray
    volts_applied: np.ndarray
    tip_mass_kg: np.ndarray
    y_unit: str
    wall_seconds: float
    engine: str = "python"
    p1_measured: np.ndarray | None = None
    p2_measured: np.ndarray | None = None
    status: np.ndarray | None = None
    supply_air_kg: float = math.nan
    payload_kg: float = 0.0
    payload_told: bool = False
    fault_labels: tuple[str, ...] = ()   # per sample: the active --fault specs, ";"-joined ("" if none)

    @property
    def realtime_factor(self) -> float:
        """Simulated time over wall time."""
        dur = float(self.t[-1] - self.t[0]) + float(self.t[1] - self.t[0])
        return dur / self.wall_seconds if self.wall_seconds > 0 else math.inf


def angle_to_load(cfg: Config) -> float:
    """Load-coordinate units per rad of arm angle: 1 for an arm, the pulley radius [m] for a
    linear axis (whose scenarios are the arm's, scaled by ``s = r theta``)."""
    return 1.0 if cfg.arm.type == "rotary" else cfg.arm.pulley_radius_m


def balanced_rest_state(cfg: Config, sim_ode: ca.Function, x_rest: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``x_rest`` with p1, p2 moved apart (sum kept) so the net force at rest is zero.

    The acceleration is affine in (p1, p2), so one secant step is exact; friction is zero at rest
    in the smoothed model and the end stops are not touched at mid-stroke.
    """
    x = np.array(x_rest, dtype=float)
    a0 = float(sim_ode(x, 0.0, p)[1])
    dx = x.copy()
    dx[2] += 1.0e4
    dx[3] -= 1.0e4
    a1 = float(sim_ode(dx, 0.0, p)[1])
    d = -a0 / (a1 - a0) * 1.0e4
    x[2] += d
    x[3] -= d
    return x


def run_loop(cfg: Config, plant: CompiledPlant, sim_ode: ca.Function, x0: np.ndarray, p_nominal: np.ndarray,
             scenario: Scenario, controller: LoopController, sensors: SensorModel, seed: int,
             linearized_output: Literal["pressure_difference", "force"], engine: Engine = "auto",
             payload_kg: float = 0.0, faults: FaultSchedule | None = None) -> SimResult:
    """Run ``scenario`` in closed loop with ``controller``; see the module docstring for timing.

    ``engine``: "c" (the compiled loop; only for a controller whose ``c_target()`` is not None),
    "python", or "auto" (C when available). ``payload_kg`` [kg]: at the tip in the testbed and
    told to the controller (module docstring). ``faults`` (:mod:`cosim.faults`) act on the sensor
    readings, the DAC, the supply and the controller's reset; a run with faults takes the Python
    loop (the same generated C, one foreign call per sample)."""
    ts = cfg.controller.inner_sample_time_s
    n = int(round(scenario.duration_s / ts))
    t = np.arange(n) * ts
    scale = cfg.arm.pulley_radius_m      # theta = s / r
    coord = angle_to_load(cfg)
    reference = scenario.reference(t)
    # plant parameters per sample: the scenario's tip mass on top of [plant].added_tip_mass_kg
    tip = np.zeros(n)      # scenario.tip_mass(t) on the grid, summed in the same order (same floats)
    for t0, m in scenario.tip_mass_events:
        tip = tip + np.where(t >= t0 - 1e-12, m, 0.0)
    params = np.repeat(p_nominal[None, :].astype(float), n, axis=0)
    params[:, 0] += tip + payload_kg
    faulty = faults is not None and faults.active
    if faulty:
        drop = np.isfinite(faults.supply_Pa)
        params[drop, 1] = faults.supply_Pa[drop]
    params = np.ascontiguousarray(params)
    noise = sensors.pressure_noise(n, seed)
    x = np.ascontiguousarray(balanced_rest_state(cfg, sim_ode, x0, params[0]), dtype=float)
    a1, a2 = cfg.cylinder.area_1_m2, cfg.cylinder.area_2_m2
    c1, c2 = (1.0, 1.0) if linearized_output == "pressure_difference" else (a1, a2)
    neutral = cfg.valve.neutral_voltage_V
    log = np.empty((n, LOG_COLUMNS))
    advance, h, n_sub = plant.advance_ptr()
    p_addr, p_stride = params.ctypes.data, params.strides[0]
    x_addr = x.ctypes.data
    encoder, dac = sensors.encoder, sensors.dac
    step = controller.step
    theta0 = x[0] / scale
    controller.reset(encoder(theta0 * coord))
    set_payload = getattr(controller, "set_payload", None)
    if set_payload is not None:
        set_payload(payload_kg)
    v_applied = dac(neutral)
    target = getattr(controller, "c_target", lambda: None)()
    if engine == "c" and target is None:
        raise ValueError(f"the {controller.name} controller [{controller.impl}] has no compiled loop")
    if faulty:
        if engine == "c":
            raise ValueError("a run with faults takes the Python loop (engine 'auto' or 'python')")
        target = None
    if target is not None and engine != "python":
        from .cloop import run_compiled

        handles, multiple, ref_ext = target
        done, status, wall = run_compiled(plant, handles, multiple, x, params, np.ascontiguousarray(noise),
                                          ref_ext, sensors, scale, coord, neutral, v_applied, log)
        controller.status_or |= status
        if done < n:
            raise FloatingPointError(f"the plant state became non-finite at t = {t[done]:.4f} s")
        engine = "c"
    else:
        engine = "python"
        start = time.perf_counter()
        has_status = hasattr(controller, "status_or")
        status_or = 0
        reset_only = getattr(controller, "reset_only", controller.reset)
        last: list[float | None] = [None, None, None]   # last good position, p1, p2 (stuck faults)
        for k in range(n):
            s, p1, p2 = x[0], x[2], x[3]
            pos = encoder(s / scale * coord)
            p1m, p2m = p1 + noise[k, 0], p2 + noise[k, 1]
            if faulty:
                pos, p1m, p2m = _faulted(faults, k, (pos, p1m, p2m), last)
                if faults.reset[k]:
                    reset_only(pos)
            if has_status:
                controller.status_or = 0
            volts, y_ref = step(k, pos, p1m, p2m)
            word = controller.status_or if has_status else 0
            status_or |= word
            log[k] = (s / scale, pos / coord, p1, p2, y_ref, volts, v_applied, p1m, p2m, word)
            if advance(x_addr, v_applied - neutral, p_addr + k * p_stride, h, n_sub):
                if has_status:
                    controller.status_or = status_or
                raise FloatingPointError(f"the plant state became non-finite at t = {t[k]:.4f} s")
            if not (faulty and faults.dac_hold[k]):
                v_applied = dac(volts)
        wall = time.perf_counter() - start
        if has_status:
            controller.status_or = status_or
    p1s, p2s = log[:, 2], log[:, 3]
    return SimResult(t=t, reference=reference, theta=log[:, 0], theta_measured=log[:, 1], p1=p1s, p2=p2s,
                     y=c1 * p1s - c2 * p2s, y_ref=log[:, 4], volts=log[:, 5], volts_applied=log[:, 6],
                     tip_mass_kg=params[:, 0] - p_nominal[0] + cfg.plant.added_tip_mass_kg + cfg.load.tip_mass_kg,
                     y_unit="Pa" if linearized_output == "pressure_difference" else "N", wall_seconds=wall,
                     engine=engine, p1_measured=log[:, 7], p2_measured=log[:, 8],
                     status=log[:, 9].astype(np.uint32), supply_air_kg=float(x[-1]), payload_kg=float(payload_kg),
                     payload_told=set_payload is not None,
                     fault_labels=faults.labels if faulty else ())


def _faulted(faults: FaultSchedule, k: int, readings: tuple[float, float, float], last: list[float | None]
             ) -> tuple[float, float, float]:
    """The readings of sample ``k`` as the faults leave them; ``last`` holds the last good ones
    (None before the first: a reading stuck from the start keeps its first value)."""
    out = list(readings)
    modes = (faults.position[k], faults.p1[k], faults.p2[k])
    for i, mode in enumerate(modes):
        if mode == NAN:
            out[i] = math.nan
        elif mode == STUCK:
            if last[i] is None:
                last[i] = readings[i]
            out[i] = last[i]
        elif mode == OFFSET:
            out[i] = readings[i] + float(faults.position_offset[k])
        else:
            last[i] = readings[i]
    return out[0], out[1], out[2]
