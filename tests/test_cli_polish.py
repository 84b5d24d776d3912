"""Command-line polish from issue 11: --set errors name --set, a closed pipe exits quietly,
--plot needs .png and prints the path it wrote, robustness --jobs >= 1 with help texts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from conftest import CONFIGS, REPO, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"


def one_line(proc) -> str:
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


def test_set_errors_name_the_set_not_the_file() -> None:
    line = one_line(run_cli("model", RODLESS, "--set", "controller.gpc.lamda=1e-5"))
    assert line.startswith("pneucascade model: error: --set controller.gpc.lamda=1e-5: controller.gpc.lamda: unknown key")
    assert "paper_rodless.toml" not in line
    # a mistake in the file itself still names the file
    assert "--set" not in one_line(run_cli("model", REPO / "nope.toml"))
    # a cross-field check broken by a --set names both
    line = one_line(run_cli("model", RODLESS, "--set", "valve.max_voltage_V=0.0"))
    assert "paper_rodless.toml with --set valve.max_voltage_V=0.0: valve.neutral_voltage_V" in line
    # the last --set of a key is the one that counts, and is the one named
    line = one_line(run_cli("model", RODLESS, "--set", "controller.gpc.N2=5", "--set", "controller.gpc.N2=0"))
    assert "--set controller.gpc.N2=0:" in line


def test_closed_pipe_exits_quietly() -> None:
    """``pneucascade synth CFG | head -5``: the reader is gone before the output is flushed."""
    proc = subprocess.Popen([sys.executable, "-m", "pneucascade", "synth", str(RODLESS)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()   # no reader: every write to the pipe fails with EPIPE
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert err == "" and proc.returncode == 141, (proc.returncode, err[-1000:])


def test_plot_needs_png_suffix_and_prints_the_path(tmp_path: Path) -> None:
    line = one_line(run_cli("simulate", RODLESS, "--scenario", "pulse", "--plot", tmp_path / "afile"))
    assert "--plot" in line and ".png" in line
    assert list(tmp_path.iterdir()) == []
    target = tmp_path / "run.png"
    proc = run_cli("simulate", RODLESS, "--scenario", "pulse", "--plot", target)
    assert proc.returncode == 0, proc.stderr
    assert f"plot                  {target}" in proc.stdout and target.read_bytes()[:4] == b"\x89PNG"
    proc = run_cli("simulate", RODLESS, "--scenario", "pulse", "--plot", target, "--json")
    assert json.loads(proc.stdout)["plot"] == str(target)


def test_robustness_help_texts() -> None:
    text = " ".join(run_cli("robustness", "--help").stdout.split())
    assert "number of perturbed testbeds" in text and "seed of the perturbations" in text
    assert "worker processes, >= 1" in text
