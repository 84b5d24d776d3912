"""The synthesis stage in one place: inner H-infinity loop -> cascade position model -> GPC.

Each step is a function of plain data and returns a frozen dataclass; this module only names
the order. ``synthesize(cfg)`` is what ``pneucascade synth`` and ``pneucascade generate`` call.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..config import Config


@dataclass(frozen=True)
class Synthesis:
    """Everything synthesis hands to codegen and cosim."""

    hinf: Any      # synthesis.hinf.HinfDesign
    cascade: Any   # synthesis.cascade.CascadeModel
    gpc: Any       # synthesis.gpc.GpcDesign

    def to_json(self) -> dict:
        return {"hinf": self.hinf.to_json(), "cascade": self.cascade.to_json(), "gpc": self.gpc.to_json()}

    def summary(self) -> str:
        return "\n\n".join(part.summary() for part in (self.hinf, self.cascade, self.gpc))


def synthesize(cfg: Config) -> Synthesis:
    """Design the inner loop, build the cascade position model from it, then design the GPC."""
    from . import cascade, gpc, hinf

    inner = hinf.design_inner(cfg.controller.hinf, cfg.controller.inner_sample_time_s)
    model = cascade.position_model(cfg, inner)
    outer = gpc.design_gpc(model, cfg.controller.gpc)
    return Synthesis(hinf=inner, cascade=model, gpc=outer)
