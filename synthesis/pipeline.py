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
    payload_masses_kg: tuple[float, ...] = ()     # M at the cylinder of each feedback design (+ robust_payload_kg)
    gpc_rest: tuple[GpcDesign, ...] = ()          # the rest gains (rest_observer_poles), one per payload; () off

    def to_json(self) -> dict:
        return {"hinf": self.hinf.to_json(), "cascade": self.cascade.to_json(), "gpc": self.gpc.to_json(),
                "payload_grid_kg": list(self.payload_grid_kg), "payload_masses_kg": list(self.payload_masses_kg)}

    def summary(self) -> str:
        return "\n\n".join(part.summary() for part in (self.hinf, self.cascade, self.gpc))


def synthesize(cfg: Config) -> Synthesis:
    """Design the inner loop, build the cascade position model from it, then design the GPC.

    The GPC for a told payload m [kg] is designed on the position model with
    ``m + controller.gpc.robust_payload_kg`` at the tip: a design for a heavier load than told
    stays damped when the load is lighter (docs/design-notes.md, section 9). With
    ``preview_design = "matched"`` the preview weights are then chosen again for the told load
    (synthesis/preview.py): robust feedback, preview for the load actually moved."""
    from . import cascade, gpc, hinf

    inner = hinf.design_inner(cfg.controller.hinf, cfg.controller.inner_sample_time_s)
    margin = cfg.controller.gpc.robust_payload_kg
    grid = payload_grid(cfg)
    models = [cascade.position_model(cfg, inner, m + margin) for m in grid]
    designs = tuple(_design_for_payload(cfg, inner, mm, m) for mm, m in zip(models, grid))
    model, outer = models[0], designs[0]
    rest = cfg.controller.gpc.rest_observer_poles
    # the rest gains: the same GPC on the same models with the observer polynomial of rest_observer_poles
    # (the C runs them under a constant preview with the encoder quiet, docs/firmware.md "The rest gains")
    rests = tuple(gpc.design_gpc(mm, cfg.controller.gpc, observer_poles=rest) for mm in models) if rest else ()
    return Synthesis(hinf=inner, cascade=model, gpc=outer, payload_grid_kg=grid, gpc_payload=designs,
                     payload_masses_kg=tuple(float(mm.M) for mm in models), gpc_rest=rests)


def _design_for_payload(cfg: Config, inner: HinfDesign, model: CascadeModel, payload_kg: float) -> GpcDesign:
    """The GPC for a told ``payload_kg``, designed on ``model`` (the payload plus the robustness
    margin). With ``preview_design = "matched"`` its preview weights are chosen again on the model
    of ``payload_kg + preview_payload_kg``, with the config's viscous friction, the feedback kept
    (synthesis/preview.py)."""
    from . import cascade, gpc, preview

    spec = cfg.controller.gpc
    design = gpc.design_gpc(model, spec)
    if spec.preview_design == "matched":
        told_model = cascade.position_model(cfg, inner, payload_kg + spec.preview_payload_kg,
                                            cfg.friction.viscous_N_s_per_m)
        design = preview.matched_preview(design, gpc.design_gpc(told_model, spec), spec.preview_smoothing_s,
                                         spec.preview_chirp_weight)
    return design


def payload_grid(cfg: Config) -> tuple[float, ...]:
    """The payloads [kg] at which the GPC is designed: ``controller.gpc.payload_points`` points
    evenly spaced over [0, load.max_payload_kg] (the C interpolates the gains between them)."""
    n = cfg.controller.gpc.payload_points
    top = cfg.load.max_payload_kg
    if n == 1 or top == 0.0:
        return (0.0,)
    return tuple(top * i / (n - 1) for i in range(n))
