"""Open-loop runs of an excitation plan on the testbed (``simulate --open-loop PLAN.csv``).

A plan (format ``pneucascade-plan 1``, written by ``pneucascade experiment``) is a CSV with ``#``
comment lines, the header ``t_s,valve_V`` and one row per step: the absolute valve voltage [V]
from ``t_s`` [s] on (zero-order hold). Other columns are ignored.

Timing of the open-loop run, sample ``k`` at ``t_k = k Ts`` (``Ts`` the inner sample time):

1. the sensors read the plant at ``t_k`` (encoder, both pressure sensors with noise), as in
   :mod:`cosim.loop`;
2. the plan's voltage at ``t_k`` goes through the DAC and is applied over ``[t_k, t_{k+1})``:
   there is no controller, so no computation delay. The logged ``valve_V`` is the plan's value
   (for a closed-loop plan, plus the P term on the encoder reading at ``t_k``, clipped).

With ``plant.blocked_position_m`` set, the piston is clamped there: the testbed ODE with
``ds/dt = dsdot/dt = 0`` and ``s`` at the clamp (the valve experiment of docs/identification.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np

from pneucascade.config import Config
from pneucascade.errors import UserError

from .loop import SimResult, angle_to_load, balanced_rest_state
from .plant import CompiledPlant, plant_model
from .sensors import sensor_model
from .trace import comment_block

PLAN_FORMAT = "pneucascade-plan 1"


class PlanError(UserError):
    """A plan file is unreadable or inconsistent; the message names the file and the row/column."""


@dataclass(frozen=True)
class Plan:
    """A read plan: step times ``t_s`` [s] (strictly increasing, from 0) and absolute voltages
    ``valve_V`` [V]; ``meta`` holds its ``# key: value`` lines."""

    t_s: np.ndarray
    valve_V: np.ndarray
    meta: dict[str, str]

    @property
    def duration_s(self) -> float:
        """The time [s] of the last row: the run covers ``[0, duration_s]``."""
        return float(self.t_s[-1])

    def voltage_at(self, t: np.ndarray) -> np.ndarray:
        """Zero-order hold of the plan at times ``t`` [s]."""
        idx = np.searchsorted(self.t_s, t + 1e-12, side="right") - 1
        return self.valve_V[np.clip(idx, 0, self.t_s.size - 1)]


def read_plan(path: str | Path, cfg: Config) -> Plan:
    """Read and check a plan against ``cfg``'s valve range; raises :class:`PlanError`."""
    name = str(path)
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise PlanError(f"{name}: no such plan file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise PlanError(f"{name}: cannot be read ({err.__class__.__name__})") from None
    meta, i = comment_block(lines)
    if i >= len(lines):
        raise PlanError(f"{name}: no header line (expected t_s,valve_V)")
    header = [h.strip() for h in lines[i].split(",")]
    for col in ("t_s", "valve_V"):
        if col not in header:
            raise PlanError(f"{name}: line {i + 1}: missing column {col} (header must name t_s and valve_V)")
    jt, jv = header.index("t_s"), header.index("valve_V")
    t, v = [], []
    for n, line in enumerate(lines[i + 1:], start=i + 2):
        if not line.strip():
            continue
        cells = line.split(",")
        row = []
        for j, col in ((jt, "t_s"), (jv, "valve_V")):
            try:
                x = float(cells[j])
            except (IndexError, ValueError):
                x = math.nan
            if not math.isfinite(x):
                raise PlanError(f"{name}: line {n}: column {col}: must be a finite number "
                                f"(got {cells[j] if j < len(cells) else 'nothing'!r})")
            row.append(x)
        t.append(row[0])
        v.append(row[1])
    if len(t) < 2:
        raise PlanError(f"{name}: needs at least 2 rows (got {len(t)})")
    if t[0] != 0.0:
        raise PlanError(f"{name}: line {i + 2}: column t_s: must start at 0 s (got {t[0]:g})")
    for k in range(1, len(t)):
        if not t[k] > t[k - 1]:
            raise PlanError(f"{name}: line {i + 2 + k}: column t_s: must increase (got {t[k]:g} after {t[k - 1]:g})")
    lo, hi = cfg.valve.min_voltage_V, cfg.valve.max_voltage_V
    for k, x in enumerate(v):
        if not lo <= x <= hi:
            raise PlanError(f"{name}: line {i + 2 + k}: column valve_V: must be in [{lo:g}, {hi:g}] V, "
                            f"the valve's range (got {x:g})")
    ts = cfg.controller.inner_sample_time_s
    if t[-1] < 10 * ts:
        raise PlanError(f"{name}: lasts {t[-1]:g} s; needs at least 10 samples of {ts:g} s")
    return Plan(t_s=np.array(t), valve_V=np.array(v), meta=meta)


def closed_loop_gain(plan: Plan) -> float:
    """The low-gain P controller of a closed-loop plan [V per load unit] (``# closed_loop_gain_V_per_unit``,
    :mod:`identify.experiments`), 0 for an open-loop plan: ``valve_V = plan - gain * position``."""
    text = plan.meta.get("closed_loop_gain_V_per_unit", "")
    try:
        g = float(text.split()[0]) if text else 0.0
    except ValueError:
        g = math.nan
    if not (math.isfinite(g) and g >= 0.0):
        raise PlanError(f"# closed_loop_gain_V_per_unit: must be a number >= 0 (got {text!r})")
    return g


def blocked_sim_ode(sim_ode: ca.Function) -> ca.Function:
    """``sim_ode`` with the piston clamped: ``ds/dt = dsdot/dt = 0`` (the other rates unchanged,
    so the chambers see the volume at the clamp and no volume change)."""
    x, u, p = (ca.SX.sym(n, sim_ode.size1_in(i)) for i, n in enumerate(("x", "u", "p")))
    xdot = sim_ode(x, u, p)
    out = ca.vertcat(0.0, 0.0, xdot[2:])
    return ca.Function("sim_ode_blocked", [x, u, p], [out], ["x", "u", "p"], ["xdot"])


def run_open_loop(cfg: Config, plan: Plan) -> SimResult:
    """Play ``plan`` on the testbed of ``cfg`` (its ``[plant]`` deviations and sensors included)."""
    model = plant_model(cfg)
    ts = cfg.controller.inner_sample_time_s
    per_step = max(1, math.ceil(cfg.simulation.plant_substeps / cfg.controller.inner_rate_multiple))
    blocked = cfg.plant.blocked_position_m
    ode = model.sim_ode if blocked is None else blocked_sim_ode(model.sim_ode)
    plant = CompiledPlant(ode, ts, per_step)
    n = int(math.floor(plan.duration_s / ts + 1e-9)) + 1
    t = np.arange(n) * ts
    volts = plan.voltage_at(t)
    p = np.ascontiguousarray(model.sim_nominal_parameters, dtype=float)
    s0 = 0.0 if blocked is None else float(blocked)
    x0 = model.sim_rest_state(cfg, s0, p)
    x = np.ascontiguousarray(x0 if blocked is not None else balanced_rest_state(cfg, model.sim_ode, x0, p))
    sensors = sensor_model(cfg)
    noise = sensors.pressure_noise(n, cfg.simulation.seed)
    scale, coord = cfg.arm.pulley_radius_m, angle_to_load(cfg)
    neutral = cfg.valve.neutral_voltage_V
    log = np.empty((n, 7))
    gain = closed_loop_gain(plan)
    lo, hi = cfg.valve.min_voltage_V, cfg.valve.max_voltage_V
    volts = volts.copy()
    start = time.perf_counter()
    for k in range(n):
        s, p1, p2 = x[0], x[2], x[3]
        pos = sensors.encoder(s / scale * coord)
        if gain:
            volts[k] = min(max(volts[k] - gain * pos, lo), hi)
        log[k] = (s / scale, pos / coord, p1, p2, p1 + noise[k, 0], p2 + noise[k, 1], sensors.dac(float(volts[k])))
        plant.advance(x, log[k, 6] - neutral, p)
    wall = time.perf_counter() - start
    a1, a2 = cfg.cylinder.area_1_m2, cfg.cylinder.area_2_m2
    c1, c2 = (1.0, 1.0) if model.linearized_output == "pressure_difference" else (a1, a2)
    nan = np.full(n, math.nan)
    return SimResult(t=t, reference=nan, theta=log[:, 0], theta_measured=log[:, 1], p1=log[:, 2], p2=log[:, 3],
                     y=c1 * log[:, 2] - c2 * log[:, 3], y_ref=nan, volts=volts, volts_applied=log[:, 6],
                     tip_mass_kg=np.full(n, cfg.load.tip_mass_kg + cfg.plant.added_tip_mass_kg),
                     y_unit=model.output_unit, wall_seconds=wall, engine="python", p1_measured=log[:, 4],
                     p2_measured=log[:, 5], status=np.zeros(n, dtype=np.uint32), supply_air_kg=float(x[-1]))


def open_loop_run(cfg: Config, plan: Plan, plan_name: str):
    """A :class:`cosim.run.Run`-shaped record of the open-loop run, for :func:`cosim.trace.write_trace`."""
    result = run_open_loop(cfg, plan)
    label = f"open-loop {plan_name}" + ("" if cfg.plant.blocked_position_m is None
                                        else f" blocked at {cfg.plant.blocked_position_m!r} m")
    return SimpleNamespace(result=result, config_name=cfg.name, scenario=SimpleNamespace(name=label),
                           controller="open-loop", controller_impl="plan", payload_kg=0.0)
