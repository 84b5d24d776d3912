"""One co-simulation run, named: config + scenario + controller -> trajectories and metrics.

This is what ``pneucascade simulate``, ``pneucascade report`` and the robustness command call.
The stages it names: the scenario's design overrides (a fresh design for ``high-gain-step``) ->
the plant model of the *simulated* config (``[plant]`` deviations included) -> the compiled
plant -> the controller (generated C through ctypes, its Python reference, or a baseline) ->
the loop (compiled, :mod:`cosim.cloop`, for the generated C; Python otherwise) -> the metrics.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

from pneucascade.config import Config, apply_overrides, config_hash, config_to_dict
from pneucascade import schema
from pneucascade.errors import ConfigError

from .loop import Engine, Impl, SimResult, angle_to_load, run_loop
from .metrics import Metrics, air_normal_litres, compute_metrics
from .plant import CompiledPlant, compiled_plant, plant_model  # noqa: F401 (re-exported)
from .scenarios import Scenario, get_scenario
from .sensors import sensor_model

ControllerName = Literal["cascade", "sliding-mode", "pid"]
CONTROLLERS: tuple[str, ...] = ("cascade", "sliding-mode", "pid")


@dataclass(frozen=True)
class Run:
    """A finished run: what was simulated, its trajectories and its metrics."""

    config_name: str
    scenario: Scenario
    controller: str
    controller_impl: Impl
    result: SimResult
    metrics: Metrics
    design_overrides: tuple[str, ...]
    payload_kg: float = 0.0
    faults: tuple[str, ...] = ()      # the --fault specs injected (cosim/faults.py)

    def to_json(self) -> dict:
        return {"config": self.config_name, "scenario": self.scenario.name, "controller": self.controller,
                "controller_impl": self.controller_impl, "design_overrides": list(self.design_overrides),
                "payload_kg": self.payload_kg, "payload_told": self.result.payload_told,
                "faults": list(self.faults),
                "metrics": self.metrics.to_json(), "wall_seconds": self.result.wall_seconds,
                "realtime_factor": self.result.realtime_factor, "loop": self.result.engine}


def with_overrides(cfg: Config, overrides: tuple[str, ...], source: str = "scenario") -> Config:
    """``cfg`` with ``--set`` style overrides applied and validated again."""
    if not overrides:
        return cfg
    table = apply_overrides(config_to_dict(cfg), list(overrides), source)
    return schema.build(Config, table, source)


def check_payload(cfg: Config, payload_kg: float) -> float:
    """``payload_kg`` as a float when it is finite and in ``[0, load.max_payload_kg]``; raises
    :class:`ConfigError` naming ``--payload-kg`` otherwise."""
    hi = cfg.load.max_payload_kg
    try:
        m = float(payload_kg)
    except (TypeError, ValueError):
        m = math.nan
    if not (math.isfinite(m) and 0.0 <= m <= hi):
        raise ConfigError("--payload-kg", str(payload_kg),
                          f"must be a finite mass in [0, {hi:g}] kg (load.max_payload_kg)")
    return m


def told_design_config(design_cfg: Config, payload_kg: float) -> Config:
    """The baselines' design config when told the payload: ``load.tip_mass_kg`` + ``payload_kg``."""
    if payload_kg == 0.0:
        return design_cfg
    return with_overrides(design_cfg, (f"load.tip_mass_kg={design_cfg.load.tip_mass_kg + payload_kg!r}",),
                          "--payload-kg")


def make_controller(cfg: Config, design_cfg: Config, scenario: Scenario, controller: ControllerName,
                    impl: Impl, n: int, precision: Literal["float", "double"] | None = None,
                    payload_kg: float = 0.0):
    """The controller object for the loop (see :class:`cosim.loop.LoopController`).

    ``payload_kg`` [kg] told to a baseline: the sliding mode's model (``plant_model``) is built with
    ``load.tip_mass_kg`` increased by it; the PID has no model mass, so telling it changes nothing.
    The cascade is told at run time, through ``set_payload`` (:func:`cosim.loop.run_loop`)."""
    import numpy as np

    ts = cfg.controller.inner_sample_time_s
    t = np.arange(n) * ts
    k = angle_to_load(cfg)
    if controller == "cascade":
        if impl == "pil":
            from .pil import pil_controller

            if precision not in (None, "float"):
                raise ConfigError("--impl", impl, "the Cortex-M4F image is the float build (no double precision)")
            return pil_controller(design_cfg, scenario, n)
        from .cascade import cascade_controller

        return cascade_controller(design_cfg, scenario, n, impl, precision)
    if impl != "python":
        raise ConfigError("--impl", impl, f"the {controller} baseline exists only in Python (use --impl python)")
    ref = scenario.reference(t) * k
    der = scenario.reference_derivatives(t) * k
    if controller == "pid":
        from .pid import PidController

        return PidController(cfg, ref, der[0])
    if controller == "sliding-mode":
        from .sliding_mode import SlidingModeController

        return SlidingModeController(cfg, plant_model(told_design_config(design_cfg, payload_kg)), ref, der)
    raise ConfigError("--controller", controller, f"must be one of {', '.join(CONTROLLERS)}")


def preview_seconds(cfg: Config) -> float:
    """How far ahead [s] the cascade's GPC sees the reference (N2 outer samples); the metric
    windows end this much before each set-point change (see :mod:`cosim.metrics`)."""
    return cfg.controller.gpc.N2 * cfg.controller.sample_time_s


def simulate(cfg: Config, scenario_name: str, controller: ControllerName = "cascade",
             impl: Impl | None = None, precision: Literal["float", "double"] | None = None,
             engine: Engine = "auto", payload_kg: float = 0.0, faults: tuple[str, ...] = (),
             duration_s: float | None = None, plant_cfg: Config | None = None) -> Run:
    """Run one scenario in closed loop.

    ``cfg`` is the testbed as configured (its ``[plant]`` deviations affect only the simulated
    plant). The controller is designed from ``cfg`` with the scenario's design overrides and with
    ``[plant]`` reset to nominal. ``impl`` defaults to "generated-c" for the cascade and "python"
    for the baselines ("pil": the cascade's float build on the emulated Cortex-M4F, :mod:`cosim.pil`);
    ``precision`` of the C build defaults to ``codegen.precision``. ``engine``
    of the loop: "auto" runs the cascade in generated C in the compiled loop (:mod:`cosim.cloop`),
    everything else in the Python loop; "python" forces the Python loop (see :func:`run_loop`).

    ``payload_kg`` [kg, 0 to ``load.max_payload_kg``] is put at the tip in the testbed (on top of
    the scenario's and ``[plant]``'s added mass) and told to the controller: the cascade through
    its ``set_payload`` when it has one, the sliding mode through its model mass (see
    :func:`make_controller`). ``--set plant.added_tip_mass_kg=M`` is the mass it is not told.

    ``faults``: ``--fault`` specs (:mod:`cosim.faults`), injected into the testbed and the sensors;
    a bad spec raises :class:`cosim.faults.FaultSpecError` before any work.

    ``duration_s`` [s] cuts the scenario short (tests that need only its start); None: as defined.

    ``plant_cfg``: simulate this config's testbed (with its ``[plant]``) instead of ``cfg``'s,
    with the controller still designed from ``cfg`` (same sample times): a design from an
    identified config run on the true plant (issue 13).
    """
    from .faults import parse_fault, schedule

    payload_kg = check_payload(cfg, payload_kg)
    scenario = get_scenario(scenario_name)
    if duration_s is not None:
        if not 0.0 < duration_s <= scenario.duration_s:
            raise ConfigError("duration_s", str(duration_s), f"must be in (0, {scenario.duration_s:g}] s")
        scenario = dataclasses.replace(scenario, duration_s=float(duration_s))
    ts = with_overrides(cfg, scenario.design_overrides).controller.inner_sample_time_s
    parsed = tuple(parse_fault(f, scenario.duration_s, ts, cfg.supply.atmospheric_Pa,
                               cfg.supply.pressure_Pa + cfg.plant.supply_pressure_offset_Pa) for f in faults)
    impl = impl or ("generated-c" if controller == "cascade" else "python")
    design_cfg = with_overrides(cfg, scenario.design_overrides)
    sim_cfg = design_cfg   # the loop runs at the design's sample times; [plant] is the user's
    if plant_cfg is not None:
        if plant_cfg.controller.inner_sample_time_s != design_cfg.controller.inner_sample_time_s:
            raise ConfigError("plant config", "controller.inner_sample_time_s", "must equal the design's")
        sim_cfg = plant_cfg
    model = plant_model(sim_cfg)
    plant = compiled_plant(sim_cfg)
    n = int(round(scenario.duration_s / sim_cfg.controller.inner_sample_time_s))
    ctrl = make_controller(sim_cfg, design_cfg, scenario, controller, impl, n, precision, payload_kg)
    x0 = model.sim_rest_state(sim_cfg, 0.0, model.sim_nominal_parameters)
    try:
        result = run_loop(sim_cfg, plant, model.sim_ode, x0, model.sim_nominal_parameters, scenario, ctrl,
                          sensor_model(sim_cfg), sim_cfg.simulation.seed, model.linearized_output, engine,
                          payload_kg=payload_kg, faults=schedule(parsed, n, ts) if parsed else None)
    finally:
        target = getattr(ctrl, "target", None)   # the qemu of a PIL run
        if target is not None:
            target.close()
    metrics = compute_metrics(result.t, result.reference, result.theta, result.volts,
                              cfg.valve.min_voltage_V, cfg.valve.max_voltage_V, scenario.edges(),
                              scenario.plateau_starts(), preview_s=preview_seconds(design_cfg),
                              disturbance_times=[t0 for t0, _ in scenario.tip_mass_events if t0 > 0],
                              air_consumption_NL=air_normal_litres(result.supply_air_kg,
                                                                   cfg.air.reference_density_kg_per_m3))
    return Run(config_name=cfg.name, scenario=scenario, controller=controller, controller_impl=impl,
               result=result, metrics=metrics, design_overrides=scenario.design_overrides, payload_kg=payload_kg,
               faults=tuple(f.spec for f in parsed))
