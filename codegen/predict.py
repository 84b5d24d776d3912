"""The position prediction of the generated C through an encoder fault (issue 16; docs/firmware.md
"The position prediction"; UNAME_STATUS_POSITION_PREDICTED).

While only the position reading is bad (NaN, Inf, out of range, frozen mid-move, a position step)
and both pressures are plausible, the controller keeps running, the GPC included, on a position
dead-reckoned from the measured pressure force, for at most ``pred_n`` calls since the last accepted
one (``round(codegen.sensor_predict_s / TS)``; 0: off, the neutral response). One call, semi-implicit
Euler at TS on the axis's rigid-body model at the cylinder (model/mechanics.py, the config's nominal
numbers, evaluated at mid-stroke):

    f      = pred_kf y + pred_f0 + pred_f0_kg payload          [N]  pressure force, atmosphere on the
                                                                    rod, gravity (constant over the stroke)
    m      = pred_m0 + pred_m_kg payload                       [kg] equivalent mass
    |v| <= pred_v_stick: stuck, v+ = TS (f - clip(f, -Fs, Fs)) / m   (breaks away only beyond static friction)
    else:               v+ = v + TS (f - Fc sign(v) - b v) / m;  v+ = 0 when it changes sign (the axis stops)
    s+     = s + TS v+, within the plausible stroke

``pred_kf`` is the force per y unit (the piston area for a pressure difference, 1 for a force);
``pred_fs``, ``pred_fc``, ``pred_b`` the static, Coulomb and viscous friction [N, N, N s/m];
``pred_v_stick`` [m/s] the velocity below which the model sticks (the friction feedforward's ramp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from pneucascade.config import Config
from pneucascade.model import chamber
from pneucascade.model.mechanics import atmospheric_rod_force, gravity_force, load_mass_kg

STATUS_POSITION_PREDICTED = 64   # with BAD_INPUT or SENSOR_FAULT: the position was predicted (above)
STATUS_PRESSURE_PREDICTED = 128  # with BAD_INPUT or SENSOR_FAULT: one pressure was bad, y predicted
SYNC_PRED = 8                    # NAME_t.sync: the last calls ran on a predicted position
SYNC_YPRED = 16                  # NAME_t.sync: the last calls ran on a predicted y


@dataclass(frozen=True)
class Prediction:
    """The prediction's numbers (module docstring); ``pred_n = 0``: off."""

    pred_n: int = 0
    pred_kf: float = 1.0
    pred_f0: float = 0.0
    pred_f0_kg: float = 0.0
    pred_m0: float = 1.0
    pred_m_kg: float = 0.0
    pred_fs: float = 0.0
    pred_fc: float = 0.0
    pred_b: float = 0.0
    pred_v_stick: float = 0.0


def prediction(cfg: Config, ts: float) -> Prediction:
    """The numbers for ``cfg`` at the call period ``ts`` [s]."""
    kf = chamber.piston_areas(cfg)[0] if cfg.cylinder.type == "rodless" else 1.0   # y: p1 - p2, or the force
    g0 = float(gravity_force(cfg, 0.0, cfg.load.tip_mass_kg))
    g1 = float(gravity_force(cfg, 0.0, cfg.load.tip_mass_kg + 1.0)) - g0
    m0 = load_mass_kg(cfg, cfg.load.tip_mass_kg)
    f = cfg.friction
    return Prediction(pred_n=int(round(cfg.codegen.sensor_predict_s / ts)), pred_kf=float(kf),
                      pred_f0=g0 + atmospheric_rod_force(cfg), pred_f0_kg=g1, pred_m0=float(m0),
                      pred_m_kg=float(load_mass_kg(cfg, cfg.load.tip_mass_kg + 1.0) - m0),
                      pred_fs=float(f.static_N), pred_fc=float(f.coulomb_N), pred_b=float(f.viscous_N_s_per_m),
                      pred_v_stick=float(cfg.controller.friction_feedforward_velocity_m_per_s))


def prediction_json(p: Prediction) -> dict[str, Any]:
    """The prediction's numbers for manifest.json."""
    return {"calls": p.pred_n, "force_per_y": p.pred_kf, "force_offset_N": p.pred_f0,
            "force_offset_per_payload_kg_N": p.pred_f0_kg, "mass_kg": p.pred_m0, "mass_per_payload_kg": p.pred_m_kg,
            "static_N": p.pred_fs, "coulomb_N": p.pred_fc, "viscous_N_s_per_m": p.pred_b,
            "stick_velocity_m_per_s": p.pred_v_stick}


def predict_step(p: Prediction, ts: float, s: float, v: float, y: float, payload_kg: float,
                 lim: float) -> tuple[float, float]:
    """One call of the prediction in float64, as the C: (s+, v+) from (s, v) [m, m/s] and y, s+
    within +-lim [m] (the plausible stroke)."""
    f = p.pred_kf * y + (p.pred_f0 + p.pred_f0_kg * payload_kg)
    inv_m = 1.0 / (p.pred_m0 + p.pred_m_kg * payload_kg)
    if abs(v) <= p.pred_v_stick:
        fr = p.pred_fs if f > p.pred_fs else -p.pred_fs if f < -p.pred_fs else f
        v_new = ts * ((f - fr) * inv_m)
    else:
        v_new = v + ts * ((f - (p.pred_fc if v > 0.0 else -p.pred_fc) - p.pred_b * v) * inv_m)
        if v_new * v < 0.0:
            v_new = 0.0
    s_new = s + ts * v_new
    return (lim if s_new > lim else -lim if s_new < -lim else s_new), v_new
