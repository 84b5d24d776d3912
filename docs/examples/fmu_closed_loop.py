#!/usr/bin/env python3
"""Close the loop of the two pneucascade FMUs with fmpy alone (docs/fmu.md).

    pneucascade export-fmu configs/paper_rodless.toml --kind controller --out controller.fmu
    pneucascade export-fmu configs/paper_rodless.toml --kind plant --out plant.fmu
    python docs/examples/fmu_closed_loop.py controller.fmu plant.fmu --stop-time 3

The master is the fixed-step Jacobi scheme a firmware loop has: at each communication point
t_k the plant's measured outputs go to the controller's inputs, the controller's output of the
previous step (the command computed at t_{k-1}) goes to the plant's valve input, and both FMUs
step from t_k to t_k + Ts. That gives the one-sample computation delay of ``pneucascade
simulate``. ``ref[i]`` is the reference at t_k + i outer periods (the GPC preview).
Nothing here imports pneucascade: any FMI 2.0 master can do the same.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def _slave(path: str, name: str):
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    return fmu, {v.name: v.valueReference for v in md.modelVariables}, md


def pulse(t: np.ndarray) -> np.ndarray:
    """+15 deg at 0.5 s, back to 0 at 2.5 s [rad] (the first half of the paper's Fig. 6 pulse)."""
    t = np.asarray(t, dtype=float)
    return np.where((t >= 0.5 - 1e-12) & (t < 2.5 - 1e-12), 15.0 * math.pi / 180.0, 0.0)


def closed_loop(controller_fmu: str, plant_fmu: str, reference: Callable[[np.ndarray], np.ndarray], n_steps: int,
                outer_multiple: int, plant_parameters: dict[str, float] | None = None,
                payload_kg: float = 0.0) -> dict[str, np.ndarray]:
    """Run ``n_steps`` controller periods; returns the logged signals, one row per period.

    ``outer_multiple``: controller periods per GPC period (NAME_INNER_RATE_MULTIPLE, 5 for the
    shipped configs). ``plant_parameters``: start values to override (e.g. added_tip_mass_kg).
    """
    ctl, cv, cmd = _slave(controller_fmu, "controller")
    plant, pv, _ = _slave(plant_fmu, "plant")
    ts = float(cmd.defaultExperiment.stepSize)
    horizon = sum(1 for v in cmd.modelVariables if v.name.startswith("ref["))
    m = outer_multiple
    ref = reference(np.arange(n_steps + m * (horizon + 1)) * ts)
    for fmu in (ctl, plant):
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
    for name, value in (plant_parameters or {}).items():
        plant.setReal([pv[name]], [float(value)])
    plant.enterInitializationMode()
    plant.exitInitializationMode()
    measured = [pv["position"], pv["p1"], pv["p2"]]
    true = [pv["true_position"], pv["true_p1"], pv["true_p2"]]
    inputs = [cv["position"], cv["p1"], cv["p2"]] + [cv[f"ref[{i}]"] for i in range(1, horizon + 1)]
    outputs = [cv["valve_voltage"], cv["dp_ref"], cv["u_aux"]]
    ctl.setReal([cv["position"], cv["payload_kg"]], [plant.getReal(measured)[0], payload_kg])
    ctl.enterInitializationMode()   # the controller resets at the measured start position
    ctl.exitInitializationMode()
    log = {k: np.empty(n_steps) for k in ("t", "true_position", "true_p1", "true_p2", "position", "valve_voltage",
                                          "dp_ref", "u_aux", "valve_applied")}
    status = np.empty(n_steps, dtype=np.int64)
    for k in range(n_steps):
        t = k * ts
        previous = ctl.getReal([cv["valve_voltage"]])          # computed at t_{k-1}
        y = plant.getReal(measured)
        log["t"][k] = t
        log["true_position"][k], log["true_p1"][k], log["true_p2"][k] = plant.getReal(true)
        log["position"][k] = y[0]
        ctl.setReal(inputs, list(y) + list(ref[k + m: k + m * (horizon + 1): m]))
        ctl.doStep(t, ts)
        plant.setReal([pv["valve_V"]], previous)
        plant.doStep(t, ts)
        log["valve_voltage"][k], log["dp_ref"][k], log["u_aux"][k] = ctl.getReal(outputs)
        log["valve_applied"][k] = previous[0]
        status[k] = ctl.getInteger([cv["status"]])[0]
    for fmu in (ctl, plant):
        fmu.terminate()
        fmu.freeInstance()
    log["status"] = status
    return log


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("controller_fmu")
    ap.add_argument("plant_fmu")
    ap.add_argument("--stop-time", type=float, default=3.0, help="seconds to simulate (default 3)")
    ap.add_argument("--outer-multiple", type=int, default=5, help="controller periods per GPC period (default 5)")
    args = ap.parse_args()
    ts = float(read_model_description(args.controller_fmu).defaultExperiment.stepSize)
    log = closed_loop(args.controller_fmu, args.plant_fmu, pulse, int(round(args.stop_time / ts)), args.outer_multiple)
    final = log["true_position"][-1]
    peak = log["true_position"].max()
    print(f"{len(log['t'])} steps of {ts:g} s: peak position {math.degrees(peak):.3f} deg, "
          f"final {math.degrees(final):.3f} deg, valve {log['valve_voltage'].min():.3f} .. "
          f"{log['valve_voltage'].max():.3f} V, status bits seen {int(np.bitwise_or.reduce(log['status']))}")


if __name__ == "__main__":
    main()
