"""The position and pressure predictions of the Python reference (NAME_predict and NAME_can_predict of the C,
and the bad-pressure choice and predicted y that NAME_step does inline; docs/firmware.md "Faults"): helpers of
:class:`codegen.reference.ReferenceController`, kept apart so that reference.py stays within the module size limit."""

from __future__ import annotations

from typing import Any

from .predict import SYNC_PRED, SYNC_YPRED, pred_s_lim, pred_tol, predict_step
from .spec import FLUSH_TINY


def flush(x: float) -> float:
    """NAME_flush: 0 when |x| < FLUSH_TINY (a NaN stays NaN), else x."""
    return 0.0 if -FLUSH_TINY < x < FLUSH_TINY else x


def predicted_position(c: Any, y: float) -> tuple[float, float]:
    """NAME_predict: (s [m], v [m/s]) dead-reckoned (codegen/predict.py), s within +-PRED_S_LIM (there v = 0);
    on the first predicted call pred_s0 = s_prev (the last measured s), else the state unchanged."""
    sp = c.spec
    if not c.sync & SYNC_PRED:
        c.pred_s0 = c.s_prev
    s, v = predict_step(sp.plausibility, sp.step_period_s, c.s_prev, c.velocity, y)
    lim = pred_s_lim(sp)
    if abs(s) > lim:
        s, v = (lim if s > 0.0 else -lim), 0.0
    return s, v


def pred_resync(c: Any, s: float) -> None:
    """The SYNC_PRED branch of NAME_resync: the error d of the prediction shifts theta_prev; within PRED_TOL
    s_prev too (the predicted increments stay), beyond it the velocity comes from the measured motion since
    pred_s0 over missed + 1 calls (as after a gap); res_ds = 0 (the frozen check: only measured changes)."""
    sp = c.spec
    d = s - (c.s_prev + sp.step_period_s * c.velocity)
    c.theta_prev = c.theta_prev + d / sp.s_per_load
    if abs(d) <= pred_tol(sp.plausibility, sp.s_per_load):
        c.s_prev = c.s_prev + d
    else:
        resync_over_gap(c, s, c.pred_s0)
    c.res_ds = 0.0


def resync_over_gap(c: Any, s: float, s0: float) -> None:
    """NAME_resync's gap law: the motion from ``s0`` (the last measured s) to ``s`` spread evenly over the
    missed + 1 calls; the velocity from one such increment, and s_prev one increment before s."""
    d = (s - s0) / float(c.missed + 1)
    c.velocity = flush(c.spec.vel_ss * d)
    c.s_prev = s - d


def bad_pressure(c: Any, theta: float, p1: float, p2: float, frozen: int) -> int:
    """The bad-pressure choice of NAME_step: 1 (p1) or 2 (p2) when that pressure alone is bad (out of range, or frozen:
    ``frozen`` 2 or 3 from NAME_frozen) with the position in range and the y model available, and the
    prediction may run (fewer than pred_n calls predicted, nothing but SYNC_YPRED to resync); else 0."""
    sp = c.spec
    if not sp.plausibility.pred_y or not c._can_predict(SYNC_YPRED):
        return 0
    if not -sp.position_limit <= theta <= sp.position_limit:
        return 0
    if frozen >= 2:
        return frozen - 1
    ok1 = sp.pressure_min_Pa <= p1 <= sp.pressure_max_Pa
    ok2 = sp.pressure_min_Pa <= p2 <= sp.pressure_max_Pa
    return 2 if ok1 and not ok2 else 1 if ok2 and not ok1 else 0


def predicted_y(c: Any, ybad: int, p1: float, p2: float) -> tuple[float, float, float]:
    """The predicted y of NAME_step: a predicted call counts; y = y_last + TS z (the plausibility check's model, the
    dy/dt the commands achieve) and the bad pressure from y and the good one: (y, p1, p2)."""
    sp = c.spec
    c.sync, c.missed = c.sync | SYNC_YPRED, c.missed + 1
    y = c.res_y + sp.step_period_s * c.res_z
    if ybad == 1:
        p1 = (y + sp.y_c2 * p2) / sp.y_c1
    else:
        p2 = (sp.y_c1 * p1 - y) / sp.y_c2
    return y, p1, p2
