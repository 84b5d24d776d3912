"""Config tables of the testbed hardware: ``[cylinder]``, ``[valve]``, ``[supply]``, ``[air]``,
``[arm]``, ``[load]``, ``[friction]`` and ``[sensors]``.

Each table is a frozen dataclass whose field metadata is its check (:mod:`pneucascade.schema`);
the plausibility ranges below catch unit mistakes. Conventions: pneucascade/config/__init__.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from pneucascade.schema import between, nonnegative, positive, spec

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
