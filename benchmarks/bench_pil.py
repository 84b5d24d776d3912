"""Processor-in-the-loop (issue 14): wall time of the pulse with the controller on the emulated
Cortex-M4F (qemu mps2-an386, cosim/pil.py), and target instructions per NAME_step.

* Wall time: ``simulate(cfg, "pulse", impl="pil")`` (8500 samples of 1 ms), loop only (the
  SimResult's wall_seconds: every sample's request/response over qemu's stdio plus the host
  testbed), median of 3 runs; beside it the same Python loop with the host float build through
  ctypes (``engine="python"``), so the ratio is the cost of the emulated target and its channel.
* Instructions: qemu 7.2 has no TCG plugins in Debian's package, and icount mode only scales
  the virtual clock (the M4's timers then tick every 40 instructions at 25 MHz: too coarse for
  one call). So the count comes from qemu's own execution log, ``-singlestep -d exec,nochain``,
  which writes one line per executed instruction with its symbol; the lines from the entry of
  NAME_step until the PC is back in its caller are one call (cosim.pil.step_instructions). The
  traced run is the pulse's first edge, 0.8 s of closed loop (800 calls, every 5th a GPC call).

    .venv/bin/python benchmarks/bench_pil.py
"""

from __future__ import annotations

import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
CONFIGS = ("paper_rodless", "paper_double_acting")
RUNS = 3


def wall(cfg) -> tuple[float, float]:
    from pneucascade.cosim.run import simulate

    pil = [simulate(cfg, "pulse", impl="pil").result.wall_seconds for _ in range(RUNS)]
    host = [simulate(cfg, "pulse", precision="float", engine="python").result.wall_seconds for _ in range(RUNS)]
    return statistics.median(pil), statistics.median(host)


def instructions(cfg) -> np.ndarray:
    from pneucascade.cosim import pil
    from pneucascade.cosim.loop import run_loop
    from pneucascade.cosim.plant import compiled_plant, plant_model
    from pneucascade.cosim.scenarios import DEG, Scenario
    from pneucascade.cosim.sensors import sensor_model

    scenario = Scenario("pulse-edge", "Fig. 6", "the pulse's first edge", 0.8, steps=((0.5, 15 * DEG),))
    model, plant = plant_model(cfg), compiled_plant(cfg)
    n = int(round(scenario.duration_s / cfg.controller.inner_sample_time_s))
    with tempfile.TemporaryDirectory(prefix="bench-pil-") as tmp:
        log = Path(tmp) / "trace.log"
        ctrl = pil.pil_controller(cfg, scenario, n, pil.trace_options(log))
        try:
            x0 = model.sim_rest_state(cfg, 0.0, model.sim_nominal_parameters)
            run_loop(cfg, plant, model.sim_ode, x0, model.sim_nominal_parameters, scenario, ctrl, sensor_model(cfg),
                     cfg.simulation.seed, model.linearized_output, "python")
        finally:
            ctrl.target.close()
        counts = np.array(pil.step_instructions(log, cfg.name))
    if len(counts) != n:
        raise RuntimeError(f"{len(counts)} NAME_step calls found in the trace, expected {n}")
    return counts


def run() -> list[dict]:
    from pneucascade.config import load_config

    rows = []
    for name in CONFIGS:
        cfg = load_config(REPO / "configs" / f"{name}.toml")
        w_pil, w_host = wall(cfg)
        rows.append({"name": f"{name}: PIL pulse wall time (M4 in qemu)", "value": round(w_pil, 3), "unit": "s",
                     "target": "", "ok": None,
                     "detail": f"simulate --impl pil, 8500 samples, loop only, median of {RUNS}; the same Python loop "
                               f"with the host float build takes {w_host:.3f} s (x{w_pil / w_host:.1f}); "
                               f"{1e6 * w_pil / 8500:.0f} us per sample"})
        c = instructions(cfg)
        gpc, inner = c[0::5], np.delete(c, np.s_[0::5])   # the GPC runs on the first call and every 5th
        detail = ("qemu -singlestep -d exec,nochain trace, lines from NAME_step entry to the return into pil_step, "
                  "arm-none-eabi-gcc -mcpu=cortex-m4 -mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os -ffp-contract=off, "
                  f"{len(c)} closed-loop calls (pulse edge at 0.5 s)")
        rows.append({"name": f"{name}: PIL M4 instructions per NAME_step (mean)", "value": round(float(c.mean()), 1),
                     "unit": "instr", "target": "", "ok": None,
                     "detail": detail + f"; min {c.min()}, max {c.max()}"})
        rows.append({"name": f"{name}: PIL M4 instructions per GPC call (mean)", "value": round(float(gpc.mean()), 1),
                     "unit": "instr", "target": "", "ok": None,
                     "detail": detail + f"; every 5th call; min {gpc.min()}, max {gpc.max()}"})
        rows.append({"name": f"{name}: PIL M4 instructions per inner-only call (mean)",
                     "value": round(float(inner.mean()), 1), "unit": "instr", "target": "", "ok": None,
                     "detail": detail + f"; min {inner.min()}, max {inner.max()}"})
    return rows


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']}: {row['value']} {row['unit']}; {row['detail']}")
    sys.exit(0)
