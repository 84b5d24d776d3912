"""Python float64 reference of NAME_step: the same algorithm, in the same order, as the C.

Used by the codegen tests (C vs reference) and by cosim's ``--impl python``. It runs the
model's CasADi ``law`` and ``gain`` (float64) where the C runs their CasADi-generated code.
See ``codegen/templates/source.c.j2`` for the step-by-step description; numbers come from a
:class:`~codegen.spec.ControllerSpec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .predict import STATUS_PRESSURE_PREDICTED, SYNC_PRED
from .reference_predict import (bad_pressure, flush, pred_resync, predicted_position, predicted_y,  # noqa: F401 (flush: here too)
                                resync_over_gap)
from .spec import (STATUS_BAD_INPUT, STATUS_GPC_RAN, STATUS_POSITION_PREDICTED, STATUS_REF_LIMITED, STATUS_SATURATED,
                   STATUS_SENSOR_FAULT, STATUS_SINGULAR, SYNC_GAP, SYNC_POSITION, SYNC_REF, GPC_FILL, GPC_INTERP_MAX,
                   ControllerSpec)
from .reference_rest import RestGains, rest_tabs

SAT_UP, SAT_DOWN = 1, 2          # NAME_t.saturation bits, as the C
MISSED_MAX = 0xFFFFFFFF          # the gap counter saturates here, as the C


@dataclass(frozen=True)
class StepOutput:
    """NAME_out_t: valve_voltage [V abs], dp_ref [Pa or N], u_aux [Pa/s or N/s], status flags."""

    valve_voltage: float
    dp_ref: float
    u_aux: float
    status: int


def _same_bits(a: float, b: float) -> bool:
    """The C's NAME_bits(&a) == NAME_bits(&b) on finite values: equal, and the same sign (+0 and -0 differ)."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


class ReferenceController(RestGains):
    """NAME_t and NAME_init / NAME_reset / NAME_step in float64.

    Parameters
    ----------
    spec:
        The embedded numbers (:func:`codegen.spec.controller_spec`).
    plant:
        ``model.PlantModel``: its ``law`` and ``gain`` run as the one CasADi function
        :func:`codegen.casadi_law.law_and_gain` that the C also runs.
    """

    def __init__(self, spec: ControllerSpec, plant: Any) -> None:
        from .casadi_law import law_and_gain

        self.spec = spec
        self._law_and_gain = law_and_gain(plant)
        self._ad = np.array(spec.hinf_ad, dtype=float)
        self._bd = np.array(spec.hinf_bd, dtype=float)
        self._cd = np.array(spec.hinf_cd, dtype=float)
        self._gpc_range = spec.gpc_ref_range
        self.init()

    def init(self) -> None:
        """NAME_init: payload 0 kg, not synchronised (the first plausible sample gives the
        position, at rest there, and dp_ref)."""
        self.payload_kg = 0.0
        self._clear(0.0, SYNC_REF | SYNC_POSITION)

    def set_payload(self, kg: float) -> int:
        """NAME_set_payload: GPC gains interpolated for ``kg`` [kg]; BAD_INPUT (state unchanged)
        for a non-finite value or one outside [0, max_payload_kg]."""
        sp = self.spec
        if not (0.0 <= kg <= sp.max_payload_kg):
            return STATUS_BAD_INPUT
        grid = sp.payload_grid_kg
        tabs = (sp.gpc_ke_tab, sp.gpc_c_tab, sp.gpc_r_tab) + rest_tabs(sp)   # rest_gains: the rest tables' rows
        if len(grid) > 1:
            j = 0
            while j + 2 < len(grid) and kg > grid[j + 1]:
                j += 1
            a = (kg - grid[j]) / (grid[j + 1] - grid[j])
            self.gpc_ke, self.gpc_c, self.gpc_r, *self.rest_gains = ([lo + a * (hi - lo) for lo, hi in zip(t[j], t[j + 1])] for t in tabs)
        else:
            self.gpc_ke, self.gpc_c, self.gpc_r, *self.rest_gains = (list(t[0]) for t in tabs)
        self.gpc_ke_sum = 0.0
        for k in self.gpc_ke:   # in index order, as the C
            self.gpc_ke_sum += k
        self.payload_kg = float(kg)
        return 0

    def _clear(self, position: float, sync: int) -> None:
        """NAME_clear: at rest at ``position`` with the sync bits ``sync``, payload kept."""
        sp = self.spec
        if self.set_payload(getattr(self, "payload_kg", 0.0)) != 0:   # as the C: keep a valid payload
            self.set_payload(0.0)
        self.hinf_x = np.zeros(sp.hinf_order)
        self.dtheta = [0.0] * sp.n_dtheta
        self.ddp = [0.0] * sp.n_ddp
        self.s_prev = self.pred_s0 = sp.s_per_load * position
        self.velocity = 0.0
        self.theta_prev = float(position)
        self.dp_ref = 0.0
        self.saturation = 0      # bits: SAT_UP, SAT_DOWN seen since the last GPC sample
        self.phase = 0
        self.sync, self.missed, self.gpc_skipped = sync, 0, 0
        # plausibility (NAME_plausibility*): last accepted y and s, the predicted dy/dt z and the
        # achieved u_aux of the last call q, the run of implausible calls, the waits, the latch
        self.res_y = self.res_z = self.res_q = 0.0
        self.res_count, self.res_skip, self.res_wide, self.res_latched = 0, sp.plausibility.plaus_wait, 0, False
        # the frozen-reading check (NAME_frozen): the last in-range p1, p2 and their repeats in a row
        self.res_p1 = self.res_p2 = 0.0
        self.res_n = 0
        self.res_enc, self.res_ds, self.res_ds2, self.gpc_quiet, self.gpc_rest = float(position), 0.0, 0.0, 0, 0

    def _skip_plausibility(self) -> None:
        """NAME_plausibility_advance of a call at neutral (BAD_INPUT, rejected or latched)."""
        sp = self.spec
        self.res_z = flush(sp.plausibility.plaus_lag * self.res_z + (1.0 - sp.plausibility.plaus_lag) * self.res_q)
        self.res_q, self.res_skip = 0.0, sp.plausibility.plaus_wait

    def _frozen(self, theta: float, p1: float, p2: float) -> int:
        """NAME_frozen: 2 (p1) or 3 (p2) when N - 1 calls in a row exactly one of p1, p2 repeated its
        last reading bit for bit; else 1 when the position is unchanged over a call after two changes beyond
        ENC_DS in the same direction (the position alone is bad); else 0."""
        pl = self.spec.plausibility
        cap = pl.plaus_frozen - 1
        same1, same2 = _same_bits(p1, self.res_p1), _same_bits(p2, self.res_p2)   # exactly one: uint32, as the C
        self.res_n = (self.res_n + 1) % 2**32 if same1 != same2 else 0
        self.res_p1, self.res_p2 = float(p1), float(p2)
        # frozen after two fast changes in the same direction (a glitch goes back and forth)
        bad = _same_bits(theta, self.res_enc) and self.res_ds * self.res_ds2 > pl.plaus_enc_ds ** 2
        self.res_enc = float(theta)
        return 2 + int(same2) if self.res_n >= cap else int(bad)

    def _plausibility(self, s: float, y: float) -> int:
        """NAME_plausibility: 0 plausible or unchecked, 1 a position step (reject this call),
        2 the K-th implausible call in a row (latched)."""
        sp = self.spec
        if self.res_skip >= sp.plausibility.plaus_wait:
            return 0
        bad = False
        if self.res_wide == 0:   # no command beyond the fit's span acts: the model predicts
            r = (y - self.res_y) - sp.step_period_s * self.res_z
            lim = sp.plausibility.plaus_dy_abs + sp.plausibility.plaus_dy_rel * sp.step_period_s * abs(self.res_z)
            bad = not abs(r) <= lim
        bad_pos = False
        if self.res_skip == 0:
            ds = (s - self.s_prev) - self.velocity * sp.step_period_s
            bad_pos = not abs(ds) <= sp.plausibility.plaus_pos_thr
            bad = bad or bad_pos
        self.res_count = self.res_count + 1 if bad else 0
        if self.res_count >= sp.plausibility.plaus_samples:
            self.res_latched = True
            return 2
        return 1 if bad_pos else 0

    def reset(self, position: float) -> int:
        """NAME_reset: at rest at ``position`` [load unit], dp_ref seeded from the first y; a NaN
        or implausible position returns BAD_INPUT and leaves init's state (payload kept)."""
        sp = self.spec
        if -sp.position_limit <= position <= sp.position_limit:
            self._clear(float(position), SYNC_REF)
            return 0
        self._clear(0.0, SYNC_REF | SYNC_POSITION)
        return STATUS_BAD_INPUT

    def _bad(self, ref: Any, status: int = STATUS_BAD_INPUT) -> StepOutput:
        """A call at neutral; NAME_miss: the gap counts (from the last call that set s_prev), for the resync."""
        sp = self.spec
        if sp.plausibility.plaus_samples > 0:
            self._skip_plausibility()
        self.missed = min((self.missed if self.sync & SYNC_GAP or sp.plausibility.pred_n == 0 else 0) + 1, MISSED_MAX)
        self.sync |= SYNC_GAP
        if self.phase == 0:
            self._gpc_skip()
        dp_out = self.dp_ref + self._feedforward(ref)
        if sp.inner_rate_multiple > 1:   # the phase counts calls, BAD_INPUT ones included, as the C
            self.phase = 0 if self.phase + 1 >= sp.inner_rate_multiple else self.phase + 1
        return StepOutput(sp.neutral_V, dp_out, 0.0, status)

    def _can_predict(self, sync: int = SYNC_PRED) -> bool:
        """NAME_can_predict: fewer than pred_n calls predicted, nothing but ``sync`` to resync."""
        pl = self.spec.plausibility   # the position only with pred_pos (y: bad_pressure checks pred_y)
        return (sync != SYNC_PRED or pl.pred_pos) and self.missed < pl.pred_n and (self.sync & ~sync) == 0

    def _feedforward(self, ref: Any) -> float:
        """NAME_feedforward: the friction feedforward [y unit] of ``ref`` (0 when disabled)."""
        sp = self.spec
        if sp.ff_force == 0.0:
            return 0.0
        refs = np.broadcast_to(np.asarray(ref, dtype=float), (sp.horizon,))
        with np.errstate(invalid="ignore"):
            vr = sp.ff_gain * (refs[1] - refs[0])
        vr = 1.0 if vr > 1.0 else -1.0 if vr < -1.0 else 0.0 if math.isnan(vr) else vr
        return sp.ff_force * float(vr)

    def _clamp_ref(self, x: float) -> float:
        """NAME_clamp_ref: the GPC's range, the reachable y with room for the feedforward."""
        lo, hi = self._gpc_range
        return hi if x > hi else lo if x < lo else x

    def _resync(self, theta: float, s: float, y_seed: float) -> None:
        """NAME_resync: the first plausible sample after init, reset or rejected calls."""
        if self.sync & SYNC_POSITION:
            self.s_prev, self.theta_prev, self.velocity, self.gpc_skipped = s, theta, 0.0, 0
        elif self.sync & SYNC_GAP:
            resync_over_gap(self, s, self.s_prev)
        elif self.sync & SYNC_PRED:   # the prediction's error: an offset, or beyond PRED_TOL the measured motion
            pred_resync(self, s)
        if self.sync & SYNC_REF:
            self.dp_ref = self._clamp_ref(y_seed)
        self.missed, self.sync = 0, 0

    def _gpc_resync(self, theta: float) -> bool:
        """NAME_gpc_resync (the C's comment says how). Whether the GPC runs now."""
        sp = self.spec
        if self.gpc_skipped > GPC_INTERP_MAX and self.gpc_skipped != GPC_FILL:
            self._leave_rest_at_anchor()
            self.theta_prev, self.gpc_skipped = theta, GPC_FILL
            return False
        if self.gpc_skipped == GPC_FILL:
            d_f = flush(sp.gpc_inv_t1 * (theta - self.theta_prev))
            self.dtheta = [d_f] * sp.n_dtheta
            self.ddp = [0.0] * sp.n_ddp
            self.gpc_skipped = 0
            return True
        d = (theta - self.theta_prev) / float(self.gpc_skipped + 1)
        for _ in range(self.gpc_skipped):
            if self.dtheta:
                f = d
                for tk, dth in zip(self._active_t(), self.dtheta):
                    f -= tk * dth
                self.dtheta = [flush(f)] + self.dtheta[:-1]
            if self.ddp:
                g = 0.0
                for tk, dd in zip(self._active_t(), self.ddp):
                    g -= tk * dd
                self.ddp = [flush(g)] + self.ddp[:-1]
        self.theta_prev = theta - d
        self.gpc_skipped = 0
        return True

    def step(self, position: float, p1: float, p2: float, ref: Any) -> StepOutput:
        """One call: ``position`` [load unit], ``p1``, ``p2`` [Pa abs], ``ref`` [load unit],
        ``ref[i]`` = reference at t + (i+1) outer periods (a scalar fills every entry)."""
        sp = self.spec
        theta = float(position)
        if self.res_latched:
            return self._bad(ref, STATUS_SENSOR_FAULT)
        p_ok = sp.pressure_min_Pa <= p1 <= sp.pressure_max_Pa and sp.pressure_min_Pa <= p2 <= sp.pressure_max_Pa
        fault, pos_only, frozen = 0, False, 0    # the call's fault flag; whether the position alone is bad
        if not (p_ok and -sp.position_limit <= theta <= sp.position_limit):
            fault, pos_only = STATUS_BAD_INPUT, p_ok
        elif sp.plausibility.plaus_frozen > 0:
            frozen = self._frozen(theta, p1, p2)
            fault, pos_only = (STATUS_SENSOR_FAULT if frozen else 0), frozen == 1
        ybad = bad_pressure(self, theta, p1, p2, frozen if fault == STATUS_SENSOR_FAULT else 0) if fault else 0
        if fault and not (pos_only and self._can_predict()) and not ybad:
            return self._bad(ref, fault)
        if ybad:   # one pressure bad: y predicted by the model, that pressure from y and the other
            y, p1, p2 = predicted_y(self, ybad, p1, p2)
        else:
            y = p1 - p2 if sp.linearized_output == "pressure_difference" else sp.y_c1 * p1 - sp.y_c2 * p2
        s = sp.s_per_load * theta
        if not fault and sp.plausibility.plaus_samples > 0:
            check = self._plausibility(s, y)
            if check == 1 and self._can_predict():
                fault = STATUS_SENSOR_FAULT
            elif check != 0:
                return self._bad(ref, STATUS_SENSOR_FAULT)
        held = fault != 0 and not ybad   # the position predicted (codegen/predict.py); the GPC runs on it
        if held:
            if abs(self.velocity) <= sp.plausibility.pred_v_stick:   # at rest: neutral, as without the prediction
                return self._bad(ref, fault)
            s, self.velocity = predicted_position(self, y)   # the estimate below: vel_a v + vel_b TS v = v (rounding)
            self.sync, self.missed, theta = self.sync | SYNC_PRED, self.missed + 1, s / sp.s_per_load
        ff = self._feedforward(ref)
        if self.sync and not fault:
            self._resync(theta, s, y - ff)
        gpc_run = self.phase == 0
        status = fault | (STATUS_POSITION_PREDICTED if held else STATUS_PRESSURE_PREDICTED if ybad else 0)
        dp, ddp, dtheta0 = self.dp_ref, 0.0, 0.0
        if gpc_run:
            refs = np.broadcast_to(np.asarray(ref, dtype=float), (sp.horizon,))
            acc = [0.0, 0.0, 0.0, 0.0]  # four partial sums over i mod 4, as the C
            with np.errstate(invalid="ignore", over="ignore"):
                for i in range(sp.horizon):
                    acc[i % 4] += self.gpc_ke[i] * (float(refs[i]) - theta)
                preview = float((acc[0] + acc[1]) + (acc[2] + acc[3]))
            # the ke-weighted mean of the refs clamped to +-ref_limit; a non-finite sum (NaN/Inf
            # ref) skips this GPC sample while the inner loop runs on, as the C
            pv_max = self.gpc_ke_sum * (sp.ref_limit - theta)
            pv_min = self.gpc_ke_sum * (-sp.ref_limit - theta)
            if not math.isfinite(preview):
                status |= STATUS_REF_LIMITED
                gpc_run = False
                self._gpc_skip()
            elif preview > pv_max:
                status, preview = status | STATUS_REF_LIMITED, pv_max
            elif preview < pv_min:
                status, preview = status | STATUS_REF_LIMITED, pv_min
        if gpc_run and self.gpc_skipped:
            gpc_run = self._gpc_resync(theta)
        theta_g, inc, q, n_q = theta, 0.0, sp.plausibility.plaus_enc_q, sp.plausibility.plaus_rest_n
        if gpc_run:
            inc = theta - self.theta_prev   # the rest-step split (docs/firmware.md "The rest-step split")
            if q > 0 and self.gpc_quiet >= n_q and abs(inc) > 1.5 * q and refs[0] == refs[-1]:
                theta_g = self.theta_prev + (q if inc > 0 else -q)
                preview += self.gpc_ke_sum * (theta - theta_g)
            dtheta0 = theta_g - self.theta_prev
            gt, gc, gr = self._rest_gains(refs)   # the payload's gains or the rest gains (reference_rest.py)
            for tk, dth in zip(gt, self.dtheta):  # filtered increment dtheta / T
                dtheta0 -= tk * dth
            past = gc[0] * dtheta0
            for ck, dth in zip(gc[1:], self.dtheta):
                past += ck * dth
            ddp = preview - past
            if sp.gpc_r:
                past = 0.0
                for r, d in zip(gr, self.ddp):
                    past += r * d
                ddp -= past
            # anti-windup against every saturation of this GPC period, as the C
            if (self.saturation & SAT_UP and ddp > 0) or (self.saturation & SAT_DOWN and ddp < 0):
                ddp = 0.0
            dp = self._clamp_ref(self.dp_ref + ddp)
            ddp = dp - self.dp_ref
        dp_in = dp + ff
        e = y - dp_in
        u_aux = sp.hinf_dd * e + float(self._cd @ self.hinf_x)
        x_new = np.array([flush(float(x)) for x in self._bd * e + self._ad @ self.hinf_x])
        dx_u = float(self._cd @ (x_new - self.hinf_x))
        v = flush(sp.vel_a * self.velocity + sp.vel_b * (s - self.s_prev))
        u_dm, f2_dm = self._law_and_gain(s, v, p1, p2, u_aux)
        u, f2 = float(u_dm), float(f2_dm)
        saturation, hold_x = 0, False
        u_aux_in = u_aux
        if not (f2 >= sp.f2_guard) or math.isnan(u):  # one-sided: f2 > 0 in the model
            # singular: neutral output, H-inf state held, GPC move dropped, u_aux reported 0
            u_sat, hold_x, u_aux = 0.0, True, 0.0
            status |= STATUS_SINGULAR
            dp, ddp = self.dp_ref, 0.0
            dp_in = dp + ff
        elif u > sp.u_max_V:
            u_sat, saturation, hold_x = sp.u_max_V, SAT_UP, dx_u * f2 > 0
        elif u < sp.u_min_V:
            u_sat, saturation, hold_x = sp.u_min_V, SAT_DOWN, dx_u * f2 < 0
        else:
            u_sat = u
        if saturation:
            status |= STATUS_SATURATED
        if sp.plausibility.plaus_samples > 0:
            # the dy/dt the sent command achieves in the model: f1 + f2 u_sat (0 at neutral: SINGULAR)
            self.res_z = flush(sp.plausibility.plaus_lag * self.res_z + (1.0 - sp.plausibility.plaus_lag) * self.res_q)
            self.res_q = 0.0 if status & STATUS_SINGULAR else (u_aux_in - f2 * u) + f2 * u_sat
            if self.res_skip != 0:
                self.res_skip -= 1
            if not -sp.plausibility.plaus_span_V <= u_sat <= sp.plausibility.plaus_span_V:   # beyond the fit
                self.res_wide = sp.plausibility.plaus_settle
            elif self.res_wide != 0:
                self.res_wide -= 1
            self.res_y = y
            if fault:   # as a call at neutral: the check waits again
                self.res_skip = sp.plausibility.plaus_wait
        if not hold_x:
            self.hinf_x = x_new
        if sp.plausibility.plaus_frozen > 0 and not fault:   # a call on predicted values keeps them
            self.res_ds2, self.res_ds = self.res_ds, s - self.s_prev    # for the frozen-position check
        self.velocity, self.s_prev = v, s
        if gpc_run:
            if self.dtheta:
                self.dtheta = [flush(dtheta0)] + self.dtheta[:-1]
            if self.ddp:
                for tk, d in zip(gt, self.ddp):  # filtered move ddp / T
                    ddp -= tk * d
                self.ddp = [flush(ddp)] + self.ddp[:-1]
            self.theta_prev, self.dp_ref, self.gpc_quiet = theta_g, dp, min(self.gpc_quiet + 1, self._quiet_cap) if abs(inc) < 0.5 * q else 0
            self.saturation = saturation      # a new GPC period starts with this call
            status |= STATUS_GPC_RAN
        else:
            self.saturation |= saturation
        if sp.inner_rate_multiple > 1:
            self.phase = 0 if self.phase + 1 >= sp.inner_rate_multiple else self.phase + 1
        volts = sp.neutral_V + u_sat  # clipped to the absolute range too, as the C
        volts = sp.neutral_V + sp.u_max_V if volts > sp.neutral_V + sp.u_max_V else volts
        volts = sp.neutral_V + sp.u_min_V if volts < sp.neutral_V + sp.u_min_V else volts
        return StepOutput(volts, dp_in, u_aux, status)
