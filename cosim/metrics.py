"""Performance metrics of one co-simulation run, in the paper's terms.

Definitions (each edge is a set-point change of the reference; a plateau is the stretch after an
edge, or after the end of a chirp, until the next change):

* ``rise_time_s``, ``settling_time_s`` (band +-2 % of the step), ``overshoot_pct``: as defined
  once in :mod:`pneucascade.step_response` (interpolated crossings; ``inf`` if never risen or
  settled), over each edge's window; the worst (largest) over the scenario's edges.
* ``steady_state_error_deg``: ``|mean(reference - output)|`` over the last ``WINDOW_S`` of each
  plateau; worst over the plateaus.
* ``limit_cycle_deg``: half the peak-to-peak output over the same windows; worst.
* ``rms_error_deg``, ``max_error_deg``: over the whole run (reference steps included).
* ``saturation_fraction``: share of samples whose commanded voltage is at a valve limit.
* ``valve_total_variation_V_per_s``: ``sum |v(k) - v(k-1)|`` of the commanded voltage over every
  pair of consecutive logged samples (the controller rate), divided by the time those pairs span,
  ``(n - 1) Ts`` (the run's duration less one sample): the mean slew of the command. A ramp of
  ``a`` V/s gives ``a``; a square wave of amplitude ``A`` V and frequency ``f`` gives ``4 A f``.
* ``valve_jump_fraction``: share of those pairs with ``|v(k) - v(k-1)| > JUMP_V`` (1 V).
* ``plateau_valve_total_variation_V_per_s``: the same total variation over the steady-state
  windows (below): the sum over the windows of ``sum |dv|`` (pairs inside a window) divided by the
  sum of the windows' spans ``(m_i - 1) Ts``. ``plateau_valve_tv_V_per_s`` (not in the JSON) holds
  each window's own value; its maximum is the worst-window variant.
* ``air_consumption_NL``: the air drawn from the supply over the run [normal litres, ANR,
  ISO 8778]: the testbed's supply-air meter [kg] (model/cylinder.py) divided by the reference
  density ``air.reference_density_kg_per_m3``, times 1000. ``None`` when the run has no meter.

Step metrics are ``None`` for a run without edges (the chirp). The output is the true arm angle
of the simulated plant, not the quantised encoder reading.

A *disturbance* (a load added at the arm tip while the reference is constant, as in ``load-step``)
is not a set-point edge. An edge's window ends at the next disturbance, and each disturbance has
its own metrics over the stretch until the next edge or the end of the run:

* ``disturbance_peak_deg``: the largest ``|reference - output|`` after the disturbance; worst.
* ``disturbance_recovery_s``: from the disturbance until the error last leaves the band of
  +-2 % of the preceding step (``BAND``; +-0.3 deg for a 15 deg step), interpolated; worst;
  ``inf`` if the error never comes back into the band.

Both are ``None`` for a run without disturbances.

Words: a time that never happened (never settled, never recovered) is ``inf`` in Python,
printed ``never`` and written ``"never"`` in JSON; a metric that does not apply to the run is
``None``, printed ``n/a`` and written ``null`` (:func:`format_metric`, :meth:`Metrics.to_json`).

A controller with reference preview (the GPC sees ``N2`` samples ahead) starts moving before an
edge. Each edge's window and each plateau's window therefore end ``preview_s`` before the next
set-point change, so that anticipation of the next edge is not counted as overshoot, lack of
settling or steady-state error of the current one. The same windows are used for every controller.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from pneucascade.step_response import BAND, last_exit, step_response  # BAND: the settling band, 2 % of the step

WINDOW_S = 0.5      # s, steady-state window at the end of each plateau
JUMP_V = 1.0        # V, a valve command step larger than this counts as a jump
RAD2DEG = 180.0 / math.pi


@dataclass(frozen=True)
class EdgeMetrics:
    """The response to one set-point change at ``t_s`` [s] of ``step_deg``."""

    t_s: float
    step_deg: float
    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float


@dataclass(frozen=True)
class DisturbanceMetrics:
    """The response to a disturbance (load change) at ``t_s`` [s] under a constant reference."""

    t_s: float
    peak_deviation_deg: float
    recovery_time_s: float


@dataclass(frozen=True)
class Metrics:
    """The metrics of one run (names as in ``pneucascade simulate --json``)."""

    rise_time_s: float | None
    settling_time_s: float | None
    overshoot_pct: float | None
    steady_state_error_deg: float | None
    rms_error_deg: float
    max_error_deg: float
    saturation_fraction: float
    limit_cycle_deg: float | None
    valve_total_variation_V_per_s: float = math.nan
    valve_jump_fraction: float = math.nan
    plateau_valve_total_variation_V_per_s: float | None = None
    air_consumption_NL: float | None = None
    edges: tuple[EdgeMetrics, ...] = ()
    plateau_errors_deg: tuple[float, ...] = ()
    plateau_valve_tv_V_per_s: tuple[float, ...] = ()
    disturbance_peak_deg: float | None = None
    disturbance_recovery_s: float | None = None
    disturbances: tuple[DisturbanceMetrics, ...] = ()

    def to_json(self) -> dict:
        """Plain data: ``"never"`` for a time that never happened (inf), ``null`` for n/a (None)."""
        d = asdict(self)
        for k in ("edges", "plateau_errors_deg", "plateau_valve_tv_V_per_s", "disturbances"):
            d.pop(k)
        return {k: NEVER if isinstance(v, float) and math.isinf(v) and v > 0 else v for k, v in d.items()}


NEVER = "never"          # the word (and JSON string) for a time that never happened
NOT_APPLICABLE = "n/a"   # the word for a metric that does not apply (JSON null)


def format_metric(value: float | None, spec: str) -> str:
    """One wording everywhere: ``n/a`` for None, ``never`` for +inf, else ``format(value, spec)``."""
    if value is None:
        return NOT_APPLICABLE
    if isinstance(value, float) and math.isinf(value) and value > 0:
        return NEVER
    return format(value, spec)


def window(t: np.ndarray, t0: float, t1: float) -> slice:
    """The samples of ``t`` [s] (increasing, as every run's time grid) in ``[t0, t1)``, each bound
    less 1e-12 s, as a slice: the same samples as the mask ``(t >= t0 - 1e-12) & (t < t1 - 1e-12)``,
    found by two binary searches instead of two passes over the run."""
    lo = int(np.searchsorted(t, t0 - 1e-12, side="left"))
    hi = int(np.searchsorted(t, t1 - 1e-12, side="left"))
    return slice(lo, max(lo, hi))


def edge_metrics(t: np.ndarray, y: np.ndarray, t0: float, t_end: float, y_from: float, y_to: float
                 ) -> EdgeMetrics:
    """Rise, settling and overshoot of ``y`` [any unit] for a step from ``y_from`` to ``y_to`` at ``t0``,
    over ``[t0, t_end)`` (definitions: :mod:`pneucascade.step_response`); ``t`` increasing."""
    sel = window(t, t0, t_end)
    r = step_response(t[sel], y[sel], t0, y_from, y_to, BAND)
    return EdgeMetrics(t_s=t0, step_deg=(y_to - y_from) * RAD2DEG, rise_time_s=r.rise_time_s,
                       settling_time_s=r.settling_time_s, overshoot_pct=r.overshoot_pct)


def disturbance_metrics(t: np.ndarray, reference: np.ndarray, output: np.ndarray, t0: float, t_end: float,
                        band_rad: float) -> DisturbanceMetrics:
    """Peak deviation and recovery time of ``output`` [rad] after a disturbance at ``t0`` [s],
    over ``[t0, t_end)``; recovery is into ``|reference - output| <= band_rad``; ``t`` increasing."""
    sel = window(t, t0, t_end)
    ts, e = t[sel], np.abs(reference[sel] - output[sel])
    peak = float(np.max(e)) * RAD2DEG if e.size else math.nan
    exit_t = last_exit(ts, e, band_rad)
    rec = 0.0 if exit_t is None else exit_t - t0
    return DisturbanceMetrics(t_s=t0, peak_deviation_deg=peak, recovery_time_s=rec)


def valve_total_variation(volts: np.ndarray, ts: float) -> float:
    """``sum |v(k) - v(k-1)| / ((n - 1) ts)`` [V/s] of ``volts`` [V] sampled every ``ts`` [s]."""
    if volts.size < 2:
        return math.nan
    return float(np.sum(np.abs(np.diff(volts)))) / ((volts.size - 1) * ts)


def valve_jump_fraction(volts: np.ndarray, jump_V: float = JUMP_V) -> float:
    """Share of consecutive pairs of ``volts`` [V] that differ by more than ``jump_V`` [V]."""
    if volts.size < 2:
        return math.nan
    return float(np.mean(np.abs(np.diff(volts)) > jump_V))


def air_normal_litres(mass_kg: float, reference_density_kg_per_m3: float) -> float:
    """Air mass [kg] in normal litres (ANR, ISO 8778): ``mass / rho0 * 1000``."""
    return mass_kg / reference_density_kg_per_m3 * 1000.0


def compute_metrics(t: np.ndarray, reference: np.ndarray, output: np.ndarray, volts: np.ndarray,
                    v_min: float, v_max: float, edges: list[tuple[float, float, float]],
                    plateau_starts: list[float], preview_s: float = 0.0,
                    disturbance_times: tuple[float, ...] | list[float] = (),
                    air_consumption_NL: float | None = None) -> Metrics:
    """Metrics of a run.

    Parameters
    ----------
    t : (n,) sample times [s], increasing
    reference, output : (n,) reference and true output angle [rad]
    volts : (n,) commanded valve voltage [V, absolute]
    v_min, v_max : valve voltage limits [V]
    edges : (time_s, from_rad, to_rad) set-point changes
    plateau_starts : times [s] at which a constant-reference plateau starts (after an edge or a
        chirp); each lasts until the next start or the end of the run
    preview_s : how far ahead [s] the controller sees the reference; windows that end at a
        following set-point change end this much earlier
    disturbance_times : times [s] of disturbances (load changes) under a constant reference;
        an edge's window ends at the next one, and each gets :class:`DisturbanceMetrics`
    air_consumption_NL : the run's supply air [NL] (see :func:`air_normal_litres`), passed through
    """
    err = reference - output
    rms = float(np.sqrt(np.mean(err**2))) * RAD2DEG
    mx = float(np.max(np.abs(err))) * RAD2DEG
    tol = 1e-9 * (v_max - v_min)
    sat = float(np.mean((volts <= v_min + tol) | (volts >= v_max - tol)))
    ts = float(t[1] - t[0]) if t.size > 1 else 0.0
    t_end = float(t[-1]) + ts
    tv = valve_total_variation(volts, ts) if ts > 0 else math.nan
    jumps = valve_jump_fraction(volts)
    dist = sorted(float(td) for td in disturbance_times)
    ems = []
    for i, (t0, a, b) in enumerate(edges):
        nxt = edges[i + 1][0] - preview_s if i + 1 < len(edges) else t_end
        nxt = min([nxt] + [td for td in dist if td > t0])
        ems.append(edge_metrics(t, output, t0, nxt, a, b))
    dms = []
    for td in dist:
        before = [e for e in edges if e[0] <= td]
        after = [e[0] - preview_s for e in edges if e[0] > td] + [d for d in dist if d > td]
        step = abs(before[-1][2] - before[-1][1]) if before else 0.0
        band = BAND * step if step > 0 else BAND * float(np.max(np.abs(reference)) or 1.0)
        dms.append(disturbance_metrics(t, reference, output, td, min(after + [t_end]), band))
    starts = sorted(plateau_starts)
    sse, lc, w_tv, w_sum, w_span = [], [], [], 0.0, 0.0
    for i, t0 in enumerate(starts):
        t1 = starts[i + 1] - preview_s if i + 1 < len(starts) else t_end
        sel = window(t, max(t0, t1 - WINDOW_S), t1)
        m = sel.stop - sel.start
        if m < 2:
            continue
        sse.append(abs(float(np.mean(err[sel]))) * RAD2DEG)
        lc.append(0.5 * float(np.ptp(output[sel])) * RAD2DEG)
        dv = float(np.sum(np.abs(np.diff(volts[sel]))))
        span = (m - 1) * ts
        w_tv.append(dv / span)
        w_sum, w_span = w_sum + dv, w_span + span
    worst = (lambda xs: max(xs) if xs else None)
    return Metrics(
        rise_time_s=worst([e.rise_time_s for e in ems]), settling_time_s=worst([e.settling_time_s for e in ems]),
        overshoot_pct=worst([e.overshoot_pct for e in ems]), steady_state_error_deg=worst(sse),
        rms_error_deg=rms, max_error_deg=mx, saturation_fraction=sat, limit_cycle_deg=worst(lc),
        valve_total_variation_V_per_s=tv, valve_jump_fraction=jumps,
        plateau_valve_total_variation_V_per_s=(w_sum / w_span) if w_span > 0 else None,
        air_consumption_NL=air_consumption_NL, edges=tuple(ems), plateau_errors_deg=tuple(sse),
        plateau_valve_tv_V_per_s=tuple(w_tv), disturbance_peak_deg=worst([d.peak_deviation_deg for d in dms]),
        disturbance_recovery_s=worst([d.recovery_time_s for d in dms]), disturbances=tuple(dms))
