"""Recorded input sequences for the generated controller, and the C main that replays them
(test and benchmark machinery; not part of the shipped package).

:func:`record_closed_loop` runs the Python reference controller against the model's design ODE
(fitted valve, eq. 5 mechanics, RK4) through set-point steps and records what the controller
saw: position [load unit], p1, p2 [Pa] and the set-point. :func:`replay_main_source` renders
``tests/support/templates/replay_main.c.j2``, a main that feeds that sequence to NAME_step and prints every
output's IEEE bits, for the emulated Cortex-M4 and the host.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from pneucascade.codegen.reference import ReferenceController
from pneucascade.codegen.render import render
from pneucascade.codegen.spec import ControllerSpec

from . import TEMPLATES

_LINE = re.compile(r"[0-9a-f]{8}( [0-9a-f]{8}){3}")


@dataclass(frozen=True)
class Recording:
    """Inputs of ``n`` consecutive NAME_step calls (arrays of length n, SI units)."""

    position: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    setpoint: np.ndarray


def record_closed_loop(spec: ControllerSpec, plant: Any, n_steps: int = 300, amplitude: float = 0.2,
                       substeps: int = 4) -> Recording:
    """Closed loop of the reference controller and ``plant.design_ode``: set-point steps of
    +-``amplitude`` [load unit] every 0.5 s. Pressures start at the mid level."""
    ctl = ReferenceController(spec, plant)
    p_mid = 0.5 * (plant.p_supply + plant.p_atm)
    x = np.array([0.0, 0.0, p_mid, p_mid])
    h = spec.step_period_s / substeps
    f = plant.design_ode
    ode = lambda x, u: np.asarray(f(x, u), dtype=float).ravel()  # noqa: E731
    period = max(1, int(round(0.5 / spec.step_period_s)))
    rec = {k: np.empty(n_steps) for k in ("position", "p1", "p2", "setpoint")}
    for k in range(n_steps):
        sp = amplitude * (1.0 if (k // period) % 2 == 0 else -1.0) if k >= 10 else 0.0
        theta = x[0] / spec.s_per_load
        rec["position"][k], rec["p1"][k], rec["p2"][k], rec["setpoint"][k] = theta, x[2], x[3], sp
        out = ctl.step(theta, x[2], x[3], sp)
        u = out.valve_voltage - spec.neutral_V
        for _ in range(substeps):  # RK4, zero-order hold on u
            k1 = ode(x, u)
            k2 = ode(x + h / 2 * k1, u)
            k3 = ode(x + h / 2 * k2, u)
            k4 = ode(x + h * k3, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return Recording(**rec)


def as_float32(rec: Recording) -> Recording:
    """The recording rounded to float32: what a float build actually receives."""
    return Recording(*(np.asarray(a, dtype=np.float32).astype(float) for a in
                       (rec.position, rec.p1, rec.p2, rec.setpoint)))


def replay_main_source(spec: ControllerSpec, rec: Recording) -> str:
    """C source of the replay main (float literals: the float build's exact inputs)."""
    return render("replay_main.c.j2", "float", template_dir=TEMPLATES, name=spec.name, uname=spec.uname,
                  positions=list(rec.position), p1=list(rec.p1), p2=list(rec.p2), setpoints=list(rec.setpoint))


def parse_replay_output(text: str) -> np.ndarray:
    """Lines of 4 hex words -> array (n, 4): valve_voltage, dp_ref, u_aux as float32, status."""
    rows = [line.split() for line in text.splitlines() if _LINE.fullmatch(line.strip())]
    words = np.array([[int(w, 16) for w in r] for r in rows], dtype=np.uint32)
    out = np.empty((len(rows), 4))
    out[:, :3] = words[:, :3].view(np.float32)
    out[:, 3] = words[:, 3]
    return out
