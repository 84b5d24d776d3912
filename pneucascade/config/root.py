"""The root table of a config file: :class:`Config`, one field per table, and the C-prefix checks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pneucascade.schema import spec

from .controller import Codegen, Controller
from .simulation import Plant, Simulation
from .testbed import Air, Arm, Cylinder, Friction, Load, Sensors, Supply, Valve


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
