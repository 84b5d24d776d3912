"""The cascade controller in the loop: the generated C through ctypes, or its Python reference.

``generated-c``: the committed generated/NAME is used when its embedded numbers equal those of a
fresh design of the (scenario-overridden) config; otherwise (``high-gain-step``, or a
``--set controller.*``) the sources are rendered afresh into the one cache (:mod:`codegen.cache`).
Either way they are compiled by ``codegen.build.cached_shared_library`` in the config's precision
(or the one asked for) and driven through ``codegen.ctypes_binding.Controller``: one foreign call per
sample from the Python loop, or from the compiled loop of :mod:`cosim.cloop` (the default for
``generated-c``: ``NAME_step`` called from C on the same instance). ``python``:
``codegen.reference.ReferenceController`` (float64) with the same numbers.

The design always sees ``[plant]`` at its defaults: plant deviations never change the design.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path

import numpy as np

from pneucascade.codegen.render import Precision
from pneucascade.config import Config, Plant, config_hash, repo_root

from .plant import plant_model
from .scenarios import Scenario

REPO = repo_root()
_IGNORED = ("config_hash", "tool_version", "description")


def design_view(cfg: Config) -> Config:
    """``cfg`` as the controller design sees it: ``[plant]`` at its defaults."""
    return dataclasses.replace(cfg, plant=Plant())


@functools.lru_cache(maxsize=8)
def _design(cfg_hash: str, cfg: Config):
    from pneucascade.codegen.spec import controller_spec
    from pneucascade.synthesis.pipeline import synthesize

    plant = plant_model(cfg)
    syn = synthesize(cfg)
    return plant, syn, controller_spec(cfg, plant, syn)


def design(cfg: Config):
    """(PlantModel, Synthesis, ControllerSpec) of the design config (cached)."""
    cfg = design_view(cfg)
    return _design(config_hash(cfg), cfg)


def _same_numbers(a: dict, b: dict) -> bool:
    clean = (lambda d: json.dumps({k: v for k, v in d.items() if k not in _IGNORED}, sort_keys=True))
    return clean(a) == clean(b)


def generated_dir(cfg: Config) -> tuple[Path, dict, bool]:
    """(folder with the C sources, manifest-like dict, whether it is the committed generated/NAME)."""
    plant, syn, spec = design(cfg)
    committed = REPO / "generated" / spec.name
    man_path = committed / "manifest.json"
    if man_path.exists():
        man = json.loads(man_path.read_text())
        if man.get("precision") == spec.precision and _same_numbers(man.get("embedded", {}), spec.to_json()):
            return committed, man, True
    from pneucascade.codegen.cache import rendered_tree
    from pneucascade.codegen.generate import render_sources

    files = render_sources(spec, plant, str(getattr(syn.hinf, "method", "tustin")))
    out = rendered_tree(files, spec.name)
    return out, {"name": spec.name, "horizon": spec.horizon, "embedded": spec.to_json()}, False


def shared_library(gen_dir: Path, precision: Precision) -> Path:
    """The compiled controller of ``gen_dir``, in the one cache (keyed by its sources)."""
    from pneucascade.codegen.build import cached_shared_library

    return cached_shared_library(gen_dir, precision)


class CascadeInLoop:
    """Adapter from :class:`cosim.loop.LoopController` to the generated C or its reference.

    ``ref_ext`` is the reference in the load coordinate on the loop's time grid, extended by the
    preview horizon (held at its last value); ``ref[i]`` of sample k is the reference at
    ``t_k + (i + 1) Ts_outer``, i.e. ``ref_ext[k + (i + 1) m]`` with m the inner rate multiple.
    """

    name = "cascade"

    def __init__(self, backend, impl: str, ref_ext: np.ndarray, horizon: int, multiple: int) -> None:
        self.backend, self.impl = backend, impl
        self.ref_ext, self.h, self.m = ref_ext, horizon, multiple
        self.status_or = 0

    def c_target(self):
        """For the compiled loop (:mod:`cosim.cloop`): (the binding's ``CHandles``, the inner rate
        multiple, ``ref_ext`` as contiguous float64), or None for the Python reference."""
        if self.impl == "python":
            return None
        return self.backend.c_handles(), self.m, np.ascontiguousarray(self.ref_ext, dtype=np.float64)

    def reset(self, position: float) -> None:
        self.backend.init()
        self.backend.reset(position)
        self.status_or = 0

    def reset_only(self, position: float) -> None:
        """NAME_reset alone, as firmware calls it after a watchdog reset (payload kept)."""
        self.backend.reset(position)

    def set_payload(self, kg: float) -> None:
        """Tell the controller the payload [kg] at the tip (NAME_set_payload); it must accept it."""
        status = self.backend.set_payload(kg)
        if status != 0:
            raise ValueError(f"the controller refused the payload {kg!r} kg (status {status})")

    def step(self, k: int, position: float, p1: float, p2: float) -> tuple[float, float]:
        m = self.m
        window = self.ref_ext[k + m: k + m * (self.h + 1): m]
        out = self.backend.step(position, p1, p2, window)
        if self.impl == "python":
            self.status_or |= out.status
            return out.valve_voltage, out.dp_ref
        self.status_or |= out[3]
        return out[0], out[1]


def cascade_controller(cfg: Config, scenario: Scenario, n: int, impl: str,
                       precision: Precision | None = None) -> CascadeInLoop:
    """The cascade for ``scenario`` (``cfg`` already carries its design overrides).

    ``precision`` of the C build defaults to the config's ``codegen.precision``.
    """
    from .loop import angle_to_load

    plant, syn, spec = design(cfg)
    m = spec.inner_rate_multiple
    ts = spec.step_period_s
    t_ext = np.arange(n + m * (spec.horizon + 1)) * ts
    ref_ext = scenario.reference(t_ext) * angle_to_load(cfg)
    if impl == "python":
        from pneucascade.codegen.reference import ReferenceController

        backend = ReferenceController(spec, plant)
    else:
        from pneucascade.codegen.ctypes_binding import Controller

        gen_dir, manifest, _ = generated_dir(cfg)
        prec = precision or cfg.codegen.precision
        backend = Controller(shared_library(gen_dir, prec), manifest, prec)
    return CascadeInLoop(backend, impl, ref_ext, spec.horizon, m)
