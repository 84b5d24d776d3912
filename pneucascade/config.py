"""Testbed configuration: one TOML file describes one testbed and its controller.

Every section is a frozen dataclass below; the dataclasses are the schema. Every physical key is
in SI and names its unit in its name (``bore_m``, ``pressure_Pa``) or in its field ``spec``.
Loading rejects unknown, missing and mistyped keys and non-physical values with a
:class:`~pneucascade.errors.ConfigError` whose message is one line naming file, key and what is
allowed.

Conventions
-----------
* Pressures are absolute, in Pa.
* The cylinder position ``s`` [m] is zero at mid-stroke and positive towards chamber 2, so that
  chamber 1 grows: ``V1(s) = V1_0 + A1*s`` and ``V2(s) = V2_0 - A2*s`` with
  ``Vi_0 = dead_volume_i + Ai*stroke/2``.
* For a rotary arm the load coordinate is the arm angle ``theta = s / arm.pulley_radius_m``
  [rad]; for a linear axis it is ``s`` [m].
* Keys under ``[plant]`` change only the simulated plant, never the controller design.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from . import schema
from .errors import ConfigError
from .schema import at_least, between, nonnegative, positive, spec

G_ACCEL = 9.80665  # m/s^2, standard gravity

# Plausibility ranges that catch unit mistakes (a value in mm, bar, litres, degrees Celsius, ms).
# Pneumatic cylinders: ISO 15552 / ISO 6432 bores run from 8 to 320 mm (FESTO catalogue: 2.5 mm
# micro cylinders up); rodless strokes reach a few metres.
BORE_RANGE_M = (2.0e-3, 0.5)
STROKE_RANGE_M = (1.0e-3, 10.0)
# Each dead volume (end cap plus tubing) as a multiple of its chamber's swept volume A*stroke:
# the shipped testbeds are at 0.05 (1.2e-5 m^3 against 2.4e-4 m^3).
DEAD_VOLUME_RATIO = (1.0e-3, 10.0)
TEMPERATURE_RANGE_K = (200.0, 400.0)       # absolute: -73 to +127 degrees Celsius
ATMOSPHERIC_RANGE_PA = (5.0e4, 1.1e5)      # sea level is 101325 Pa; 5e4 Pa is about 5.5 km altitude
SUPPLY_MAX_PA = 2.0e6                      # absolute; industrial pneumatics run at most 16 bar gauge
# Sonic conductance of one metering edge: 1e-3 to 1e2 l/(s bar) (MPYE-5 sizes: about 0.5 to 10).
SONIC_CONDUCTANCE_RANGE = (1.0e-11, 1.0e-6)
MAX_SAMPLE_TIME_S = 0.1                    # the paper samples at 5 ms


@dataclass(frozen=True)
class Cylinder:
    """The pneumatic cylinder. Chamber 1 is the cap (full-bore) side."""

    type: Literal["rodless", "double_acting"]
    model: str = field(metadata=spec(doc="catalogue designation, informative"))
    bore_m: float = field(metadata=positive("m"))
    rod_diameter_m: float = field(metadata=nonnegative("m", doc="0 for a rodless cylinder"))
    stroke_m: float = field(metadata=positive("m"))
    dead_volume_1_m3: float = field(metadata=positive("m^3", doc="chamber 1 at its end of stroke, plus tubing"))
    dead_volume_2_m3: float = field(metadata=positive("m^3"))
    moving_mass_kg: float = field(metadata=positive("kg", doc="piston and rod, or carriage"))
    end_stop_stiffness_N_per_m: float = field(metadata=positive("N/m"))
    end_stop_damping_N_s_per_m: float = field(metadata=nonnegative("N s/m"))

    @property
    def area_1_m2(self) -> float:
        return math.pi * self.bore_m**2 / 4.0

    @property
    def area_2_m2(self) -> float:
        return math.pi * (self.bore_m**2 - self.rod_diameter_m**2) / 4.0

    def validate(self) -> tuple[str, str] | None:
        if self.type == "rodless" and self.rod_diameter_m != 0.0:
            return "rod_diameter_m", f"must be 0 for a rodless cylinder (got {self.rod_diameter_m:g})"
        if self.type == "double_acting" and self.rod_diameter_m <= 0.0:
            return "rod_diameter_m", f"must be > 0 m for a double-acting cylinder (got {self.rod_diameter_m:g})"
        if self.area_2_m2 <= 0.0:
            return ("rod_diameter_m", f"must be < bore_m = {self.bore_m:g} m so that the annulus "
                    f"area A2 > 0 (got {self.rod_diameter_m:g})")
        # plausibility: catches unit mistakes (a bore in mm, a stroke in mm, a volume in litres)
        for key, value, lo, hi in (("bore_m", self.bore_m, *BORE_RANGE_M), ("stroke_m", self.stroke_m, *STROKE_RANGE_M)):
            if not lo <= value <= hi:
                return key, f"must be in [{lo:g}, {hi:g}] m for a pneumatic cylinder (got {value:g}; a value in mm?)"
        for i, dead, area in ((1, self.dead_volume_1_m3, self.area_1_m2), (2, self.dead_volume_2_m3, self.area_2_m2)):
            swept = area * self.stroke_m
            lo, hi = DEAD_VOLUME_RATIO[0] * swept, DEAD_VOLUME_RATIO[1] * swept
            if not lo <= dead <= hi:
                return (f"dead_volume_{i}_m3", f"must be {DEAD_VOLUME_RATIO[0]:g} to {DEAD_VOLUME_RATIO[1]:g} times "
                        f"the swept volume A{i}*stroke_m = {swept:.4g} m^3, i.e. in [{lo:.4g}, {hi:.4g}] m^3 "
                        f"(got {dead:g})")
        return None


@dataclass(frozen=True)
class Valve:
    """A 5/3-way proportional flow valve (FESTO MPYE-5 family), per ISO 6358."""

    model: str = field(metadata=spec(doc="catalogue designation, informative"))
    sonic_conductance_m3_per_s_Pa: float = field(metadata=positive("m^3/(s Pa)", doc="C of one metering edge, fully open"))
    critical_pressure_ratio: float = field(metadata=between(0.0, 1.0, lo_open=True, hi_open=True))
    laminar_pressure_ratio: float = field(metadata=between(0.0, 1.0, lo_open=True, hi_open=True))
    leakage_conductance_m3_per_s_Pa: float = field(metadata=nonnegative("m^3/(s Pa)", doc="each edge, spool centred"))
    neutral_voltage_V: float = field(metadata=spec("V"))
    min_voltage_V: float = field(metadata=spec("V"))
    max_voltage_V: float = field(metadata=spec("V"))
    spool_model: Literal["first_order", "second_order"]
    spool_bandwidth_Hz: float = field(metadata=positive("Hz"))
    spool_damping_ratio: float = field(metadata=positive())
    fit_order: int = field(metadata=between(1, 9, doc="order of the phi, psi polynomials (paper: 5)"))
    fit_voltage_span_V: float = field(metadata=positive("V", doc="phi, psi are fitted for |u| <= this, u rel. neutral"))

    def validate(self) -> tuple[str, str] | None:
        if not self.min_voltage_V < self.neutral_voltage_V < self.max_voltage_V:
            return ("neutral_voltage_V", f"must lie strictly between min_voltage_V = {self.min_voltage_V:g} V "
                    f"and max_voltage_V = {self.max_voltage_V:g} V (got {self.neutral_voltage_V:g})")
        span = min(self.max_voltage_V - self.neutral_voltage_V, self.neutral_voltage_V - self.min_voltage_V)
        if self.fit_voltage_span_V > span:
            return ("fit_voltage_span_V", f"must be <= {span:g} V, the smaller side of the voltage range "
                    f"about neutral_voltage_V (got {self.fit_voltage_span_V:g})")
        if self.laminar_pressure_ratio <= self.critical_pressure_ratio:
            return ("laminar_pressure_ratio", f"must be > critical_pressure_ratio = "
                    f"{self.critical_pressure_ratio:g} (got {self.laminar_pressure_ratio:g})")
        lo, hi = SONIC_CONDUCTANCE_RANGE
        if not lo <= self.sonic_conductance_m3_per_s_Pa <= hi:
            return ("sonic_conductance_m3_per_s_Pa", f"must be in [{lo:g}, {hi:g}] m^3/(s Pa) "
                    f"(got {self.sonic_conductance_m3_per_s_Pa:g}; 1 l/(s bar) = 1e-08 m^3/(s Pa))")
        return None


@dataclass(frozen=True)
class Supply:
    pressure_Pa: float = field(metadata=positive("Pa", doc="absolute supply pressure"))
    atmospheric_Pa: float = field(metadata=positive("Pa"))

    def validate(self) -> tuple[str, str] | None:
        if self.pressure_Pa <= self.atmospheric_Pa:
            return ("pressure_Pa", f"must be above atmospheric_Pa = {self.atmospheric_Pa:g} Pa "
                    f"(absolute pressure; got {self.pressure_Pa:g})")
        lo, hi = ATMOSPHERIC_RANGE_PA
        if not lo <= self.atmospheric_Pa <= hi:
            return "atmospheric_Pa", f"must be in [{lo:g}, {hi:g}] Pa (got {self.atmospheric_Pa:g}; a value in bar?)"
        if self.pressure_Pa > SUPPLY_MAX_PA:
            return "pressure_Pa", f"must be <= {SUPPLY_MAX_PA:g} Pa absolute (got {self.pressure_Pa:g}; a value in mbar?)"
        return None


@dataclass(frozen=True)
class Air:
    temperature_K: float = field(metadata=positive("K"))
    gas_constant_J_per_kg_K: float = field(metadata=positive("J/(kg K)"))
    polytropic_index: float = field(metadata=between(1.0, 1.4, doc="1 isothermal .. 1.4 adiabatic"))
    reference_density_kg_per_m3: float = field(metadata=positive("kg/m^3", doc="ANR density of ISO 8778"))
    reference_temperature_K: float = field(metadata=positive("K"))

    def validate(self) -> tuple[str, str] | None:
        lo, hi = TEMPERATURE_RANGE_K
        for key, value in (("temperature_K", self.temperature_K), ("reference_temperature_K", self.reference_temperature_K)):
            if not lo <= value <= hi:
                return key, f"must be in [{lo:g}, {hi:g}] K, absolute (got {value:g}; 20 degrees Celsius is 293.15 K)"
        return None


@dataclass(frozen=True)
class Arm:
    """The load. A rotary arm is driven through a pulley of radius r: theta = s / r."""

    type: Literal["rotary", "linear"]
    pulley_radius_m: float = field(metadata=positive("m"))
    inertia_kg_m2: float = field(metadata=nonnegative("kg m^2", doc="arm about its pivot"))
    mass_kg: float = field(metadata=nonnegative("kg"))
    com_distance_m: float = field(metadata=nonnegative("m", doc="pivot to arm centre of mass"))
    tip_distance_m: float = field(metadata=positive("m", doc="pivot to the tool point"))
    plane_inclination_rad: float = field(metadata=between(0.0, math.pi / 2, "rad", doc="0: horizontal plane, pi/2: vertical"))
    zero_angle_from_down_rad: float = field(metadata=between(-math.pi, math.pi, "rad", doc="arm at theta=0, from hanging down"))


@dataclass(frozen=True)
class Load:
    tip_mass_kg: float = field(metadata=nonnegative("kg", doc="mass at the arm tip known to the controller design"))
    max_payload_kg: float = field(default=5.0, metadata=between(
        0.0, 1000.0, "kg", doc="largest payload NAME_set_payload accepts, on top of tip_mass_kg"))


@dataclass(frozen=True)
class Friction:
    """Cylinder friction (simulation only; the design model neglects it, as the paper does)."""

    static_N: float = field(metadata=nonnegative("N"))
    coulomb_N: float = field(metadata=nonnegative("N"))
    viscous_N_s_per_m: float = field(metadata=nonnegative("N s/m"))
    stribeck_velocity_m_per_s: float = field(metadata=positive("m/s"))
    smoothing_velocity_m_per_s: float = field(metadata=positive("m/s", doc="tanh scale replacing sign(v)"))

    def validate(self) -> tuple[str, str] | None:
        if self.static_N < self.coulomb_N:
            return "static_N", f"must be >= coulomb_N = {self.coulomb_N:g} N (got {self.static_N:g})"
        return None


@dataclass(frozen=True)
class Sensors:
    encoder_resolution: float = field(metadata=positive(doc="rad per count for an arm, m for a linear axis"))
    pressure_noise_std_Pa: float = field(metadata=nonnegative("Pa"))
    pressure_offset_Pa: float = field(metadata=spec("Pa"))
    dac_bits: int = field(metadata=between(4, 24))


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
    preview_smoothing_s: float = field(default=0.0, metadata=between(
        0.0, 1.0, "s", doc="sigma of the centred Gaussian that smooths the previewed reference; 0: none"))
    observer_poles: tuple[float, ...] = field(default=(), metadata=spec(
        doc="z-plane poles in [0, 1) of the observer polynomial T(z^-1) at sample_time_s; empty: T = 1"))

    def validate(self) -> tuple[str, str] | None:
        if self.reference_alpha > 0.0 and self.N1 != 1:
            return "reference_alpha", f"needs N1 = 1 (got N1 = {self.N1})"
        if any(not (0.0 <= p < 1.0) for p in self.observer_poles):
            return "observer_poles", f"each pole must be in [0, 1) (got {list(self.observer_poles)})"
        if len(self.observer_poles) > 4:
            return "observer_poles", f"at most 4 poles (got {len(self.observer_poles)})"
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

    def validate(self) -> tuple[str, str] | None:
        if self.pressure_max_Pa <= self.pressure_min_Pa:
            return ("pressure_max_Pa", f"must be > pressure_min_Pa = {self.pressure_min_Pa:g} Pa "
                    f"(got {self.pressure_max_Pa:g})")
        return None


@dataclass(frozen=True)
class Plant:
    """Deviations of the simulated plant from the design (robustness tests); design ignores them."""

    added_tip_mass_kg: float = field(default=0.0, metadata=nonnegative("kg"))
    supply_pressure_offset_Pa: float = field(default=0.0, metadata=spec("Pa"))
    friction_scale: float = field(default=1.0, metadata=nonnegative())
    valve_flow_scale: float = field(default=1.0, metadata=positive())
    dead_volume_scale: float = field(default=1.0, metadata=positive())
    pressure_noise_scale: float = field(default=1.0, metadata=nonnegative())
    # --- issue 13 (identification) keys: begin ---
    blocked_position_m: float | None = field(default=None, metadata=spec(
        "m", doc="piston clamped at this s (from mid-stroke) in simulate --open-loop: the valve experiment"))
    # --- issue 13 (identification) keys: end ---


@dataclass(frozen=True)
class SlidingMode:
    """Sliding-mode position baseline (cosim only), in the cylinder coordinate s [m].

    Surface ``sigma = e'' + 2 lam e' + lam^2 e`` (``integral = false``) or
    ``sigma = e'' + 3 lam e' + 3 lam^2 e + lam^3 int(e)`` (``integral = true``), e = s - s_ref;
    the law imposes ``sigma' = -k sat(sigma / phi)`` through the model's linearizing law.
    """

    bandwidth_rad_per_s: float = field(default=30.0, metadata=positive("rad/s", doc="lam, the surface's pole"))
    switching_gain_m_per_s3: float = field(default=5.0, metadata=nonnegative("m/s^3", doc="k"))
    boundary_layer_m_per_s2: float = field(default=1.0, metadata=positive("m/s^2", doc="phi"))
    integral: bool = False


@dataclass(frozen=True)
class Pid:
    """PID position baseline (cosim only): volts rel. neutral from the load-coordinate error."""

    kp_V_per_rad: float = field(default=20.0, metadata=nonnegative("V/rad"))
    ki_V_per_rad_s: float = field(default=0.0, metadata=nonnegative("V/(rad s)"))
    kd_V_s_per_rad: float = field(default=0.5, metadata=nonnegative("V s/rad"))
    derivative_cutoff_Hz: float = field(default=30.0, metadata=positive("Hz"))


@dataclass(frozen=True)
class Simulation:
    """Co-simulation settings and the baselines' gains; never part of the controller design."""

    plant_substeps: int = field(default=20, metadata=between(1, 1000, doc="fixed-step RK4 steps per outer controller sample (sample_time_s)"))
    seed: int = field(default=0, metadata=at_least(0, doc="seed of the sensor-noise generator"))
    sliding_mode: SlidingMode = field(default_factory=SlidingMode)
    pid: Pid = field(default_factory=Pid)


# Names the C prefix must not take: C99 keywords, and prefixes whose NAME_t is a standard typedef.
_C_RESERVED = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int "
    "long register restrict return short signed sizeof static struct switch typedef union unsigned void "
    "volatile while bool true false".split())
_C_TYPEDEFS = frozenset(
    [f"{u}int{n}_t" for u in ("", "u") for n in (8, 16, 32, 64)]
    + [f"{u}int_{k}{n}_t" for u in ("", "u") for k in ("least", "fast") for n in (8, 16, 32, 64)]
    + ["intptr_t", "uintptr_t", "intmax_t", "uintmax_t", "size_t", "ssize_t", "ptrdiff_t", "wchar_t",
       "wint_t", "max_align_t", "time_t", "clock_t", "off_t", "va_list_t", "casadi_real_t", "casadi_int_t"])


@dataclass(frozen=True)
class Config:
    name: str = field(metadata=spec(doc="C prefix of the generated code"))
    description: str
    cylinder: Cylinder
    valve: Valve
    supply: Supply
    air: Air
    arm: Arm
    load: Load
    friction: Friction
    sensors: Sensors
    controller: Controller
    codegen: Codegen
    plant: Plant = field(default_factory=Plant)
    simulation: Simulation = field(default_factory=Simulation)

    def validate(self) -> tuple[str, str] | None:
        if not self.name.isidentifier() or not self.name.isascii() or self.name != self.name.lower():
            return "name", f"must be a lower-case C identifier such as paper_rodless (got {self.name!r})"
        if self.name in _C_RESERVED or self.name.startswith("_") or f"{self.name}_t" in _C_TYPEDEFS:
            return ("name", f"must not be a C keyword, start with '_' or make NAME_t a standard C type "
                    f"(got {self.name!r}; try e.g. {self.name.strip('_') or 'axis'}_ctl)")
        # --- issue 13 (identification) check: begin ---
        blocked = self.plant.blocked_position_m
        if blocked is not None and not (math.isfinite(blocked) and abs(blocked) < 0.5 * self.cylinder.stroke_m):
            return ("plant.blocked_position_m", f"must be inside the stroke, |s| < {0.5 * self.cylinder.stroke_m:g} m "
                    f"from mid-stroke (got {blocked:g})")
        # --- issue 13 (identification) check: end ---
        if self.supply.pressure_Pa + self.plant.supply_pressure_offset_Pa <= self.supply.atmospheric_Pa:
            return ("plant.supply_pressure_offset_Pa", "must keep the simulated supply above atmospheric "
                    f"({self.supply.atmospheric_Pa:g} Pa)")
        return None

    @property
    def uname(self) -> str:
        """The prefix in upper case, for C macros."""
        return self.name.upper()


# ----------------------------------------------------------------------------------------------
# Loading


def _parse_override(text: str) -> tuple[list[str], Any]:
    if "=" not in text:
        raise ConfigError("--set", text, "must be dotted.key=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    path = key.split(".")
    if not key or any(not p for p in path):
        raise ConfigError("--set", key or text, "must be dotted.key=value")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word is a string: --set cylinder.type=rodless
    return path, value


def apply_overrides(table: dict, overrides: list[str], source: str) -> dict:
    """Return a copy of the raw TOML ``table`` with ``dotted.key=value`` overrides applied."""
    table = copy.deepcopy(table)
    for text in overrides:
        path, value = _parse_override(text)
        node = table
        for i, part in enumerate(path[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise ConfigError(f"--set {text}", ".".join(path[: i + 1]), "is not a table; cannot set a key below it")
            node = child
        node[path[-1]] = value
    return table


def load_config(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Config:
    """Read, override and validate a config file.

    Raises
    ------
    ConfigError
        With a one-line message naming the file, the key and what is allowed.
    """
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(source, "(file)", "no such config file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(source, "(file)", f"cannot be read ({err.__class__.__name__})") from None
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(source, "(syntax)", f"not valid TOML: {err}") from None
    table = apply_overrides(table, list(overrides), source)
    try:
        return schema.build(Config, table, source)
    except ConfigError as err:
        raise _blame_override(err, list(overrides)) from None


def _blame_override(err: ConfigError, overrides: list[str]) -> ConfigError:
    """``err`` with its source changed to the ``--set`` that caused it.

    An error at the key an override set (or below it) names ``--set KEY=VALUE``; an error at a
    sibling key of an override (a cross-field check such as min < neutral < max) names the file
    "with --set KEY=VALUE". Other errors keep the file as their source. The last override of a
    key wins, as when applying them.
    """
    for text in reversed(overrides):
        key = ".".join(_parse_override(text)[0])
        if err.key == key or err.key.startswith((key + ".", key + "[")):
            return ConfigError(f"--set {text}", err.key, err.message)
    for text in reversed(overrides):
        path = _parse_override(text)[0]
        if err.key.rsplit(".", 1)[0] == ".".join(path[:-1]) and len(path) > 1:
            return ConfigError(f"{err.source} with --set {text}", err.key, err.message)
    return err


def config_to_dict(cfg: Config) -> dict:
    """The resolved config as plain data, keyed by TOML names."""
    return schema.to_plain(cfg)


def config_hash(cfg: Config) -> str:
    """SHA-256 of the canonical JSON of the resolved config (stamped into generated code)."""
    d = config_to_dict(cfg)
    # --- issue 13 (identification): begin. An unset optional [plant] key (None) is not hashed, so
    # adding one (plant.blocked_position_m) leaves every existing config's hash as it was.
    d["plant"] = {k: v for k, v in d["plant"].items() if v is not None}
    # --- issue 13 (identification): end
    blob = json.dumps(d, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def design_config(cfg: Config) -> dict:
    """The part of the resolved config the controller design depends on (all but [plant], [simulation])."""
    d = config_to_dict(cfg)
    d.pop("plant", None)
    d.pop("simulation", None)
    return d


SHIPPED_CONFIGS = ("paper_rodless", "paper_double_acting", "paper_published")


def repo_root() -> Path:
    """The repository checkout: next to the package in an editable install, else the cwd."""
    here = Path(__file__).resolve().parent.parent
    return here if (here / "configs").is_dir() else Path.cwd()


def configs_dir() -> Path:
    """The folder of shipped configs (the repository's configs/)."""
    return repo_root() / "configs"
