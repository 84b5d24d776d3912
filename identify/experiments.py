"""Excitation plans (``pneucascade experiment CONFIG --kind KIND --out PLAN.csv``).

A plan is a CSV (format ``pneucascade-plan 1``, read by :func:`cosim.openloop.read_plan`): ``#``
lines that say how to run it, the header ``t_s,valve_V`` and one row per sample of the inner
sample time, the absolute valve voltage [V] held from ``t_s`` on. The kinds:

* ``valve``: for a piston blocked at a known position. Steps of +-0.3 to +-4 V about neutral, each
  held long enough for the chambers to reach supply or exhaust, and slow ramps, so that the
  pressure derivatives cover the valve's opening and the pressure ratio range. Run it twice,
  blocked near each end of the stroke (``# blocked_positions_m``): two volumes separate the
  conductance from the dead volumes (at one position only their ratio shows).
* ``motion``: free motion. A square drift of +-``drift`` V about neutral (period 1 s) plus a
  multisine (0.7 to 8.9 Hz) that excites mass, friction and the Stribeck region; the chambers'
  air springs keep the arm within about +-15 deg for the shipped configs.
* ``closed-loop``: the same excitation for rigs where open loop is unsafe: the plan's voltage is
  added to the output of a low-gain position controller (a P term, ``# closed_loop_gain_V_per_unit``)
  holding mid-stroke; the log must record the total valve voltage (what the identifier uses).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from pneucascade.config import Config

Kind = Literal["valve", "motion", "closed-loop"]
KINDS: tuple[str, ...] = ("valve", "motion", "closed-loop")
VALVE_STEPS_V = (0.3, 0.6, 1.0, 2.0, 4.0)   # step amplitudes about neutral [V]
MULTISINE_HZ = (0.7, 1.3, 2.1, 3.4, 5.5, 8.9)


def blocked_positions_m(cfg: Config) -> tuple[float, float]:
    """Where to block the piston [m from mid-stroke]: 70 % of the way to each end."""
    half = 0.5 * cfg.cylinder.stroke_m
    return (-0.7 * half, 0.7 * half)


def valve_plan(cfg: Config, hold_s: float = 0.15) -> np.ndarray:
    """The valve plan's voltages [V abs], one per inner sample."""
    ts = cfg.controller.inner_sample_time_s
    v0 = cfg.valve.neutral_voltage_V
    segs: list[np.ndarray] = [np.full(int(round(hold_s / ts)), v0)]
    n_hold = int(round(hold_s / ts))
    for a in VALVE_STEPS_V:
        for sign in (1.0, -1.0):
            segs.append(np.full(n_hold, v0 + sign * a))
    for a in (1.0, 2.0):   # ramps through neutral, both ways
        n_ramp = int(round(2 * hold_s / ts))
        segs.append(v0 + np.linspace(-a, a, n_ramp))
        segs.append(v0 + np.linspace(a, -a, n_ramp))
    segs.append(np.full(n_hold, v0))
    return np.concatenate(segs)


def motion_plan(cfg: Config, duration_s: float = 8.0, drift_V: float = 0.15, multisine_V: float = 0.3,
                seed: int = 1) -> np.ndarray:
    """The motion plan's voltages [V abs], one per inner sample (see the module docstring)."""
    ts = cfg.controller.inner_sample_time_s
    t = np.arange(int(round(duration_s / ts)) + 1) * ts
    phases = np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi, len(MULTISINE_HZ))
    ms = sum(np.sin(2.0 * math.pi * f * t + ph) for f, ph in zip(MULTISINE_HZ, phases)) / len(MULTISINE_HZ)
    drift = drift_V * np.sign(np.sin(2.0 * math.pi * t / 1.0))
    v = cfg.valve.neutral_voltage_V + drift + multisine_V * ms
    return np.clip(v, cfg.valve.min_voltage_V, cfg.valve.max_voltage_V)


def plan_text(cfg: Config, kind: Kind, duration_s: float | None = None) -> str:
    """The plan of ``kind`` for ``cfg`` as CSV text."""
    ts = cfg.controller.inner_sample_time_s
    unit = "rad" if cfg.arm.type == "rotary" else "m"
    per_m = 1.0 / cfg.arm.pulley_radius_m if cfg.arm.type == "rotary" else 1.0
    if kind == "valve":
        volts = valve_plan(cfg)
        a, b = blocked_positions_m(cfg)
        how = [("run", "clamp the piston, run the plan once at each blocked position, log at the sample time"),
               ("blocked_positions_m", f"{a!r} {b!r}"),
               ("blocked_positions_load", f"{a * per_m!r} {b * per_m!r} {unit}"),
               ("safety", "the clamp must hold the full force A1 p_supply; the arm must not be able to move"),
               ("determines", "valve sonic conductance, critical pressure ratio, dead volumes of both chambers, "
                              "spool bandwidth")]
    else:
        volts = motion_plan(cfg, duration_s or 8.0)
        how = [("run", "arm free, start at rest at mid-stroke, log at the sample time"),
               ("safety", "end stops cushioned; stop at once if the arm nears an end of stroke (use "
                          "--kind closed-loop where open-loop motion is unsafe)"),
               ("determines", "equivalent mass, gravity, Coulomb, static and viscous friction, Stribeck velocity")]
        if kind == "closed-loop":
            gain = 0.5 / (0.25 * cfg.cylinder.stroke_m * per_m)   # 0.5 V at a quarter stroke from mid
            how[0] = ("run", "arm free at mid-stroke; valve_V = plan + gain (mid-stroke - position), clipped to "
                             "the valve range; log the total valve_V")
            how.insert(1, ("closed_loop_gain_V_per_unit", f"{gain!r} V/{unit}"))
    head = [("format", "pneucascade-plan 1"), ("config", cfg.name), ("kind", kind), ("sample_time_s", repr(ts)),
            ("columns", "t_s=s valve_V=V (absolute, held from t_s on)"), *how,
            ("log", "CSV with t_s, valve_V, p1_Pa, p2_Pa, position (load unit, encoder), pressures absolute Pa")]
    lines = [f"# {k}: {v}" for k, v in head] + ["t_s,valve_V"]
    lines += [f"{k * ts!r},{float(v)!r}" for k, v in enumerate(volts)]
    return "\n".join(lines) + "\n"
