"""One call that readies a generated controller for tests and benchmarks (not part of the
shipped package): config -> real model and synthesis -> generated folder -> spec (the numbers it
embeds)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pneucascade.codegen.generate import generate
from pneucascade.codegen.spec import ControllerSpec, controller_spec
from pneucascade.config import Config, load_config


@dataclass(frozen=True)
class Prepared:
    """A generated controller and everything it was generated from."""

    cfg: Config
    plant: Any       # model.PlantModel
    synthesis: Any   # synthesis.pipeline.Synthesis
    spec: ControllerSpec
    gen_dir: Path


def prepare(config: str | Path, out_dir: Path, overrides: tuple[str, ...] = ()) -> Prepared:
    """Generate ``config`` (with ``--set``-style ``overrides``) into ``out_dir/NAME``."""
    from pneucascade.model import build_plant
    from pneucascade.synthesis.pipeline import synthesize

    cfg = load_config(config, list(overrides))
    plant = build_plant(cfg)
    syn = synthesize(cfg)
    gen_dir = Path(out_dir) / cfg.name
    generate(cfg, gen_dir, plant=plant, synthesis=syn)
    return Prepared(cfg=cfg, plant=plant, synthesis=syn, spec=controller_spec(cfg, plant, syn), gen_dir=gen_dir)
