"""The docs cite only files that exist in the project (issue 11, item 16).

Every path in README.md and docs/*.md that starts with one of the project's folders (model/,
synthesis/, codegen/, cosim/, pneucascade/, tests/, benchmarks/, docs/, configs/, generated/)
must exist, relative to the repository or to docs/; placeholders (NAME, <name>, globs) are
skipped. Nothing may point outside the project (../ or the engineering notes of the machines
this was developed on)."""

from __future__ import annotations

import re

from conftest import REPO

TOP = ("model", "synthesis", "codegen", "cosim", "pneucascade", "tests", "benchmarks", "docs", "configs", "generated")
PATH = re.compile(r"(?<![\w./-])((?:\.\./)*(?:%s)/[\w./<>*-]*[\w/*>])" % "|".join(TOP))


def _docs():
    return [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


def test_cited_project_files_exist():
    missing = []
    for doc in _docs():
        for m in PATH.finditer(doc.read_text(encoding="utf-8")):
            ref = m.group(1).rstrip(".")
            if "NAME" in ref or "<" in ref or "*" in ref or ref.startswith("../"):
                continue
            if not ((REPO / ref).exists() or (doc.parent / ref).exists()):
                missing.append(f"{doc.relative_to(REPO)}: {ref}")
    assert not missing, missing


def test_nothing_outside_the_project_is_cited():
    bad = []
    for doc in _docs():
        text = doc.read_text(encoding="utf-8")
        for pat in (r"\.\./shared", r"shared/(NOTES|STYLE)", r"\bNOTES(\.md)?\b", r"STYLE\.md"):
            bad += [f"{doc.relative_to(REPO)}: {m.group(0)}" for m in re.finditer(pat, text)]
    assert not bad, bad
