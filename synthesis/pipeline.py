"""The synthesis stage in one place: inner H-infinity loop -> cascade position model -> GPC.

Each step is a function of plain data and returns a frozen dataclass; this module only names
the order. ``synthesize(cfg)`` is what ``pneucascade synth`` and ``pneucascade generate`` call.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from pneucascade.config import Config

if TYPE_CHECKING:   # the stage modules import cvxpy and CasADi; the types need no import at run time
    from .cascade import CascadeModel
    from .gpc import GpcDesign
    from .hinf import HinfDesign


@dataclass(frozen=True)
class Synthesis:
    """Everything synthesis hands to codegen and cosim."""

    hinf: HinfDesign
    cascade: CascadeModel
    gpc: GpcDesign                                # payload 0
    payload_grid_kg: tuple[float, ...] = (0.0,)   # kg at the tip, on top of load.tip_mass_kg
    gpc_payload: tuple[GpcDesign, ...] = ()       # one per payload_grid_kg entry
    payload_masses_kg: tuple[float, ...] = ()     # M at the cylinder per payload_grid_kg entry

    def to_json(self) -> dict:
        return {"hinf": self.hinf.to_json(), "cascade": self.cascade.to_json(), "gpc": self.gpc.to_json(),
                "payload_grid_kg": list(self.payload_grid_kg), "payload_masses_kg": list(self.payload_masses_kg)}

    def summary(self) -> str:
        return "\n\n".join(part.summary() for part in (self.hinf, self.cascade, self.gpc))


def synthesize(cfg: Config) -> Synthesis:
    """Design the inner loop, build the cascade position model from it, then design the GPC.

    The GPC for a told payload m [kg] is designed on the position model with
    ``m + controller.gpc.robust_payload_kg`` at the tip: a design for a heavier load than told
    stays damped when the load is lighter (docs/design-notes.md, section 9)."""
    from . import cascade, gpc, hinf

    inner = hinf.design_inner(cfg.controller.hinf, cfg.controller.inner_sample_time_s)
    margin = cfg.controller.gpc.robust_payload_kg
    model = cascade.position_model(cfg, inner, margin)
    outer = gpc.design_gpc(model, cfg.controller.gpc)
    grid = payload_grid(cfg)
    models = [model] + [cascade.position_model(cfg, inner, m + margin) for m in grid[1:]]
    designs = (outer,) + tuple(gpc.design_gpc(mm, cfg.controller.gpc) for mm in models[1:])
    return Synthesis(hinf=inner, cascade=model, gpc=outer, payload_grid_kg=grid, gpc_payload=designs,
                     payload_masses_kg=tuple(float(mm.M) for mm in models))


def payload_grid(cfg: Config) -> tuple[float, ...]:
    """The payloads [kg] at which the GPC is designed: ``controller.gpc.payload_points`` points
    evenly spaced over [0, load.max_payload_kg] (the C interpolates the gains between them)."""
    n = cfg.controller.gpc.payload_points
    top = cfg.load.max_payload_kg
    if n == 1 or top == 0.0:
        return (0.0,)
    return tuple(top * i / (n - 1) for i in range(n))
