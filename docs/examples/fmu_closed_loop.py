#!/usr/bin/env python3
"""Close the loop of the two pneucascade FMUs (FMI 2.0 or 3.0) with fmpy alone (docs/fmu.md).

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
from fmpy.fmi3 import FMU3Slave


class _Slave:
    """One co-simulation FMU, FMI 2.0 or 3.0, behind the few calls the master needs."""

    def __init__(self, path: str, name: str) -> None:
        md = read_model_description(path)
        self.md, self.fmi3 = md, md.fmiVersion.startswith("3")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        ident, folder = md.coSimulation.modelIdentifier, extract(path)
        if self.fmi3:
            self.fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=folder,
                                 modelIdentifier=ident, instanceName=name)
            self.fmu.instantiate()
        else:
            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=ident, instanceName=name)
            self.fmu.instantiate()
            self.fmu.setupExperiment(startTime=0.0)

    def set(self, names: list[str], values) -> None:
        vrs = [self.vr[n] for n in names]
        (self.fmu.setFloat64 if self.fmi3 else self.fmu.setReal)(vrs, [float(v) for v in values])

    def get(self, names: list[str]) -> list[float]:
        vrs = [self.vr[n] for n in names]
        return list((self.fmu.getFloat64 if self.fmi3 else self.fmu.getReal)(vrs))

    def get_int(self, name: str) -> int:
        return int((self.fmu.getInt32 if self.fmi3 else self.fmu.getInteger)([self.vr[name]])[0])

    def initialize(self) -> None:
        if self.fmi3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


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
    ctl, plant = _Slave(controller_fmu, "controller"), _Slave(plant_fmu, "plant")
    ts = float(ctl.md.defaultExperiment.stepSize)
    horizon = sum(1 for v in ctl.md.modelVariables if v.name.startswith("ref["))
    m = outer_multiple
    ref = reference(np.arange(n_steps + m * (horizon + 1)) * ts)
    names = list((plant_parameters or {}).keys())
    if names:
        plant.set(names, [plant_parameters[n] for n in names])
    plant.initialize()
    measured = ["position", "p1", "p2"]
    inputs = measured + [f"ref[{i}]" for i in range(1, horizon + 1)]
    outputs = ["valve_voltage", "dp_ref", "u_aux"]
    ctl.set(["position", "payload_kg"], [plant.get(["position"])[0], payload_kg])
    ctl.initialize()   # the controller resets at the measured start position
    log = {k: np.empty(n_steps) for k in ("t", "true_position", "true_p1", "true_p2", "position", "valve_voltage",
                                          "dp_ref", "u_aux", "valve_applied")}
    status = np.empty(n_steps, dtype=np.int64)
    for k in range(n_steps):
        t = k * ts
        previous = ctl.get(["valve_voltage"])                  # computed at t_{k-1}
        y = plant.get(measured)
        log["t"][k] = t
        log["true_position"][k], log["true_p1"][k], log["true_p2"][k] = plant.get(["true_position", "true_p1",
                                                                                   "true_p2"])
        log["position"][k] = y[0]
        ctl.set(inputs, list(y) + list(ref[k + m: k + m * (horizon + 1): m]))
        ctl.step(t, ts)
        plant.set(["valve_V"], previous)
        plant.step(t, ts)
        log["valve_voltage"][k], log["dp_ref"][k], log["u_aux"][k] = ctl.get(outputs)
        log["valve_applied"][k] = previous[0]
        status[k] = ctl.get_int("status")
    ctl.close()
    plant.close()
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
