"""The numbers of the model-based plausibility check of the generated C (issue 16, item 3;
UNAME_STATUS_SENSOR_FAULT; docs/firmware.md "Faults"), as :class:`codegen.spec.ControllerSpec`
holds them (its field ``plausibility``, a :class:`Plausibility`):

plaus_samples, plaus_dy_abs, plaus_dy_rel, plaus_pos_thr, plaus_lag:
    The model-based plausibility check (``codegen.plausibility_*``, docs/firmware.md "Faults"):
    K consecutive samples with ``|r| > plaus_dy_abs + plaus_dy_rel * TS |z|`` latch
    SENSOR_FAULT, ``r = y(k) - y(k-1) - TS z``, z [y unit/s] the predicted dy/dt: the
    achieved u_aux of the call before the last one, lagged by ``z+ = plaus_lag z + (1 -
    plaus_lag) u_eff`` (the spool, ``plaus_lag = exp(-TS / tau)``, tau = 2 zeta / wn of the
    valve's second-order spool or 1 / wc of a first-order one). ``plaus_pos_thr`` [m]: a
    position step ``|s(k) - s(k-1) - v TS|`` beyond it rejects the sample. K = 0: off.
    ``plaus_wait``: after init/reset or a call at neutral (BAD_INPUT, rejected, latched) the
    check waits: the y check for one accepted call (y_last is stale), the position check for
    ``plaus_wait`` accepted calls, until a kick of the velocity estimate by a stale position
    has decayed below 5 % (``vel_a ** plaus_wait < 0.05``; ``res_skip`` counts down from it).
    For ``plaus_settle`` calls after a command beyond ``plaus_span_V`` [V rel. neutral]
    (``valve.fit_voltage_span_V``: beyond it the valve fit extrapolates and the prediction is
    meaningless) the y check pauses; ``plaus_settle = 2 + ceil(2 tau / TS)``, the delay, the
    sample and the lag (``res_wide`` counts down from it). The position check goes on.
plaus_enc_q:
    One encoder count [load unit] (``sensors.encoder_resolution``), for the rest-step split of the
    GPC (docs/firmware.md "The rest-step split"): under a constant preview, a GPC update whose
    position increment exceeds 1.5 counts after ``plaus_rest_n`` updates in a row of less than half
    a count takes one count of it, the rest the next update. 0 (a continuous position): off.
plaus_frozen:
    N (``codegen.plausibility_frozen_samples``): N bit-identical readings in a row of p1 or of p2
    (``res_n`` counts the calls in a row on which exactly one of the two repeated: a stuck sensor
    beside a live one) flag SENSOR_FAULT on that call and reject it
    (not latched: the first reading that moves resumes, as after a dropout). 0: off. With it, the
    position: a live encoder whose last change over an accepted call was ``ds`` [m] moves at least
    ``|ds| - q - a_max TS^2`` over the next call (``q`` one count, ``a_max = plaus_enc_a_max`` twice the
    axis's largest deceleration), so an unchanged reading after two changes in the same direction
    with ``|ds| > plaus_enc_ds = 2 q + a_max TS^2`` (their product beyond ``plaus_enc_ds**2``; a
    glitch goes back and forth) is frozen: SENSOR_FAULT, rejected, until it changes.
pred_*:
    The position prediction through an encoder fault (codegen/predict.py, STATUS_POSITION_PREDICTED).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from pneucascade.config import G_ACCEL, Config
from pneucascade.model.mechanics import atmospheric_rod_force, load_mass_kg

from .predict import STATUS_POSITION_PREDICTED, STATUS_PRESSURE_PREDICTED, Prediction, prediction, prediction_json  # noqa: F401

STATUS_SENSOR_FAULT = 32   # bit of NAME_out_t.status (codegen/spec.py re-exports it with the others)

def _spool_tau(cfg: Config) -> float:
    """The spool's time constant tau [s]: 2 zeta / wn for a second-order spool (its group delay at
    low frequency), 1 / wc for a first-order one."""
    v = cfg.valve
    wn = 2 * math.pi * v.spool_bandwidth_Hz
    return 2 * v.spool_damping_ratio / wn if v.spool_model == "second_order" else 1.0 / wn


def _spool_lag(cfg: Config, ts: float) -> float:
    """exp(-ts / tau): the pole at ``ts`` [s] of a first-order lag with the spool's time constant."""
    return math.exp(-ts / _spool_tau(cfg))


def _braking_limit(cfg: Config) -> float:
    """a_max [m/s^2]: twice the largest deceleration of the unloaded axis, the whole supply across the
    larger piston area, the atmosphere on the rod, the static friction and the largest gravity force
    (model/mechanics.py) over the unloaded mass. A live encoder cannot stop faster."""
    c, a = cfg.cylinder, cfg.arm
    g_eff = G_ACCEL * abs(math.sin(a.plane_inclination_rad))
    if a.type == "rotary":
        gravity = a.mass_kg * a.com_distance_m * g_eff / a.pulley_radius_m
    else:
        gravity = (c.moving_mass_kg + a.mass_kg) * g_eff
    force = (max(c.area_1_m2, c.area_2_m2) * (cfg.supply.pressure_Pa - cfg.supply.atmospheric_Pa)
             + abs(atmospheric_rod_force(cfg)) + cfg.friction.static_N + gravity)
    return 2.0 * force / load_mass_kg(cfg, 0.0)


def _velocity_wait(vel_a: float) -> int:
    """Calls after which a kick of the velocity filter ``v(k) = vel_a v(k-1) + ...`` has decayed
    below 5 %: the smallest n >= 2 with ``|vel_a| ** n < 0.05``."""
    a = abs(vel_a)
    return 2 if a < 0.05 ** 0.5 else math.ceil(math.log(0.05) / math.log(a) + 1e-12)


@dataclass(frozen=True)
class Plausibility(Prediction):
    """The check's numbers (module docstring); the defaults turn it off."""

    plaus_samples: int = 0
    plaus_dy_abs: float = 0.0
    plaus_dy_rel: float = 0.0
    plaus_pos_thr: float = 0.0
    plaus_lag: float = 0.0
    plaus_wait: int = 1
    plaus_span_V: float = 0.0
    plaus_settle: int = 0
    plaus_frozen: int = 0
    plaus_enc_a_max: float = 0.0
    plaus_enc_ds: float = 0.0
    plaus_enc_q: float = 0.0
    plaus_rest_n: int = 4


def plausibility(cfg: Config, s_per_load: float, ts: float, vel_a: float) -> Plausibility:
    """The numbers for ``cfg``: ``s_per_load`` [m per load unit], ``ts`` [s] the call period,
    ``vel_a`` the velocity filter's pole."""
    cg, a_max = cfg.codegen, _braking_limit(cfg)
    return Plausibility(plaus_samples=int(cg.plausibility_samples), plaus_dy_abs=float(cg.plausibility_dy_threshold),
                plaus_dy_rel=float(cg.plausibility_dy_relative),
                plaus_pos_thr=float(cg.plausibility_position_threshold * s_per_load), plaus_lag=_spool_lag(cfg, ts),
                plaus_wait=_velocity_wait(vel_a), plaus_span_V=float(cfg.valve.fit_voltage_span_V),
                plaus_settle=2 + math.ceil(2.0 * _spool_tau(cfg) / ts),
                plaus_frozen=int(cg.plausibility_frozen_samples), plaus_enc_a_max=a_max,
                plaus_enc_ds=2.0 * cfg.sensors.encoder_resolution * s_per_load + a_max * ts * ts,
                plaus_enc_q=float(cfg.sensors.encoder_resolution), **dataclasses.asdict(prediction(cfg, ts)))


def plausibility_json(spec: Plausibility) -> dict[str, Any]:
    """The check's numbers for manifest.json."""
    return {"samples": spec.plaus_samples, "dy_threshold": spec.plaus_dy_abs,
            "dy_relative": spec.plaus_dy_rel, "position_threshold_m": spec.plaus_pos_thr,
            "lag": spec.plaus_lag, "wait_calls": spec.plaus_wait,
            "fit_span_V": spec.plaus_span_V, "beyond_fit_pause_calls": spec.plaus_settle,
            "frozen_samples": spec.plaus_frozen, "frozen_position_a_max_m_per_s2": spec.plaus_enc_a_max,
            "frozen_position_change_m": spec.plaus_enc_ds, "position_prediction": prediction_json(spec),
            "rest_step_count": spec.plaus_enc_q, "rest_quiet_updates": spec.plaus_rest_n,
            "residual": "r = y(k) - y(k-1) - TS z(k); fault when |r| > dy_threshold + dy_relative TS |z| "
                        "for samples calls in a row; z+ = lag z + (1 - lag) u_eff(k-1)"}
