"""The measurement behind codegen.plausibility_* (issue 16 item 3; docs/firmware.md "Choosing the
thresholds"): the plausibility residual of the controller over the nominal scenarios, the load
sweep and robustness extremes, and the no-false-alarm sweep of the generated C.

    .venv/bin/python benchmarks/plausibility_margins.py [CONFIG ...]

Part 1 runs the Python reference of the C (codegen/reference.py, the same decisions) in the loop
with the latch off (K = 1000) and records, for every call the y check compares, the residual
r = y(k) - y(k-1) - TS z and the predicted change TS |z|, and every position residual. It prints,
per run, the absolute threshold a 5-call run of implausible calls would need at the configured
relative part, ``max over windows of min over the window of (|r| - rel TS |z|)``, and the largest
|ds|. Part 2 runs the committed generated C (compiled loop) over the nominal scenarios, the load
sweep (told and untold, 0 to 5 kg) and 200 robustness samples (seed 0), and counts SENSOR_FAULT.
"""

from __future__ import annotations

import sys

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from pneucascade.codegen import reference as ref_mod
from pneucascade.codegen.spec import STATUS_SENSOR_FAULT
from pneucascade.config import load_config
from pneucascade.cosim.robustness import run_robustness
from pneucascade.cosim.run import simulate, with_overrides
from pneucascade.cosim.scenarios import SCENARIO_NAMES

EXTREMES = (("plant.added_tip_mass_kg=5",), ("plant.valve_flow_scale=0.8", "plant.pressure_noise_scale=2"),
            ("plant.supply_pressure_offset_Pa=-97000", "plant.added_tip_mass_kg=4.84", "plant.friction_scale=1.65",
             "plant.valve_flow_scale=1.19", "plant.dead_volume_scale=1.27"),
            ("plant.supply_pressure_offset_Pa=96167", "plant.added_tip_mass_kg=4.99", "plant.friction_scale=1.29",
             "plant.valve_flow_scale=1.06", "plant.dead_volume_scale=1.11"))


def residuals(cfg, scenario: str, payload_kg: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r, TS |z|, ds) per call of the reference in the loop; NaN where the check does not compare."""
    rec: list[tuple[float, float, float]] = []
    orig = ref_mod.ReferenceController._plausibility

    def spy(self, s, y):
        sp = self.spec
        r = pz = ds = np.nan
        if self.res_skip < sp.plausibility.plaus_wait and self.res_wide == 0:
            r, pz = (y - self.res_y) - sp.step_period_s * self.res_z, sp.step_period_s * abs(self.res_z)
        if self.res_skip == 0:
            ds = (s - self.s_prev) - self.velocity * sp.step_period_s
        rec.append((r, pz, ds))
        return orig(self, s, y)

    ref_mod.ReferenceController._plausibility = spy
    try:
        off = with_overrides(cfg, ("codegen.plausibility_samples=1000", "codegen.plausibility_position_threshold=1e3"),
                             "benchmark")
        simulate(off, scenario, impl="python", engine="python", payload_kg=payload_kg)
    finally:
        ref_mod.ReferenceController._plausibility = orig
    a = np.array(rec)
    return a[:, 0], a[:, 1], a[:, 2]


def needed(r: np.ndarray, pz: np.ndarray, rel: float, k: int) -> float:
    e = np.where(np.isnan(r), -np.inf, np.abs(r) - rel * pz)
    return float(sliding_window_view(e, k).min(axis=1).max())


def main(names: list[str]) -> None:
    for name in names:
        cfg = load_config(f"configs/{name}.toml")
        cg = cfg.codegen
        print(f"== {name}: K = {cg.plausibility_samples}, relative {cg.plausibility_dy_relative}, "
              f"threshold {cg.plausibility_dy_threshold:g}, position {cg.plausibility_position_threshold:g}")
        runs = [(sc, cfg, 0.0) for sc in SCENARIO_NAMES] + [("pulse told 5 kg", cfg, 5.0)]
        runs += [("pulse " + " ".join(o), with_overrides(cfg, o, "benchmark"), 0.0) for o in EXTREMES]
        for label, c, kg in runs:
            try:
                r, pz, ds = residuals(c, label.split()[0], kg)
            except Exception as err:   # high-gain-step of the published K(s) is refused by synthesis
                print(f"  {label:60s} not run: {type(err).__name__}")
                continue
            print(f"  {label:60s} needs {needed(r, pz, cg.plausibility_dy_relative, cg.plausibility_samples):9.1f}"
                  f"  max|ds| {np.nanmax(np.abs(ds)):.2e} m")
        alarms = [sc for sc in SCENARIO_NAMES if _alarm(cfg, sc)]
        for m in (1.0, 2.0, 3.0, 4.0, 5.0):
            alarms += [f"told {m}"] if _alarm(cfg, "pulse", m) else []
            alarms += [f"untold {m}"] if _alarm(with_overrides(cfg, (f"plant.added_tip_mass_kg={m}",), "b"), "pulse") else []
        rb = run_robustness(cfg, 200, seed=0)
        alarms += [f"sample {x.sample.index}" for x in rb.results if x.status_or & STATUS_SENSOR_FAULT]
        print(f"  generated C: SENSOR_FAULT in {alarms or 'no run'} (5 scenarios, 10 sweep runs, 200 samples)")


def _alarm(cfg, scenario: str, payload_kg: float = 0.0) -> bool:
    try:
        st = simulate(cfg, scenario, payload_kg=payload_kg).result.status
    except Exception:
        return False
    return bool(int(np.bitwise_or.reduce(st)) & STATUS_SENSOR_FAULT)


if __name__ == "__main__":
    main(sys.argv[1:] or ["paper_rodless", "paper_double_acting"])
