"""Monte-Carlo robustness of the cascade: the generated C against randomly perturbed testbeds.

The controller is designed once from the config (``[plant]`` at its defaults, as every design
is) and generated as C; every sample then runs the ``pulse`` scenario (Fig. 6: +-15 deg pulses,
a pick-and-place motion) in closed loop against a testbed whose parameters are drawn around the
nominal ones:

=====================  ===============================  ==========================================
quantity               distribution                     testbed parameter (model/cylinder.py)
=====================  ===============================  ==========================================
load at the arm tip    uniform 0 to 5 kg                ``added_tip_mass_kg`` (unknown to design)
supply pressure        nominal + uniform -1 to +1 bar   ``supply_pressure_Pa``
friction               log-uniform x0.5 to x2           ``friction_scale`` (every friction term)
valve flow             uniform x0.8 to x1.2             ``valve_flow_scale`` (sonic conductances)
dead volumes           uniform x0.7 to x1.3             ``dead_volume_scale`` (both chambers)
pressure sensor noise  std x uniform 0 to 2, own seed   ``sensors.pressure_noise_std_Pa``
=====================  ===============================  ==========================================

The paper's goal (section IV and its conclusion): "a precision better than 1 deg for carrying
loads up to 5 kg in pick-and-place applications". A sample's *precision* is the largest
``|reference - angle|`` [deg] of the true arm angle over the last ``metrics.WINDOW_S`` of every
plateau of the pulse (the positioning error at each stop, limit cycle included; the windows are
those of ``cosim.metrics``, ending the GPC preview before the next set-point change); it meets
the goal when it is below :data:`GOAL_DEG`. A sample whose simulation fails (non-finite plant
state) counts as missing the goal, with its error recorded.

Cost: the design, the compiled plant and the controller library are built once, in the parent;
local worker processes (``fork``) inherit them, and each Dask worker builds them once on its
first sample (:mod:`cosim.campaign`), so a sample costs one run of the loop: the compiled loop of
:mod:`cosim.cloop`, as ``simulate`` runs it (about 0.02 s for the 8.5 s pulse).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pneucascade.config import Config

from .campaign import default_jobs

GOAL_DEG = 1.0          # paper, section IV: "a precision better than 1 deg"
SCENARIO = "pulse"      # Fig. 6, the pick-and-place motion


@dataclass(frozen=True)
class Ranges:
    """The sampling ranges (see the module docstring); bounds inclusive."""

    tip_mass_kg: tuple[float, float] = (0.0, 5.0)
    supply_offset_Pa: tuple[float, float] = (-1.0e5, 1.0e5)
    friction_scale: tuple[float, float] = (0.5, 2.0)        # log-uniform
    valve_flow_scale: tuple[float, float] = (0.8, 1.2)
    dead_volume_scale: tuple[float, float] = (0.7, 1.3)
    noise_scale: tuple[float, float] = (0.0, 2.0)


RANGES = Ranges()


@dataclass(frozen=True)
class Sample:
    """One perturbed testbed. Masses kg, pressures Pa, scales dimensionless."""

    index: int
    tip_mass_kg: float
    supply_offset_Pa: float
    friction_scale: float
    valve_flow_scale: float
    dead_volume_scale: float
    noise_scale: float
    noise_seed: int


@dataclass(frozen=True)
class SampleResult:
    """The outcome of one sample; angles in deg. ``error`` is set when the simulation failed."""

    sample: Sample
    precision_deg: float
    steady_state_error_deg: float
    limit_cycle_deg: float
    rms_error_deg: float
    saturation_fraction: float
    meets_goal: bool
    error: str | None = None
    status_or: int = 0      # OR of the controller's status words over the run (SENSOR_FAULT: a false alarm)

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d.update(d.pop("sample"))
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


@dataclass(frozen=True)
class RobustnessResult:
    """All samples of one config, in sample order."""

    config_name: str
    scenario: str
    goal_deg: float
    seed: int
    jobs: int
    wall_seconds: float
    results: tuple[SampleResult, ...]
    backend: str = "local"          # "local" (process pool) or the Dask scheduler's address

    @property
    def fraction_meeting_goal(self) -> float:
        return sum(r.meets_goal for r in self.results) / len(self.results)

    @property
    def failures(self) -> int:
        return sum(r.error is not None for r in self.results)

    def precision_percentiles(self) -> dict[str, float]:
        p = np.array([r.precision_deg for r in self.results])
        return {f"p{q}": float(np.percentile(p, q)) for q in (5, 50, 95)}

    def summary(self) -> dict:
        return {"config": self.config_name, "scenario": self.scenario, "samples": len(self.results),
                "goal_deg": self.goal_deg, "fraction_meeting_goal": self.fraction_meeting_goal,
                "failed_simulations": self.failures, "precision_deg": self.precision_percentiles(),
                "seed": self.seed, "jobs": self.jobs, "backend": self.backend, "wall_seconds": self.wall_seconds,
                "ranges": dataclasses.asdict(RANGES)}

    def to_json(self) -> dict:
        return {**self.summary(), "results": [r.to_json() for r in self.results]}


def draw_samples(n: int, seed: int, ranges: Ranges = RANGES) -> list[Sample]:
    """``n`` samples from ``numpy.random.default_rng(seed)`` (the same seed gives the same samples)."""
    rng = np.random.default_rng(seed)
    u = (lambda lo_hi: float(rng.uniform(*lo_hi)))
    out = []
    for i in range(n):
        lo, hi = ranges.friction_scale
        out.append(Sample(index=i, tip_mass_kg=u(ranges.tip_mass_kg), supply_offset_Pa=u(ranges.supply_offset_Pa),
                          friction_scale=float(math.exp(rng.uniform(math.log(lo), math.log(hi)))),
                          valve_flow_scale=u(ranges.valve_flow_scale), dead_volume_scale=u(ranges.dead_volume_scale),
                          noise_scale=u(ranges.noise_scale), noise_seed=int(rng.integers(0, 2**31 - 1))))
    return out


@dataclass
class Context:
    """What every sample shares: built once (in the parent before the workers fork)."""

    cfg: Config
    scenario: object
    preview_s: float
    model: object
    plant: object
    controller: object
    sensors: object
    n: int


def prepare(cfg: Config, scenario_name: str = SCENARIO) -> Context:
    """Design, generate and compile once: the nominal testbed and the generated C controller."""
    from pneucascade.config import Plant

    from .cascade import cascade_controller
    from .plant import compiled_plant, plant_model
    from .run import preview_seconds, with_overrides
    from .scenarios import get_scenario
    from .sensors import sensor_model

    cfg = dataclasses.replace(cfg, plant=Plant())      # the samples replace [plant]
    scenario = get_scenario(scenario_name)
    # as cosim.run.simulate: the loop runs at the design's inner sample time, and run_loop's
    # engine "auto" runs this generated-C cascade in the compiled loop (cosim/cloop.py)
    sim_cfg = with_overrides(cfg, scenario.design_overrides)
    n = int(round(scenario.duration_s / sim_cfg.controller.inner_sample_time_s))
    controller = cascade_controller(sim_cfg, scenario, n, "generated-c")
    return Context(cfg=sim_cfg, scenario=scenario, preview_s=preview_seconds(sim_cfg), model=plant_model(sim_cfg),
                   plant=compiled_plant(sim_cfg), controller=controller, sensors=sensor_model(sim_cfg), n=n)


def parameter_vector(ctx: Context, s: Sample) -> np.ndarray:
    """The testbed parameter vector of ``s`` (order of ``model.sim_parameter_names``)."""
    values = {"added_tip_mass_kg": s.tip_mass_kg, "supply_pressure_Pa": ctx.cfg.supply.pressure_Pa + s.supply_offset_Pa,
              "friction_scale": s.friction_scale, "valve_flow_scale": s.valve_flow_scale,
              "dead_volume_scale": s.dead_volume_scale}
    return np.array([values[name] for name in ctx.model.sim_parameter_names], dtype=float)


def precision_deg(t: np.ndarray, reference: np.ndarray, theta: np.ndarray, plateau_starts: list[float],
                  preview_s: float = 0.0) -> float:
    """Largest ``|reference - theta|`` [deg] over the last WINDOW_S of every plateau (angles in rad).

    As in :func:`cosim.metrics.compute_metrics`, a window that ends at the next set-point change
    ends ``preview_s`` earlier: the GPC starts moving that long before the change."""
    from .metrics import RAD2DEG, WINDOW_S, window

    t_end = float(t[-1]) + float(t[1] - t[0])
    starts = sorted(plateau_starts)
    worst = 0.0
    for i, t0 in enumerate(starts):
        t1 = starts[i + 1] - preview_s if i + 1 < len(starts) else t_end
        sel = window(t, max(t0, t1 - WINDOW_S), t1)
        if sel.stop > sel.start:
            worst = max(worst, float(np.max(np.abs(reference[sel] - theta[sel]))) * RAD2DEG)
    return worst


def run_sample(ctx: Context, s: Sample) -> SampleResult:
    """One closed-loop run of the pulse against the testbed of ``s``."""
    from .loop import run_loop
    from .metrics import compute_metrics

    cfg, sc = ctx.cfg, ctx.scenario
    p = parameter_vector(ctx, s)
    sensors = dataclasses.replace(ctx.sensors, pressure_noise_std_Pa=cfg.sensors.pressure_noise_std_Pa * s.noise_scale)
    try:
        x0 = ctx.model.sim_rest_state(cfg, 0.0, p)
        res = run_loop(cfg, ctx.plant, ctx.model.sim_ode, x0, p, sc, ctx.controller, sensors, s.noise_seed,
                       ctx.model.linearized_output)
    except FloatingPointError as err:
        nan = math.nan
        return SampleResult(s, math.inf, nan, nan, nan, nan, False, error=str(err))
    m = compute_metrics(res.t, res.reference, res.theta, res.volts, cfg.valve.min_voltage_V, cfg.valve.max_voltage_V,
                        sc.edges(), sc.plateau_starts(), preview_s=ctx.preview_s)
    prec = precision_deg(res.t, res.reference, res.theta, sc.plateau_starts(), ctx.preview_s)
    return SampleResult(sample=s, precision_deg=prec, steady_state_error_deg=float(m.steady_state_error_deg),
                        limit_cycle_deg=float(m.limit_cycle_deg), rms_error_deg=m.rms_error_deg,
                        saturation_fraction=m.saturation_fraction, meets_goal=prec < GOAL_DEG,
                        status_or=int(np.bitwise_or.reduce(res.status)) if res.status is not None else 0)


_CONTEXTS: dict[tuple[str, str], Context] = {}   # per process: (config hash, scenario) -> Context
_LAST: list = [None, None, None]                 # the last (cfg object, scenario, Context) looked up


def context(cfg: Config, scenario_name: str) -> Context:
    """:func:`prepare`, once per process and config (a forked worker inherits the parent's).

    The config hash (about 0.15 ms) is computed once per config object: the tasks of one chunk
    share theirs (pickled once per chunk), and a config is immutable."""
    from pneucascade.config import config_hash

    if _LAST[0] is cfg and _LAST[1] == scenario_name:
        return _LAST[2]
    key = (config_hash(cfg), scenario_name)
    if key not in _CONTEXTS:
        _CONTEXTS.clear()           # one config at a time per process: the libraries stay loaded
        _CONTEXTS[key] = prepare(cfg, scenario_name)
    _LAST[:] = [cfg, scenario_name, _CONTEXTS[key]]
    return _CONTEXTS[key]


def sample_task(task: tuple[Config, str, Sample]) -> SampleResult:
    """One campaign task (cosim/campaign.py): ``(cfg, scenario name, sample)`` -> its result."""
    cfg, scenario_name, s = task
    return run_sample(context(cfg, scenario_name), s)


def run_robustness(cfg: Config, n_samples: int, *, seed: int = 0, jobs: int = 0,
                   progress: Callable[[int, int], None] | None = None,
                   scenario_name: str = SCENARIO, scheduler: str | None = None) -> RobustnessResult:
    """Run ``n_samples`` perturbed testbeds over ``jobs`` local processes (0: every local core), or
    on the Dask cluster at ``scheduler`` (``HOST:PORT``; ``jobs`` is then the cluster's threads).

    ``progress(done, total)`` is called after each finished sample. The results depend only on
    ``seed``, whichever backend ran them.
    """
    from .campaign import cluster_workers, run_tasks

    start = time.perf_counter()
    if scheduler is None:
        jobs = jobs or default_jobs()
        context(cfg, scenario_name)     # built once here; the forked workers inherit it
    else:
        jobs = cluster_workers(scheduler)
    samples = draw_samples(n_samples, seed)
    results = [r for _, r in run_tasks(sample_task, [(cfg, scenario_name, s) for s in samples],
                                       scheduler=scheduler, jobs=jobs, progress=progress)]
    results.sort(key=lambda r: r.sample.index)
    return RobustnessResult(config_name=cfg.name, scenario=scenario_name, goal_deg=GOAL_DEG, seed=seed, jobs=jobs,
                            wall_seconds=time.perf_counter() - start, results=tuple(results),
                            backend=scheduler or "local")


def histogram_png(result: RobustnessResult, path: Path) -> Path:
    """Write the histogram of the samples' precision [deg] with the 1 deg goal; returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    prec = np.array([r.precision_deg for r in result.results])
    finite = prec[np.isfinite(prec)]
    fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=100)
    # a fixed axis up to twice the goal; every sample at or beyond it is counted in the last bin,
    # which is labelled accordingly ("≥ 2°")
    top, bins = 2.0 * GOAL_DEG, 40
    width = top / bins
    ax.hist(np.clip(finite, 0.0, top - width / 2), bins=bins, range=(0.0, top), color="#4477aa", edgecolor="white")
    ticks = [k * GOAL_DEG / 2 for k in range(4)]
    ax.set_xticks(ticks + [top - width / 2], [f"{x:g}°" for x in ticks] + [f"≥ {top:g}°"])
    ax.axvline(GOAL_DEG, color="#cc3311", linestyle="--", label=f"goal: {GOAL_DEG:g} deg (paper)")
    ax.set_xlabel("precision: worst |reference - angle| at rest over the pulse plateaus [deg]")
    ax.set_ylabel("samples")
    failed = f", {result.failures} failed" if result.failures else ""
    ax.set_title(f"{result.config_name}: {len(prec)} perturbed testbeds, "
                 f"{100 * result.fraction_meeting_goal:.1f} % meet the goal{failed}", fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def report_section(cfg: Config, n_samples: int, out_dir: Path, *, seed: int = 0, jobs: int = 0) -> str:
    """Run the robustness study and return an HTML fragment for the report (its PNG in ``out_dir``).

    For ``pneucascade report --robustness-samples N``.
    """
    import html

    res = run_robustness(cfg, n_samples, seed=seed, jobs=jobs)
    png = histogram_png(res, Path(out_dir) / f"{cfg.name}_robustness.png")
    pct = res.precision_percentiles()
    r = RANGES
    return (f"<h3>Monte-Carlo robustness ({len(res.results)} samples, seed {seed})</h3>"
            f"<p>{100 * res.fraction_meeting_goal:.1f} % of the perturbed testbeds meet the paper's "
            f"{GOAL_DEG:g} deg precision goal on the pulse (median precision {pct['p50']:.3g} deg, "
            f"95th percentile {pct['p95']:.3g} deg; {res.failures} failed simulations). "
            f"{html.escape(f'Load {r.tip_mass_kg[0]:g}-{r.tip_mass_kg[1]:g} kg, supply +-1 bar, friction x0.5-x2, ')}"
            f"{html.escape('valve flow +-20 %, dead volumes +-30 %, pressure noise x0-x2')} "
            f"(docs/robustness.md).</p><img src='{png.name}'>")
