"""The baselines' tuning search: a grid, then a local refinement, on the nominal chirp.

Fairness rules (docs/cosim.md): each baseline is tuned on the scenario it is compared on (the
``chirp``, nominal plant: the same knowledge of the load as the cascade's design) to minimise the
RMS tracking error, with the same valve-voltage limit, the same sensors, noise and computation
delay as the cascade. A candidate whose pulse run ends with a steady-state error above 1 deg, a
limit cycle above 1 deg, or a non-finite state is rejected, and so is one that commands a valve
rail more than ``MAX_SATURATION`` of the time on the pulse or the chirp: rail-to-rail chattering
at rest minimises the chirp RMS in simulation but would wear out a real valve (the cascade's
default design saturates 2-8 % of the time on the pulse). The winners are written into the
configs' ``[simulation.sliding_mode]`` and ``[simulation.pid]`` tables by
``benchmarks/tune_baselines.py``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import Literal

from pneucascade.config import Config

from .run import simulate

Baseline = Literal["sliding-mode", "pid"]

GRIDS: dict[str, dict[str, tuple]] = {
    "sliding-mode": {"bandwidth_rad_per_s": (15.0, 25.0, 40.0, 60.0),
                     "switching_gain_m_per_s3": (500.0, 1000.0, 2000.0, 4000.0),
                     "boundary_layer_m_per_s2": (5.0, 10.0, 20.0, 40.0),
                     "integral": (False, True)},
    "pid": {"kp_V_per_rad": (2.0, 4.0, 8.0, 16.0, 32.0),
            "kd_V_s_per_rad": (0.0, 0.05, 0.1, 0.2, 0.4),
            "ki_V_per_rad_s": (0.0, 10.0, 40.0)},
}
MAX_SATURATION = 0.10      # largest accepted fraction of samples at a valve rail
REFINE = (0.7, 1.0, 1.4)   # multiplicative local refinement of each float gain, two rounds


@dataclass(frozen=True)
class Trial:
    params: dict
    chirp_rms_deg: float
    accepted: bool


@dataclass(frozen=True)
class TuningResult:
    baseline: str
    best: dict
    best_rms_deg: float
    trials: tuple[Trial, ...]


def _section(baseline: Baseline) -> str:
    return "sliding_mode" if baseline == "sliding-mode" else "pid"


def with_gains(cfg: Config, baseline: Baseline, params: dict) -> Config:
    """``cfg`` with the baseline's ``[simulation.*]`` gains replaced by ``params``."""
    sec = _section(baseline)
    new = dataclasses.replace(getattr(cfg.simulation, sec), **params)
    return dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, **{sec: new}))


def evaluate(cfg: Config, baseline: Baseline, params: dict) -> Trial:
    """Chirp RMS error [deg] of one candidate, and whether its pulse run is acceptable."""
    c = with_gains(cfg, baseline, params)
    try:
        pulse = simulate(c, "pulse", baseline).metrics
        ok = (pulse.steady_state_error_deg is not None and pulse.steady_state_error_deg <= 1.0
              and pulse.limit_cycle_deg is not None and pulse.limit_cycle_deg <= 1.0
              and pulse.saturation_fraction <= MAX_SATURATION)
        rms = math.inf
        if ok:
            chirp = simulate(c, "chirp", baseline).metrics
            ok = chirp.saturation_fraction <= MAX_SATURATION
            rms = chirp.rms_error_deg if ok else math.inf
    except FloatingPointError:
        ok, rms = False, math.inf
    return Trial(params=dict(params), chirp_rms_deg=rms, accepted=ok)


def tune(cfg: Config, baseline: Baseline) -> TuningResult:
    """Grid search over :data:`GRIDS`, then two rounds of :data:`REFINE` around the best."""
    grid = GRIDS[baseline]
    keys = list(grid)
    trials = [evaluate(cfg, baseline, dict(zip(keys, vals))) for vals in itertools.product(*grid.values())]
    best = min(trials, key=lambda tr: tr.chirp_rms_deg)
    for _ in range(2):
        floats = [k for k in keys if isinstance(best.params[k], float) and best.params[k] > 0]
        for k in floats:
            for f in REFINE:
                if f == 1.0:
                    continue
                cand = dict(best.params, **{k: best.params[k] * f})
                tr = evaluate(cfg, baseline, cand)
                trials.append(tr)
                if tr.chirp_rms_deg < best.chirp_rms_deg:
                    best = tr
    return TuningResult(baseline=baseline, best=best.params, best_rms_deg=best.chirp_rms_deg, trials=tuple(trials))
