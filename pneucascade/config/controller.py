"""Config tables of the controller design and its C: ``[controller]`` with ``[controller.hinf]``
(and its ``[[controller.hinf.region]]`` array), ``[controller.gpc]``, and ``[codegen]``.

Each table is a frozen dataclass whose field metadata is its check (:mod:`pneucascade.schema`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from pneucascade.schema import between, nonnegative, positive, spec

MAX_SAMPLE_TIME_S = 0.1                    # the paper samples at 5 ms


@dataclass(frozen=True)
class Region:
    """One LMI region of the complex plane (s-plane); a list of them is their intersection.

    kind = "disk": centre ``center`` (real, rad/s) and ``radius``; "halfplane": Re z < -``alpha``;
    "sector": damping >= ``min_damping``; "vstrip": ``left`` < Re z < ``right``;
    "hstrip": |Im z| < ``half_width``.
    """

    kind: Literal["disk", "halfplane", "sector", "vstrip", "hstrip"]
    center: float | None = field(default=None, metadata=spec("rad/s"))
    radius: float | None = field(default=None, metadata=positive("rad/s"))
    alpha: float | None = field(default=None, metadata=spec("rad/s"))
    min_damping: float | None = field(default=None, metadata=between(0.0, 1.0, lo_open=True, hi_open=True))
    left: float | None = field(default=None, metadata=spec("rad/s"))
    right: float | None = field(default=None, metadata=spec("rad/s"))
    half_width: float | None = field(default=None, metadata=positive("rad/s"))

    _NEEDS = {"disk": ("center", "radius"), "halfplane": ("alpha",), "sector": ("min_damping",),
              "vstrip": ("left", "right"), "hstrip": ("half_width",)}

    def validate(self) -> tuple[str, str] | None:
        needs = self._NEEDS[self.kind]
        for name in ("center", "radius", "alpha", "min_damping", "left", "right", "half_width"):
            present = getattr(self, name) is not None
            if name in needs and not present:
                return name, f"missing key (a {self.kind} region needs {', '.join(needs)})"
            if name not in needs and present:
                return name, f"unknown key for a {self.kind} region (it takes {', '.join(needs)})"
        if self.kind == "vstrip" and not self.left < self.right:
            return "right", f"must be > left = {self.left:g} (got {self.right:g})"
        return None


@dataclass(frozen=True)
class Hinf:
    """Inner pressure (or force) loop: H-infinity synthesis with an LMI pole region."""

    source: Literal["synthesize", "published"] = field(metadata=spec(doc="'published' uses num/den below"))
    region: tuple[Region, ...]
    # Generalized plant (docs/design-notes.md), y in Pa or N ("unit of y"), u = u_aux = dy/dt:
    #   dy/dt = weight_disturbance b + u,  e = [weight_direct b - weight_performance y, weight_control u],
    #   measured y + weight_noise v.  Only the ratios matter: w_p/w_u and w_b/w_v are frequencies.
    weight_performance: float = field(metadata=positive("1/y", doc="e1 = -weight_performance y (+ direct term)"))
    weight_control: float = field(metadata=positive("s/y", doc="e2 = weight_control u_aux"))
    weight_disturbance: float = field(metadata=positive("y/s", doc="b enters dy/dt scaled by this"))
    weight_noise: float = field(metadata=positive("y", doc="v enters the measurement scaled by this"))
    solver: Literal["clarabel", "scs"]
    discretization: Literal["tustin", "zoh"]
    weight_direct: float = field(default=0.0, metadata=spec(doc="D11[0,0], b -> e1; 1 is eq. (39) as printed"))
    gamma_max: float | None = field(default=None, metadata=positive(doc="fail when the optimal gamma exceeds it"))
    published_num: tuple[float, ...] = field(default=(), metadata=spec(doc="K(s) numerator, descending powers of s"))
    published_den: tuple[float, ...] = field(default=(), metadata=spec(doc="K(s) denominator, descending powers of s"))

    def validate(self) -> tuple[str, str] | None:
        if not self.region:
            return "region", "must list at least one region"
        if self.source == "published" and (not self.published_num or not self.published_den):
            return "published_num", "must be given (with published_den) when source = 'published'"
        if self.published_den and (self.published_den[0] == 0.0 or len(self.published_num) > len(self.published_den)):
            return ("published_den", "must have a non-zero leading coefficient and degree >= that of "
                    "published_num (a proper K(s))")
        return None


@dataclass(frozen=True)
class Gpc:
    """Outer position loop: Generalized Predictive Control on the CARIMA model."""

    N1: int = field(metadata=between(1, 1000))
    N2: int = field(metadata=between(1, 1000, doc="prediction horizon; the C holds N2 references"))
    Nu: int = field(metadata=between(1, 1000))
    lambda_: float = field(metadata=nonnegative(key="lambda", doc="control-increment weight"))
    delta: float = field(metadata=positive(doc="tracking-error weight"))
    equivalent_mass_kg: float | None = field(default=None, metadata=positive(
        "kg", doc="M of G_position = G_cl/(M s^2), at the cylinder; default: computed from the arm and load"))
    robust_payload_kg: float = field(default=0.0, metadata=between(
        0.0, 1000.0, "kg", doc="tip mass the GPC is designed for on top of the told payload; a design for "
        "the heaviest untold load stays damped with lighter ones"))
    payload_points: int = field(default=3, metadata=between(
        1, 8, doc="GPC designs evenly spaced over [0, load.max_payload_kg]; the C interpolates between them"))
    reference_alpha: float = field(default=0.0, metadata=between(
        0.0, 1.0, hi_open=True, doc="Clarke's reference trajectory r(t+j) = a r(t+j-1) + (1-a) w(t+j) from "
        "r(t) = y(t); 0: track w itself"))
    preview_design: Literal["own", "matched"] = field(default="own", metadata=spec(
        doc="preview weights: 'own' from the feedback's own GPC design; 'matched': chosen for the told "
        "load with the feedback kept (two degrees of freedom, synthesis/preview.py)"))
    preview_payload_kg: float = field(default=0.0, metadata=between(
        0.0, 1000.0, "kg", doc="matched preview only: tip mass its model carries on top of the told payload"))
    preview_smoothing_s: float = field(default=0.0, metadata=between(
        0.0, 1.0, "s", doc="sigma of the centred Gaussian that smooths the previewed reference; 0: none. With the matched "
        "preview: of the smoothed step its fit aims at"))
    preview_chirp_weight: float = field(default=1.0, metadata=between(
        0.0, 1e6, doc="matched preview only: weight of the chirp against the smoothed step in its fit"))
    observer_poles: tuple[float, ...] = field(default=(), metadata=spec(
        doc="z-plane poles in [0, 1) of the observer polynomial T(z^-1) at sample_time_s; empty: T = 1"))
    rest_observer_poles: tuple[float, ...] = field(default=(), metadata=spec(
        doc="z-plane poles in [0, 1) of the observer polynomial of the GPC at rest (constant preview, the encoder "
        "quiet; docs/firmware.md 'The rest gains'), the same GPC otherwise; empty: no rest gains"))
    rest_quiet_s: float = field(default=0.08, metadata=between(
        0.0, 10.0, "s", doc="how long the encoder must stay within half a count, under a constant preview, before the "
        "rest gains take over (rounded to whole GPC samples, at least one)"))

    def validate(self) -> tuple[str, str] | None:
        if self.reference_alpha > 0.0 and self.N1 != 1:
            return "reference_alpha", f"needs N1 = 1 (got N1 = {self.N1})"
        for key, poles in (("observer_poles", self.observer_poles), ("rest_observer_poles", self.rest_observer_poles)):
            if any(not (0.0 <= p < 1.0) for p in poles):
                return key, f"each pole must be in [0, 1) (got {list(poles)})"
            if len(poles) > 4:
                return key, f"at most 4 poles (got {len(poles)})"
        if self.N2 < self.N1:
            return "N2", f"must be >= N1 = {self.N1} (got {self.N2})"
        if self.Nu > self.N2:
            return "Nu", f"must be <= N2 = {self.N2} (got {self.Nu})"
        return None


@dataclass(frozen=True)
class Controller:
    sample_time_s: float = field(metadata=positive("s", doc="outer (GPC) sample time"))
    inner_sample_time_s: float = field(metadata=positive("s", doc="inner (H-inf) sample time; divides sample_time_s"))
    velocity_cutoff_Hz: float = field(metadata=positive("Hz", doc="filtered differentiator for the encoder"))
    min_linearizing_gain: float = field(metadata=between(
        0.0, 0.5, lo_open=True, doc="guard on f2, as a fraction of its nominal value; f2 stays above 0.7 of "
        "it over the valve fit, so a larger guard would make the controller singular where it must work"))
    hinf: Hinf
    gpc: Gpc
    friction_feedforward_N: float = field(default=0.0, metadata=nonnegative(
        "N", doc="Coulomb friction estimate added to the inner reference along the reference velocity; 0: off"))
    friction_feedforward_velocity_m_per_s: float = field(default=0.005, metadata=between(
        1e-5, 10.0, "m/s", doc="reference velocity at which the friction feedforward reaches its full value"))
    linearization: Literal["paper_fit", "piecewise"] = field(default="paper_fit", metadata=spec(
        doc="'paper_fit': eq. (10) on the eq. (4) valve fit; 'piecewise': exact inversion of the ISO 6358 "
            "valve, one affine branch per side of neutral (docs/linearization.md)"))

    @property
    def inner_rate_multiple(self) -> int:
        """How many inner (H-inf) samples per outer (GPC) sample."""
        return round(self.sample_time_s / self.inner_sample_time_s)

    def validate(self) -> tuple[str, str] | None:
        if self.sample_time_s > MAX_SAMPLE_TIME_S:
            return ("sample_time_s", f"must be in (0, {MAX_SAMPLE_TIME_S:g}] s (got {self.sample_time_s:g}; "
                    "a value in ms?)")
        m = self.sample_time_s / self.inner_sample_time_s
        if abs(m - round(m)) > 1e-9 * m or round(m) < 1 or round(m) > 100:
            return ("inner_sample_time_s", f"must divide sample_time_s = {self.sample_time_s:g} s "
                    f"into 1 to 100 whole inner samples (got {self.inner_sample_time_s:g} s, ratio {m:.6g})")
        nyquist = 0.5 / self.inner_sample_time_s
        if self.velocity_cutoff_Hz >= nyquist:
            return ("velocity_cutoff_Hz", f"must be below the inner Nyquist frequency {nyquist:g} Hz "
                    f"(got {self.velocity_cutoff_Hz:g})")
        return None


@dataclass(frozen=True)
class Codegen:
    """Options of the generated C (codegen/); the plausibility limits define UNAME_STATUS_BAD_INPUT."""

    precision: Literal["float", "double"] = field(metadata=spec(doc="NAME_real_t (overridable by the UNAME_USE_DOUBLE macro)"))
    position_margin: float = field(default=0.1, metadata=between(0.0, 1.0, doc=(
        "a position beyond (1 + margin) * stroke/2 from mid-stroke is physically impossible")))
    reference_margin: float = field(default=0.05, metadata=between(0.0, 0.5, doc=(
        "fraction of stroke/2 kept clear of each end stop: the GPC clamps every reference to "
        "+-(1 - margin) * stroke/2 from mid-stroke (UNAME_REF_LIMIT, UNAME_STATUS_REF_LIMITED)")))
    pressure_min_Pa: float = field(default=1.0e4, metadata=positive("Pa", doc="absolute; a lower reading is a sensor fault"))
    pressure_max_Pa: float = field(default=1.5e6, metadata=positive("Pa", doc="absolute; a higher reading is a sensor fault"))
    # Model-based plausibility (UNAME_STATUS_SENSOR_FAULT, docs/firmware.md "Faults"): the residual
    # r = (y(k) - y(k-1)) - TS * z(k), z the predicted dy/dt (the u_aux the sent command achieves in
    # the model, one call of computation delay and a first-order lag for the spool), is implausible
    # when |r| > dy_threshold + dy_relative * TS |z|; plausibility_samples of them in a row latch
    # the fault. A position step |ds - v TS| beyond position_threshold rejects that sample at once.
    plausibility_samples: int = field(default=0, metadata=between(0, 1000, doc=(
        "K: consecutive implausible samples that latch SENSOR_FAULT; 0 turns the check off")))
    plausibility_dy_threshold: float = field(default=1.0e4, metadata=positive("y", doc=(
        "absolute part of the y-residual threshold, in y units (Pa for the pressure difference, N for the force)")))
    plausibility_dy_relative: float = field(default=1.0, metadata=nonnegative(doc=(
        "relative part of the y-residual threshold, a fraction of the predicted change TS |z|")))
    # Frozen reading (issue 16): a pressure sensor read through an ADC whose noise spans more than
    # one step never gives the same raw value N times in a row; N in a row (each sensor counted on
    # its own) is SENSOR_FAULT for that call, the call rejected, until the reading moves again.
    plausibility_frozen_samples: int = field(default=0, metadata=between(0, 1000, doc=(
        "N: identical raw readings in a row of p1 or p2 that flag SENSOR_FAULT (the call rejected, not latched); "
        "0 turns the check off")))
    # Sensor prediction (issue 16; docs/firmware.md "Faults"): while only the position reading is bad
    # (both pressures plausible), the whole cascade, the GPC included, runs on a position dead-reckoned
    # from the measured pressure force; while one pressure alone is bad (the position plausible), the
    # inner loop runs on y predicted by the plausibility check's model (dy/dt = the achieved u_aux); for
    # at most this long since the last accepted call; beyond it, neutral.
    sensor_predict_s: float = field(default=0.0, metadata=between(0.0, 0.05, doc=(
        "s: how long the controller runs on through a bad position reading (on a position predicted from the "
        "pressure force, STATUS_POSITION_PREDICTED) or one bad pressure reading (on a predicted y, "
        "STATUS_PRESSURE_PREDICTED) before the neutral response; 0 turns it off")))
    # Each half can be turned off alone (the Cortex-M4 text budget of 6144 B does not hold both for the
    # double-acting controller; docs/firmware.md "The sensor prediction").
    sensor_predict_position: bool = field(default=True, metadata=spec(doc=(
        "whether the sensor prediction covers a bad position reading (predicted from the pressure force); "
        "false: a position fault gets the neutral response")))
    sensor_predict_pressure: bool = field(default=True, metadata=spec(doc=(
        "whether the sensor prediction also covers one bad pressure reading (y predicted; needs "
        "plausibility_samples > 0); false: a pressure fault gets the neutral response")))
    plausibility_position_threshold: float = field(default=1.0e-2, metadata=positive(doc=(
        "|s(k) - s(k-1) - v TS| above it [rad for an arm, m for a linear axis, load units] rejects the sample")))

    def validate(self) -> tuple[str, str] | None:
        if self.plausibility_frozen_samples == 1:
            return ("plausibility_frozen_samples", "must be 0 (off) or at least 2: one reading cannot repeat itself (got 1)")
        if self.pressure_max_Pa <= self.pressure_min_Pa:
            return ("pressure_max_Pa", f"must be > pressure_min_Pa = {self.pressure_min_Pa:g} Pa "
                    f"(got {self.pressure_max_Pa:g})")
        return None
