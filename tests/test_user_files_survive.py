"""No command removes or changes a file that pneucascade did not write (issue 11, item 2).

Every sub-command runs as a user would, from a working folder full of the user's own files,
with each of its output options pointed at a folder that also holds a user's file. Afterwards
every one of those files must still be there, byte for byte, and the repository's generated/
must be unchanged. Commands that refuse (``generate`` into a folder of foreign files) must do
so with one line and exit 2; the others must succeed beside the user's files.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from conftest import CONFIGS, REPO, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"


def snapshot(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_no_command_removes_a_users_file(tmp_path: Path) -> None:
    work = tmp_path / "firmware"
    user_files = ["main.c", "notes.txt", "src/main.c", "src/board.h", "plots/keep.png", "report/style.css",
                  "rob/results.csv", "generated/paper_rodless_notes.txt", "site/index.html", "fmu/mine.fmu"]
    for i, name in enumerate(user_files):
        (work / name).parent.mkdir(parents=True, exist_ok=True)
        (work / name).write_bytes(f"the user's file {i}\n".encode())
    mine = snapshot(work)
    committed = snapshot(REPO / "generated")
    my_cfg = work / "axis.toml"   # a config outside the repository, in the user's folder
    my_cfg.write_text(RODLESS.read_text())

    ok = [("model", RODLESS), ("synth", RODLESS),
          ("simulate", RODLESS, "--scenario", "pulse", "--plot", "plots/pulse.png", "--json"),
          ("report", RODLESS, "--out", "report", "--robustness-samples", "2"),
          ("robustness", RODLESS, "--samples", "2", "--jobs", "1", "--out", "rob"),
          ("generate", my_cfg, "--out", "gen_new"),
          ("export-fmu", RODLESS, "--kind", "plant", "--out", "fmu/plant.fmu"),
          ("generate", my_cfg)]   # default: generated/paper_rodless beside the config, i.e. in work/
    refused = [("report", RODLESS, "--out", "site", "--robustness-samples", "0"),  # the user's own index.html
               ("generate", RODLESS, "--out", "src"), ("generate", RODLESS, "--out", "."),
               ("generate", RODLESS, "--out", "generated"), ("generate", RODLESS, "--out", "main.c"),
               ("export-fmu", RODLESS, "--kind", "plant", "--out", "fmu/mine.fmu"),   # not an FMU of ours
               ("experiment", RODLESS, "--kind", "valve", "--out", "notes.txt"),     # not a plan it wrote
               ("identify", RODLESS, "notes.txt", "--out", "axis.toml")]             # the user's own config
    for args in ok:
        proc = run_cli(*args, cwd=work)
        assert proc.returncode == 0, (args, proc.stderr[-2000:])
    for args in refused:
        proc = run_cli(*args, cwd=work)
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, (args, proc.stderr)
        assert "--out" in proc.stderr and "Traceback" not in proc.stderr

    after = snapshot(work)
    assert {k: after.get(k) for k in mine} == mine, "a user's file was removed or changed"
    assert snapshot(REPO / "generated") == committed, "a command changed the repository's generated/"
    # the commands did write what they should, beside the user's files
    for made in ("plots/pulse.png", "report/index.html", "rob/paper_rodless_robustness.json",
                 "gen_new/manifest.json", "generated/paper_rodless/manifest.json", "fmu/plant.fmu"):
        assert made in after, made
