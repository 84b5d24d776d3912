"""The LMI region examples of docs/lmi-regions.md are valid config and describe the pole sets the
text says (issue 11, item 12): each TOML block goes through the config loader and
synthesis.regions, and every point listed as inside or outside is checked with the region's own
characteristic function f_D(z) < 0."""

from __future__ import annotations

import re

import pytest

from pneucascade.config import load_config
from pneucascade.synthesis.regions import from_spec

from conftest import CONFIGS, REPO

DOC = REPO / "docs" / "lmi-regions.md"
BLOCKS = re.findall(r"```toml\n(region = .*?)\n# inside: (.*?)\n# outside: (.*?)\n```", DOC.read_text())


def _points(text: str) -> list[complex]:
    return [complex(p.strip()) for p in text.split(",")]


def test_every_kind_has_an_example():
    kinds = {k for region, _, _ in BLOCKS for k in re.findall(r'kind = "(\w+)"', region)}
    assert kinds == {"disk", "halfplane", "sector", "vstrip", "hstrip"}
    assert any(region.count("kind") >= 3 for region, _, _ in BLOCKS)  # an intersection of several


@pytest.mark.parametrize(("region", "inside", "outside"), BLOCKS, ids=[b[0][10:40] for b in BLOCKS])
def test_example_points(region, inside, outside):
    value = region.split("=", 1)[1].strip()
    cfg = load_config(CONFIGS / "paper_rodless.toml", [f"controller.hinf.region={value}"])
    lmi = from_spec(cfg.controller.hinf.region)
    for z in _points(inside):
        assert lmi.contains(z), (region, z)
    for z in _points(outside):
        assert not lmi.contains(z), (region, z)
