"""The sensor prediction of the generated C through a single-sensor fault (issue 16; docs/firmware.md
"The sensor prediction"; UNAME_STATUS_POSITION_PREDICTED).

While only the position reading is bad (NaN, Inf, out of range, frozen mid-move, a position step)
and both pressures are plausible, the controller keeps running, the GPC included, on a position
dead-reckoned from the measured pressure force, for at most ``pred_n`` calls since the last accepted
one (``round(codegen.sensor_predict_s / TS)``; 0: off, the neutral response). One call, semi-implicit
Euler at TS on the axis's rigid-body model at the cylinder (model/mechanics.py, the config's nominal
numbers with the design tip load, evaluated at mid-stroke; a payload told by set_payload is not used):

    |v| <= pred_v_stick: at rest, nothing known of the motion: no prediction (the neutral response)
    else:  v+ = v + TS (KF y + F0 - Fc sign(v) - b v) / M
              = pred_kb v + pred_ay y + pred_a0 - pred_ac sign(v)
           s+ = s + TS v+

with KF the force per y unit (the piston area for a pressure difference, 1 for a force), F0 the
atmosphere on the rod plus gravity [N], Fc, b the Coulomb and viscous friction [N, N s/m], M the
equivalent mass [kg]: ``pred_kb = 1 - TS b / M``, ``pred_ay = TS KF / M`` [m/s per y unit],
``pred_a0 = TS F0 / M``, ``pred_ac = TS Fc / M`` [m/s]; ``pred_v_stick`` [m/s] the velocity below which
the axis counts as at rest (the friction feedforward's ramp). ``pred_pos``: the position is predicted
(``codegen.sensor_predict_position``); ``pred_y``: one bad pressure is (``codegen.sensor_predict_pressure``
with the plausibility check on; codegen/reference_predict.py).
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
    pred_pos: bool = False
    pred_y: bool = False
    pred_kb: float = 1.0
    pred_ay: float = 0.0
    pred_a0: float = 0.0
    pred_ac: float = 0.0
    pred_v_stick: float = 0.0


def prediction(cfg: Config, ts: float) -> Prediction:
    """The numbers for ``cfg`` at the call period ``ts`` [s]."""
    kf = chamber.piston_areas(cfg)[0] if cfg.cylinder.type == "rodless" else 1.0   # y: p1 - p2, or the force
    f0 = float(gravity_force(cfg, 0.0, cfg.load.tip_mass_kg)) + atmospheric_rod_force(cfg)
    m = float(load_mass_kg(cfg, cfg.load.tip_mass_kg))
    f, cg = cfg.friction, cfg.codegen
    pred_pos = bool(cg.sensor_predict_position)
    pred_y = bool(cg.sensor_predict_pressure and cg.plausibility_samples > 0)
    # nothing to predict with both halves off: 0 calls, so that the C, the reference and the manifest agree
    pred_n = int(round(cg.sensor_predict_s / ts)) if pred_pos or pred_y else 0
    return Prediction(pred_n=pred_n, pred_pos=pred_pos, pred_y=pred_y, pred_kb=1.0 - ts * f.viscous_N_s_per_m / m,
                      pred_ay=ts * kf / m, pred_a0=ts * f0 / m, pred_ac=ts * f.coulomb_N / m,
                      pred_v_stick=float(cfg.controller.friction_feedforward_velocity_m_per_s))


def prediction_json(p: Prediction) -> dict[str, Any]:
    """The prediction's numbers for manifest.json."""
    return {"calls": p.pred_n, "position": p.pred_pos, "pressure": p.pred_y, "velocity_factor": p.pred_kb, "velocity_per_y_m_per_s": p.pred_ay,
            "velocity_offset_m_per_s": p.pred_a0, "coulomb_velocity_m_per_s": p.pred_ac,
            "stick_velocity_m_per_s": p.pred_v_stick,
            "law": "v+ = velocity_factor v + velocity_per_y y + velocity_offset - coulomb_velocity sign(v); s+ = s + TS v+; "
                   "|v| <= stick_velocity: no prediction (neutral)"}


def predict_step(p: Prediction, ts: float, s: float, v: float, y: float) -> tuple[float, float]:
    """One call of the prediction in float64, as the C: (s+, v+) from (s, v) [m, m/s] and y, not at rest
    (the caller responds neutral when |v| <= pred_v_stick)."""
    v_new = p.pred_kb * v + p.pred_ay * y + p.pred_a0 - math.copysign(p.pred_ac, v)
    return s + ts * v_new, v_new


def pred_tol(p: Any, s_per_load: float) -> float:
    """PRED_TOL [m]: the largest prediction error at the resync after which the predicted velocity stays
    (four encoder counts, ``p.plaus_enc_q`` [load unit]); beyond it the velocity comes from the measured motion."""
    return 4.0 * p.plaus_enc_q * abs(s_per_load)


def pred_s_lim(spec: Any) -> float:
    """PRED_S_LIM [m]: the predicted position stops at +-S_PER_LOAD POS_LIM (there, at rest)."""
    return abs(spec.s_per_load) * spec.position_limit
