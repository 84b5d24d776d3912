"""The Cortex-M4F sizes quoted in README.md, docs/firmware.md and docs/benchmarks.md are the ones
in the committed manifests (issue 11, item 11): one measurement, made by `pneucascade generate`
with the flags its `tool` field states, and the docs quote it. When this fails after a change to
the generated C, copy the manifest's `sizes.cortex_m4_float` into the rows named below."""

from __future__ import annotations

import json
import re

import pytest

from pneucascade.codegen import build

from conftest import REPO

CONFIGS = ("paper_rodless", "paper_double_acting")


def manifest_sizes(name: str) -> dict:
    return json.loads((REPO / "generated" / name / "manifest.json").read_text())["sizes"]["cortex_m4_float"]


def test_manifest_states_the_flags_of_its_measurement():
    for name in CONFIGS:
        tool = manifest_sizes(name)["tool"]
        assert tool == build.m4_size_method(name)
        for flag in (*build.STRICT_FLAGS, *build.M4_SIZE_FLAGS):
            assert f" {flag} " in f" {tool} ", flag


@pytest.mark.parametrize(("doc", "pattern"), [
    ("README.md", r"^\| {name} \| (\d+) B \| (\d+) B \| (\d+) B \|"),
    ("docs/firmware.md", r"^\| {name} \| (\d+) \| (\d+) \|"),
])
def test_per_config_tables_quote_the_manifest(doc, pattern):
    text = (REPO / doc).read_text()
    for name in CONFIGS:
        m = re.search(pattern.format(name=name), text, flags=re.MULTILINE)
        assert m, f"{doc}: no size row for {name}"
        s = manifest_sizes(name)
        want = [s["text"], s["data"], s["bss"]] if len(m.groups()) == 3 else [s["text"], s["static_ram"]]
        assert [int(g) for g in m.groups()] == want, f"{doc}: {name} row {m.group(0)!r}, manifest {want}"


def test_summary_rows_quote_the_manifest():
    r, d = manifest_sizes("paper_rodless"), manifest_sizes("paper_double_acting")
    readme = (REPO / "README.md").read_text()
    assert f"| {r['text']} B / {r['static_ram']} B | {d['text']} B / {d['static_ram']} B |" in readme
    bench = (REPO / "docs" / "benchmarks.md").read_text()
    assert (f"| {r['text']} / {r['data']} / {r['bss']} | {d['text']} / {d['data']} / {d['bss']} |") in bench
