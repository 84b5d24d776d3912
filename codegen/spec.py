"""``controller_spec(cfg, plant, synthesis) -> ControllerSpec``: every number the C embeds.

The spec is plain data (floats, ints, tuples). The templates render it, the Python reference
(:mod:`codegen.reference`) runs it, and manifest.json records it, so all three see the same
numbers. Units are SI; "y" is the linearized output (Pa for "pressure_difference", N for
"force") and "load" the load coordinate (rad for a rotary arm, m for a linear axis).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from pneucascade import __version__
from pneucascade.config import Config, config_hash
from pneucascade.errors import ConfigError

from .plausibility import STATUS_POSITION_PREDICTED, STATUS_PRESSURE_PREDICTED, STATUS_SENSOR_FAULT, Plausibility, plausibility, plausibility_json  # noqa: F401
from .rest_gpc import RestGpc, gpc_sizes, rest_gpc, rest_json

# Bit flags of NAME_out_t.status, shared by the templates and the reference.
STATUS_SATURATED = 1
STATUS_BAD_INPUT = 2
STATUS_SINGULAR = 4
STATUS_REF_LIMITED = 8
STATUS_GPC_RAN = 16

# Bits of NAME_t.sync (what the next plausible sample must re-synchronise, issue 18 item 2).
SYNC_POSITION = 1   # s_prev, theta_prev hold no measurement (init, reset with a bad position)
SYNC_REF = 2        # dp_ref is not seeded yet (init, reset): it starts from the measured y
SYNC_GAP = 4        # calls were rejected (BAD_INPUT) since the last plausible sample
# After at most this many skipped GPC samples the gap's motion is split into equal increments (the
# history before it kept); after more, the GPC restarts from one measured increment (NAME_gpc_resync).
# Measured in the loop (rodless pulse, encoder dropouts just after the 0.5 s edge, Python reference):
# splitting gave 0.10-0.29 deg of deviation for gaps of 1-3 GPC samples (1-11 ms) against
# 0.59-0.82 deg restarting, but 3-11 rail samples for 4-6 (16-30 ms), where restarting gave none.
GPC_INTERP_MAX = 3
GPC_FILL = 0xFFFFFFFF

# |x| below this is stored as 0 in the state (velocity, H-infinity state, the GPC's filtered
# increments, the position): no subnormal is ever stored (FPU flags stay clear, x86 stays fast).
# In the state's own units (m/s, y units, load units); far below any meaningful value, and a
# normal number in float (FLT_MIN = 1.2e-38).
FLUSH_TINY = 1.0e-30


@dataclass(frozen=True)
class ControllerSpec:
    """The generated controller, as data.

    Attributes
    ----------
    step_period_s:
        UNAME_TS: the period [s] at which NAME_step is called (the inner sample time).
    inner_rate_multiple:
        The GPC runs on every ``inner_rate_multiple``-th call (outer period = multiple * TS).
    horizon, n1:
        UNAME_HORIZON = N2; ``ref[i]`` is the reference ``w(t + 1 + i)``, i = 0..N2-1; the GPC
        uses ``ref[n1-1 .. horizon-1]``.
    s_per_load:
        Cylinder position per load unit [m/rad or 1]: ``s = s_per_load * position``.
    y_c1, y_c2:
        ``y = y_c1 p1 - y_c2 p2`` (1, 1 for the pressure difference; A1, A2 [m^2] for the force).
    position_limit:
        [load unit]; ``|position|`` above it is BAD_INPUT (stroke/2 plus the config margin,
        capped so that both chamber volumes stay above half their dead volume).
    pressure_min_Pa, pressure_max_Pa:
        Plausible absolute pressure readings.
    neutral_V, u_min_V, u_max_V:
        Neutral voltage [V] and the command range relative to neutral [V].
    ref_min, ref_max:
        Clamp of the inner reference dp_ref [y unit]: the output y reachable with the supply.
    f2_guard:
        ``f2`` below it is SINGULAR, one-sided (a negative f2 too) [y unit / (s V)].
    vel_a, vel_b:
        Filtered differentiator ``v(k) = vel_a v(k-1) + vel_b (s(k) - s(k-1))`` [1, 1/s]
        (Tustin of ``wc s / (s + wc)``, wc = 2 pi velocity_cutoff_Hz).
    hinf_ad, hinf_bd, hinf_cd, hinf_dd:
        Discrete H-infinity controller at TS: ``x+ = Ad x + Bd e``, ``u_aux = Cd x + Dd e``,
        ``e = y - dp_ref`` [y unit], u_aux [y unit/s]. ``hinf_ad`` row-major.
    gpc_ke:
        Preview gains [y unit / load unit], one per ``ref[i]`` (zero for i < n1 - 1).
    gpc_c_dy:
        Gains of ``dtheta(t), dtheta(t-1), ...`` [y unit / load unit].
    gpc_r:
        Gains of ``ddp_ref(t-1), ddp_ref(t-2), ...`` (dimensionless), filtered by 1/T.
    linearization, law_digest:
        ``controller.linearization`` ("paper_fit" or "piecewise") and the first 16 hex digits of
        the SHA-256 of CasADi's serialization of NAME_law_and_gain: the law the C embeds, so that
        two specs with the same digest carry the same law.
    payload_grid_kg, max_payload_kg:
        Payloads [kg] at the tip (on top of ``load.tip_mass_kg``) at which the GPC was designed,
        ascending from 0, and the largest payload NAME_set_payload accepts.
    gpc_ke_tab, gpc_c_tab, gpc_r_tab:
        One row of ``gpc_ke``, ``gpc_c_dy``, ``gpc_r`` per design payload (rows padded with zeros
        to one length); NAME_set_payload interpolates linearly between rows. ``gpc_ke``,
        ``gpc_c_dy``, ``gpc_r`` are the rows of payload 0.
    gpc_t:
        ``T(z^-1) = 1 + t[0] z^-1 + ...`` without its leading 1 (ascending, dimensionless); the
        GPC's increments ``dtheta`` and ``ddp_ref`` are filtered by 1/T. Empty: T = 1.
    preview_limit:
        ``sum |ke| * 2 position_limit`` [y unit]: a bound of the preview sum (the refs are
        clamped to ``ref_limit`` < ``position_limit`` first, so the sum never reaches it).
    ref_limit:
        UNAME_REF_LIMIT [load unit]: ``(1 - codegen.reference_margin) * stroke/2``; the
        ke-weighted mean of the refs is clamped to ``[-ref_limit, ref_limit]`` (for a constant
        preview, every ``ref[i]``), STATUS_REF_LIMITED.
    ff_force, ff_gain:
        Friction feedforward ``ff = ff_force * clip(ff_gain * (ref[1] - ref[0]), -1, 1)`` [y unit],
        added to the inner reference: ``ff_force`` is the Coulomb estimate in y units, ``ff_gain``
        [1/load unit] turns the reference increment into the reference velocity over the ramp
        velocity. ``ff_force = 0`` disables it.
    """

    name: str
    uname: str
    precision: Literal["float", "double"]
    tool_version: str
    config_hash: str
    description: str
    linearized_output: Literal["pressure_difference", "force"]
    load_unit: str
    ref_unit: str
    step_period_s: float
    outer_period_s: float
    inner_rate_multiple: int
    horizon: int
    n1: int
    s_per_load: float
    y_c1: float
    y_c2: float
    position_limit: float
    pressure_min_Pa: float
    pressure_max_Pa: float
    neutral_V: float
    u_min_V: float
    u_max_V: float
    ref_min: float
    ref_max: float
    f2_guard: float
    vel_a: float
    vel_b: float
    hinf_ad: tuple[tuple[float, ...], ...]
    hinf_bd: tuple[float, ...]
    hinf_cd: tuple[float, ...]
    hinf_dd: float
    gpc_t: tuple[float, ...]
    linearization: str
    law_digest: str
    payload_grid_kg: tuple[float, ...]
    max_payload_kg: float
    gpc_ke_tab: tuple[tuple[float, ...], ...]
    gpc_c_tab: tuple[tuple[float, ...], ...]
    gpc_r_tab: tuple[tuple[float, ...], ...]
    preview_limit: float
    ff_force: float
    ff_gain: float
    ref_limit: float
    plausibility: Plausibility = Plausibility()   # the SENSOR_FAULT check's numbers (codegen/plausibility.py)
    rest: RestGpc = RestGpc()                     # the GPC's rest gains (codegen/rest_gpc.py)

    @property
    def ts_us(self) -> int:
        """UNAME_TS_US: the call period in whole microseconds."""
        return int(round(self.step_period_s * 1e6))

    @property
    def gpc_ref_range(self) -> tuple[float, float]:
        """[min, max] of the GPC's own dp_ref [y unit]: the reachable range [ref_min, ref_max]
        shrunk by the friction feedforward's magnitude ``ff_force``, so that the inner reference
        dp_ref + ff stays within the reachable range without a clamp on every call. Checked with
        the literals rounded to float and to double and the sum in float and double (every build
        the header allows), stepped inward by one ulp where rounding needs it."""
        lo, hi = self.ref_min + self.ff_force, self.ref_max - self.ff_force
        for _ in range(8):
            if _sum_within(hi, self.ff_force, self.ref_max, +1) and _sum_within(lo, -self.ff_force, self.ref_min, -1):
                return lo, hi
            hi, lo = float(np.nextafter(np.float32(hi), np.float32(lo))), float(np.nextafter(np.float32(lo), np.float32(hi)))
        raise ConfigError(f"{self.name} [controller]", "controller.friction_feedforward_N",
                          "leaves no room for dp_ref within the reachable output range")

    @property
    def valve_sum_exact(self) -> bool:
        """Whether neutral + u stays within [neutral + u_min, neutral + u_max] for every u in
        [u_min, u_max] in every build (float and double literals and sums): then the C needs no
        clip of the absolute voltage (rounding is monotonic)."""
        return (_sum_within(self.neutral_V, self.u_max_V, self.neutral_V + self.u_max_V, +1)
                and _sum_within(self.neutral_V, self.u_min_V, self.neutral_V + self.u_min_V, -1))

    @property
    def vel_ss(self) -> float:
        """``vel_b / (1 - vel_a)`` [1/s]: the velocity estimate's steady state per unit of
        position increment per call (about 1 / TS); a resync after a gap starts there."""
        return self.vel_b / (1.0 - self.vel_a)

    @property
    def gpc_inv_t1(self) -> float:
        """``1 / T(1) = 1 / (1 + sum(gpc_t))``: the steady state of the T filter per unit of
        constant increment (1 without an observer polynomial)."""
        return 1.0 / (1.0 + sum(self.gpc_t))

    @property
    def hinf_order(self) -> int:
        return len(self.hinf_bd)

    @property
    def gpc_ke(self) -> tuple[float, ...]:
        """The preview gains of payload 0 (the first row of ``gpc_ke_tab``)."""
        return self.gpc_ke_tab[0]

    @property
    def gpc_c_dy(self) -> tuple[float, ...]:
        """The increment gains of payload 0 (the first row of ``gpc_c_tab``)."""
        return self.gpc_c_tab[0]

    @property
    def gpc_r(self) -> tuple[float, ...]:
        """The past-move gains of payload 0 (the first row of ``gpc_r_tab``)."""
        return self.gpc_r_tab[0]

    @property
    def n_dtheta(self) -> int:
        """Length of NAME_t.dtheta: the (filtered) increments dtheta(t-1), ... that c_dy and T use."""
        return max(len(self.gpc_c_dy) - 1, len(self.gpc_t))

    @property
    def n_ddp(self) -> int:
        """Length of NAME_t.ddp: the (filtered) moves ddp(t-1), ... that r and T use."""
        return max(len(self.gpc_r), len(self.gpc_t))

    def to_json(self) -> dict[str, Any]:
        """The embedded numbers, for manifest.json."""
        return {
            "step_period_s": self.step_period_s, "outer_period_s": self.outer_period_s,
            "inner_rate_multiple": self.inner_rate_multiple, "horizon": self.horizon, "n1": self.n1,
            "s_per_load": self.s_per_load, "y": {"c1": self.y_c1, "c2": self.y_c2, "meaning": "y = c1 p1 - c2 p2"},
            "limits": {"position": self.position_limit, "pressure_min_Pa": self.pressure_min_Pa,
                       "pressure_max_Pa": self.pressure_max_Pa, "u_min_V": self.u_min_V,
                       "u_max_V": self.u_max_V, "neutral_V": self.neutral_V, "ref_min": self.ref_min,
                       "ref_max": self.ref_max, "f2_guard": self.f2_guard, "preview_limit": self.preview_limit,
                       "ref_limit": self.ref_limit, "flush_tiny": FLUSH_TINY},
            "velocity_filter": {"a": self.vel_a, "b": self.vel_b, "steady": self.vel_ss,
                                "recurrence": "v(k) = a v(k-1) + b (s(k) - s(k-1)), s in m, v in m/s",
                                "steady_meaning": "b / (1 - a): v per position increment per call, at steady motion"},
            "hinf_discrete": {"Ad": [list(r) for r in self.hinf_ad], "Bd": list(self.hinf_bd),
                              "Cd": list(self.hinf_cd), "Dd": self.hinf_dd,
                              "recurrence": "x+ = Ad x + Bd e, u_aux = Cd x + Dd e, e = y - dp_ref"},
            "law": {"linearization": self.linearization, "digest": self.law_digest,
                    "digest_of": "sha256 of casadi.Function.serialize() of NAME_law_and_gain, 16 hex digits"},
            "payload": {"grid_kg": list(self.payload_grid_kg), "max_kg": self.max_payload_kg,
                        "ke": [list(r) for r in self.gpc_ke_tab], "c_dy": [list(r) for r in self.gpc_c_tab],
                        "r": [list(r) for r in self.gpc_r_tab],
                        "interpolation": "linear in kg between grid rows (NAME_set_payload)"},
            "gpc_safe": {"ke": list(self.gpc_ke), "c_dy": list(self.gpc_c_dy), "r": list(self.gpc_r),
                         "ke_index": "ke[i] weights ref[i] = w(t+1+i)", "inv_t1": self.gpc_inv_t1,
                         **({"t": list(self.gpc_t), "n_dtheta": self.n_dtheta, "n_ddp": self.n_ddp,
                             "filter": "dtheta_f = dtheta / T, ddp_f = ddp / T, T = 1 + t[0] z^-1 + ..."}
                            if self.gpc_t else {}), **rest_json(self.rest)},
            "plausibility": plausibility_json(self.plausibility),
            "friction_feedforward": {"force": self.ff_force, "gain": self.ff_gain,
                                     "law": "ff = force * clip(gain * (ref[1] - ref[0]), -1, 1), e = y - (dp_ref + ff)"},
        }


def _sum_within(a: float, b: float, bound: float, side: int) -> bool:
    """Whether a + b is on the inside (side +1: <=, -1: >=) of ``bound`` when the three literals are
    rounded to float or to double and the sum is done in float or double (a float literal in a
    double build included): the C's constants and arithmetic in every build."""
    for lit, arith in ((np.float32, np.float32), (np.float32, np.float64), (np.float64, np.float64)):
        total = arith(lit(a)) + arith(lit(b))
        limit = arith(lit(bound))
        if (total > limit) if side > 0 else (total < limit):
            return False
    return True


def law_digest(plant: Any) -> str:
    """16 hex digits of the SHA-256 of the serialized NAME_law_and_gain of ``plant``."""
    from .casadi_law import law_and_gain

    return hashlib.sha256(law_and_gain(plant).serialize().encode()).hexdigest()[:16]


def _vec(a: Any) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(a, dtype=float).ravel())


def _check_finite(name: str, values: tuple[float, ...]) -> None:
    if not all(math.isfinite(v) for v in values):
        raise ConfigError("(synthesis)", name, "has a non-finite coefficient; cannot generate C")


def controller_spec(cfg: Config, plant: Any, synthesis: Any) -> ControllerSpec:
    """Collect the numbers of the generated controller from the config and the two stages.

    Parameters
    ----------
    cfg:
        The resolved config.
    plant:
        ``model.PlantModel``.
    synthesis:
        ``synthesis.pipeline.Synthesis`` (uses ``hinf.Ad, Bd, Cd, Dd`` and the GPC safe form
        ``gpc.ke, c_dy, r, N1, N2``).

    Raises
    ------
    ConfigError
        When the plausibility limits of ``[codegen]`` contradict the supply pressures.
    """
    cg, ctl = cfg.codegen, cfg.controller
    source = f"{cfg.name} [codegen]"
    if cg.pressure_min_Pa >= plant.p_atm:
        raise ConfigError(source, "codegen.pressure_min_Pa",
                          f"must be below atmospheric {plant.p_atm:g} Pa (got {cg.pressure_min_Pa:g})")
    if cg.pressure_max_Pa <= plant.p_supply:
        raise ConfigError(source, "codegen.pressure_max_Pa",
                          f"must be above the supply {plant.p_supply:g} Pa (got {cg.pressure_max_Pa:g})")
    rotary = plant.load_type == "rotary"
    s_per_load = float(plant.pulley_radius_m) if rotary else 1.0
    dead1 = plant.V1_0 - plant.A1 * plant.stroke_m / 2
    dead2 = plant.V2_0 - plant.A2 * plant.stroke_m / 2
    s_lim = min((1.0 + cg.position_margin) * plant.stroke_m / 2,
                plant.stroke_m / 2 + 0.5 * dead1 / plant.A1, plant.stroke_m / 2 + 0.5 * dead2 / plant.A2)
    pos_lim = s_lim / s_per_load
    force = plant.linearized_output == "force"
    c1, c2 = (plant.A1, plant.A2) if force else (1.0, 1.0)
    ps, pa = plant.p_supply, plant.p_atm
    ref_max, ref_min = c1 * ps - c2 * pa, c1 * pa - c2 * ps

    h = synthesis.hinf
    Ad = np.atleast_2d(np.asarray(h.Ad, dtype=float))
    n = Ad.shape[0]
    Bd = np.asarray(h.Bd, dtype=float).reshape(n)
    Cd = np.asarray(h.Cd, dtype=float).reshape(n)
    Dd = float(np.asarray(h.Dd, dtype=float).reshape(()))
    g = synthesis.gpc
    N1, N2 = int(g.N1), int(g.N2)
    designs, rests = tuple(synthesis.gpc_payload) or (g,), tuple(getattr(synthesis, "gpc_rest", ()))
    n_c, n_r, n_t = gpc_sizes(designs, rests)
    pad = (lambda v, n: tuple(float(x) for x in np.asarray(v, dtype=float)) + (0.0,) * (n - len(v)))
    ke_rows = []
    for d in designs:
        ke_d = np.zeros(N2)
        ke_d[N1 - 1:] = np.asarray(d.ke, dtype=float)
        ke_rows.append(_vec(ke_d))
    c_rows = tuple(pad(d.c_dy, n_c) for d in designs)
    r_rows = tuple(pad(d.r, n_r) for d in designs)
    Tsi = ctl.inner_sample_time_s
    wc = 2 * math.pi * ctl.velocity_cutoff_Hz
    if ctl.friction_feedforward_N > 0 and N2 < 2:
        raise ConfigError(source, "controller.friction_feedforward_N",
                          f"needs a preview of at least 2 samples (controller.gpc.N2 = {N2}); set it to 0 or raise N2")
    ff_force = ctl.friction_feedforward_N / (1.0 if force else plant.A1)
    ff_gain = s_per_load / (ctl.sample_time_s * ctl.friction_feedforward_velocity_m_per_s)
    spec = ControllerSpec(
        name=cfg.name, uname=cfg.uname, precision=cg.precision, tool_version=__version__,
        config_hash=config_hash(cfg), description=cfg.description,
        linearized_output=plant.linearized_output, load_unit="rad" if rotary else "m",
        ref_unit="N" if force else "Pa", step_period_s=Tsi, outer_period_s=ctl.sample_time_s,
        inner_rate_multiple=ctl.inner_rate_multiple, horizon=N2, n1=N1, s_per_load=s_per_load,
        y_c1=float(c1), y_c2=float(c2), position_limit=float(pos_lim),
        pressure_min_Pa=cg.pressure_min_Pa, pressure_max_Pa=cg.pressure_max_Pa,
        neutral_V=cfg.valve.neutral_voltage_V, u_min_V=cfg.valve.min_voltage_V - cfg.valve.neutral_voltage_V,
        u_max_V=cfg.valve.max_voltage_V - cfg.valve.neutral_voltage_V,
        ref_min=float(ref_min), ref_max=float(ref_max), f2_guard=float(plant.f2_guard),
        vel_a=(2 - wc * Tsi) / (2 + wc * Tsi), vel_b=2 * wc / (2 + wc * Tsi),
        hinf_ad=tuple(_vec(r) for r in Ad), hinf_bd=_vec(Bd), hinf_cd=_vec(Cd), hinf_dd=Dd,
        gpc_t=_vec(g.t_filter[1:]) + (0.0,) * (n_t - len(g.t_filter) + 1), rest=rest_gpc(cfg, rests, n_c, n_r, n_t),
        payload_grid_kg=tuple(float(m) for m in (synthesis.payload_grid_kg if synthesis.gpc_payload else (0.0,))),
        max_payload_kg=float(cfg.load.max_payload_kg), gpc_ke_tab=tuple(ke_rows), gpc_c_tab=c_rows,
        gpc_r_tab=r_rows, linearization=ctl.linearization, law_digest=law_digest(plant),
        preview_limit=float(max(np.sum(np.abs(row)) for row in ke_rows) * 2 * pos_lim),
        ff_force=float(ff_force), ff_gain=float(ff_gain),
        ref_limit=float((1.0 - cg.reference_margin) * plant.stroke_m / 2 / s_per_load),
        plausibility=plausibility(cfg, s_per_load, Tsi, (2 - wc * Tsi) / (2 + wc * Tsi)),
    )
    for field_name in ("hinf_bd", "hinf_cd", "gpc_ke", "gpc_c_dy", "gpc_r", "gpc_t"):
        _check_finite(field_name, getattr(spec, field_name))
    for field_name in ("gpc_ke_tab", "gpc_c_tab", "gpc_r_tab"):
        _check_finite(field_name, tuple(v for r in getattr(spec, field_name) for v in r))
    if not all(sum(row) > 0.0 for row in spec.gpc_ke_tab):
        # the reference limit clamps the ke-weighted mean of the refs: the weights must sum to > 0
        raise ConfigError(source, "controller.gpc", "gives preview gains ke whose sum is not positive; "
                          "the reference limit (UNAME_REF_LIMIT) needs sum(ke) > 0")
    # every embedded number must be a finite value of the C real type
    limit = 3.4028234e38 if cg.precision == "float" else 1.7976931348623157e308
    for f in dataclasses.fields(spec):
        value = getattr(spec, f.name)
        flat = [v for r in value for v in (r if isinstance(r, tuple) else (r,))] if isinstance(value, tuple) else [value]
        if any(isinstance(v, float) and not (math.isfinite(v) and abs(v) <= limit) for v in flat):
            raise ConfigError(source, f"(embedded constant {f.name})",
                              f"is not a finite {cg.precision}; check the controller.* values it comes from")
    _check_finite("hinf_ad", tuple(v for r in spec.hinf_ad for v in r) + (spec.hinf_dd,))
    return spec
