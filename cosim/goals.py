"""The goal matrix of the smooth-control issue (issue 10), as data, and one candidate's score on it.

The cells (scenario ``pulse``, the generated C in the compiled loop, thresholds of issue 10's goal
table, the same numbers as tests/test_cosim_goals_smooth.py, which checks they agree):

==========================  ==================================================================
run                         goals
==========================  ==================================================================
nominal                     rise <= 45 ms, settling <= 0.24 s, overshoot <= 5 %, sse <= 0.05 deg,
                            valve TV <= 100 V/s, jumps <= 1 %, plateau valve TV <= 10 V/s
told 1, 2, 3, 5 kg          overshoot <= 10 %, settling <= 0.3 s, sse <= 0.05 deg, TV <= 150 V/s,
                            jumps <= 2 %   (payload told through NAME_set_payload)
untold 1, 2, 3, 4, 5 kg     overshoot <= 20 %, settling <= 0.5 s, sse <= 0.1 deg
                            (``plant.added_tip_mass_kg``; untold 0 kg is the nominal run)
N plant samples             precision < 1 deg on every sample (the paper's goal; cosim/robustness.py)
==========================  ==================================================================

Each goal is scored on the worst run of its row. The issue-10 cells that need another design
(``high-gain-step``) or another controller (the sliding-mode comparisons) are not part of a
candidate's score. The three objectives of the Pareto set (all minimised):

* accuracy: the worst steady-state error [deg] over the nominal, told and untold runs;
* valve smoothness: the valve total variation [V/s] of the nominal pulse;
* robustness: the worst precision [deg] over the N plant samples (the nominal run's when N = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pneucascade.config import Config

SCENARIO = "pulse"
TOLD_PAYLOADS_KG = (1.0, 2.0, 3.0, 5.0)
UNTOLD_PAYLOADS_KG = (1.0, 2.0, 3.0, 4.0, 5.0)


@dataclass(frozen=True)
class Goal:
    """``metric`` of the worst run of ``group`` must be <= ``limit`` (``<`` when ``strict``)."""

    name: str
    group: str          # "nominal", "told", "untold", "samples"
    metric: str         # a cosim.metrics.Metrics field, or "precision_deg"
    limit: float
    strict: bool = False


# issue 10, item 5 (goal table); the paper's 1 deg precision for the samples
GOALS: tuple[Goal, ...] = (
    Goal("pulse_rise_time_s", "nominal", "rise_time_s", 0.045),
    Goal("pulse_settling_time_s", "nominal", "settling_time_s", 0.24),
    Goal("pulse_overshoot_pct", "nominal", "overshoot_pct", 5.0),
    Goal("pulse_sse_deg", "nominal", "steady_state_error_deg", 0.05),
    Goal("pulse_valve_tv_V_per_s", "nominal", "valve_total_variation_V_per_s", 100.0),
    Goal("pulse_jump_fraction", "nominal", "valve_jump_fraction", 0.01),
    Goal("pulse_plateau_tv_V_per_s", "nominal", "plateau_valve_total_variation_V_per_s", 10.0),
    Goal("told_overshoot_pct", "told", "overshoot_pct", 10.0),
    Goal("told_settling_time_s", "told", "settling_time_s", 0.3),
    Goal("told_sse_deg", "told", "steady_state_error_deg", 0.05),
    Goal("told_valve_tv_V_per_s", "told", "valve_total_variation_V_per_s", 150.0),
    Goal("told_jump_fraction", "told", "valve_jump_fraction", 0.02),
    Goal("untold_overshoot_pct", "untold", "overshoot_pct", 20.0),
    Goal("untold_settling_time_s", "untold", "settling_time_s", 0.5),
    Goal("untold_sse_deg", "untold", "steady_state_error_deg", 0.1),
    Goal("samples_precision_deg", "samples", "precision_deg", 1.0, strict=True),
)
GOAL_NAMES = tuple(g.name for g in GOALS)
OBJECTIVES = ("accuracy_deg", "valve_tv_V_per_s", "robust_precision_deg")


def _number(v) -> float:
    """A metric as a float: None, NaN and "never" (a time that never happened) count as infinite."""
    if v is None or isinstance(v, str) or math.isnan(float(v)):
        return math.inf
    return float(v)


@dataclass(frozen=True)
class Score:
    """A candidate's worst value per goal, the goals it misses and its objectives."""

    values: dict[str, float]
    misses: tuple[str, ...]
    objectives: dict[str, float]

    @property
    def meets_all(self) -> bool:
        return not self.misses

    @property
    def excess(self) -> float:
        """Sum over the goals of the relative excess ``max(0, value / limit - 1)`` (0 when all met)."""
        total = 0.0
        for g in GOALS:
            v = self.values[g.name]
            total += math.inf if not math.isfinite(v) else max(0.0, v / g.limit - 1.0) if g.limit > 0 else 0.0
        return total


def run_metrics(ctx, *, payload_kg: float = 0.0, untold_kg: float = 0.0):
    """(Metrics, precision [deg]) of one pulse run in the robustness context ``ctx`` (the candidate's
    design, generated C and compiled testbed, :func:`cosim.robustness.prepare`), with ``payload_kg``
    told to the controller and ``untold_kg`` at the tip that it is not told; nominal otherwise.
    The same run as ``simulate`` (tests/test_tune.py checks it), without building the testbed
    again for each untold mass. Raises FloatingPointError on a non-finite plant state."""
    from .loop import run_loop
    from .metrics import compute_metrics
    from .robustness import Sample, parameter_vector, precision_deg

    cfg, sc = ctx.cfg, ctx.scenario
    p = parameter_vector(ctx, Sample(-1, untold_kg, 0.0, 1.0, 1.0, 1.0, 1.0, cfg.simulation.seed))
    x0 = ctx.model.sim_rest_state(cfg, 0.0, p)
    res = run_loop(cfg, ctx.plant, ctx.model.sim_ode, x0, p, sc, ctx.controller, ctx.sensors, cfg.simulation.seed,
                   ctx.model.linearized_output, payload_kg=payload_kg)
    m = compute_metrics(res.t, res.reference, res.theta, res.volts, cfg.valve.min_voltage_V, cfg.valve.max_voltage_V,
                        sc.edges(), sc.plateau_starts(), preview_s=ctx.preview_s)
    return m, precision_deg(res.t, res.reference, res.theta, sc.plateau_starts(), ctx.preview_s)


def nominal_runs(ctx) -> tuple[dict, float]:
    """The goal matrix's runs in ``ctx`` (see :func:`run_metrics`): ({group: [Metrics, ...]},
    the nominal run's precision [deg])."""
    nominal, precision = run_metrics(ctx)
    told = [run_metrics(ctx, payload_kg=kg)[0] for kg in TOLD_PAYLOADS_KG]
    untold = [run_metrics(ctx, untold_kg=kg)[0] for kg in UNTOLD_PAYLOADS_KG]
    return {"nominal": [nominal], "told": told, "untold": [nominal] + untold}, precision


def score(runs: dict, precisions_deg: list[float], nominal_precision_deg: float) -> Score:
    """The worst value of each goal over its runs; ``precisions_deg`` of the plant samples."""
    values: dict[str, float] = {}
    for g in GOALS:
        if g.group == "samples":
            values[g.name] = max(precisions_deg) if precisions_deg else nominal_precision_deg
        else:
            values[g.name] = max(_number(getattr(m, g.metric)) for m in runs[g.group])
    misses = tuple(g.name for g in GOALS
                   if not (values[g.name] < g.limit if g.strict else values[g.name] <= g.limit))
    sse = [_number(m.steady_state_error_deg) for grp in ("nominal", "told", "untold") for m in runs[grp]]
    objectives = {"accuracy_deg": max(sse), "valve_tv_V_per_s": values["pulse_valve_tv_V_per_s"],
                  "robust_precision_deg": values["samples_precision_deg"]}
    return Score(values=values, misses=misses, objectives=objectives)


def pareto_front(points: list[tuple[float, ...]]) -> list[int]:
    """Indices of the non-dominated points (every coordinate minimised; ties kept)."""
    front = []
    for i, a in enumerate(points):
        dominated = any(all(b[k] <= a[k] for k in range(len(a))) and any(b[k] < a[k] for k in range(len(a)))
                        for j, b in enumerate(points) if j != i)
        if not dominated:
            front.append(i)
    return front
