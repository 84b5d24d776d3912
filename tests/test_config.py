"""Config loading: every class of bad config gives one line naming file and key, and exit code 2.

The CLI is run as a user would (subprocess). ``pneucascade model`` is the lightest command that
loads a config; every command shares the same loader.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pneucascade.config import Config, config_hash, load_config
from pneucascade.errors import ConfigError

from conftest import CONFIGS, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"
DOUBLE = CONFIGS / "paper_double_acting.toml"


def _variant(tmp_path: Path, old: str, new: str, base: Path = RODLESS) -> Path:
    """Write a copy of ``base`` with the single line matching ``old`` (a regex) replaced."""
    text = base.read_text()
    changed, n = re.subn(old, new, text, count=1, flags=re.MULTILINE)
    assert n == 1, f"pattern {old!r} not found in {base.name}"
    path = tmp_path / "variant.toml"
    path.write_text(changed)
    return path


def _assert_one_line_error(proc, *fragments: str) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for frag in fragments:
        assert frag in lines[0], (frag, lines[0])
    return lines[0]


@pytest.mark.parametrize("path", [RODLESS, DOUBLE], ids=lambda p: p.stem)
def test_shipped_configs_load(path: Path) -> None:
    cfg = load_config(path)
    assert isinstance(cfg, Config)
    assert cfg.name == path.stem
    assert cfg.cylinder.area_1_m2 > 0 and cfg.cylinder.area_2_m2 > 0


def test_rodless_is_symmetric_and_double_acting_is_not() -> None:
    rodless, double = load_config(RODLESS), load_config(DOUBLE)
    assert rodless.cylinder.area_1_m2 == rodless.cylinder.area_2_m2
    # 32 mm bore, 12 mm rod: A1 = pi/4 0.032^2, A2 = pi/4 (0.032^2 - 0.012^2)  (ISO 15552 sizes)
    assert double.cylinder.area_1_m2 == pytest.approx(8.0425e-4, rel=1e-4)
    assert double.cylinder.area_2_m2 == pytest.approx(6.9115e-4, rel=1e-4)


def test_overrides_are_applied_and_change_the_hash() -> None:
    base = load_config(RODLESS)
    tuned = load_config(RODLESS, ["controller.gpc.lambda=1e-5", "arm.type=rotary"])
    assert tuned.controller.gpc.lambda_ == 1e-5
    assert config_hash(base) != config_hash(tuned)
    assert config_hash(base) == config_hash(load_config(RODLESS))


@pytest.mark.parametrize(
    ("old", "new", "key", "allowed"),
    [
        # unknown, missing, wrong type
        (r"^bore_m = .*$", "bore_m = 0.032\nbore_mm = 32", "cylinder.bore_mm", "unknown key"),
        (r"^stroke_m = .*$", "", "cylinder.stroke_m", "missing key"),
        (r"^bore_m = .*$", 'bore_m = "32 mm"', "cylinder.bore_m", "must be a number"),
        (r"^dac_bits = .*$", "dac_bits = 12.5", "sensors.dac_bits", "must be an integer"),
        (r'^spool_model = .*$', 'spool_model = "third_order"', "valve.spool_model", "one of"),
        # non-physical values
        (r"^bore_m = .*$", "bore_m = 0.0", "cylinder.bore_m", "must be > 0 m"),
        (r"^pressure_Pa = .*$", "pressure_Pa = 0.9e5", "supply.pressure_Pa", "above atmospheric"),
        (r"^dead_volume_2_m3 = .*$", "dead_volume_2_m3 = -1e-6", "cylinder.dead_volume_2_m3", "must be > 0 m^3"),
        (r"^temperature_K = .*$", "temperature_K = 0.0", "air.temperature_K", "must be > 0 K"),
    ],
    ids=["unknown", "missing", "type-str", "type-int", "literal", "area", "supply", "dead-volume", "temperature"],
)
def test_bad_config_file_gives_one_line_and_exit_2(tmp_path, old, new, key, allowed) -> None:
    path = _variant(tmp_path, old, new)
    proc = run_cli("model", path)
    _assert_one_line_error(proc, str(path), key, allowed)


def test_rod_wider_than_bore_is_a_non_positive_area(tmp_path) -> None:
    path = _variant(tmp_path, r"^rod_diameter_m = .*$", "rod_diameter_m = 0.032", base=DOUBLE)
    proc = run_cli("model", path)
    _assert_one_line_error(proc, "cylinder.rod_diameter_m", "A2 > 0")


def test_syntax_error_and_missing_file(tmp_path) -> None:
    path = _variant(tmp_path, r"^\[supply\]$", "[supply")
    _assert_one_line_error(run_cli("model", path), str(path), "not valid TOML")
    _assert_one_line_error(run_cli("model", tmp_path / "nope.toml"), "nope.toml", "no such config file")


@pytest.mark.parametrize(
    ("override", "key", "allowed"),
    [
        ("supply.pressure_Pa=5e4", "supply.pressure_Pa", "above atmospheric"),
        ("cylinder.bore_m=-0.01", "cylinder.bore_m", "must be > 0"),
        ("cylinder.nonsense=1", "cylinder.nonsense", "unknown key"),
        ("controller.gpc.lambda=-1", "controller.gpc.lambda", "must be >= 0"),
        ("controller.gpc.N2=0", "controller.gpc.N2", "must be in [1, 1000]"),
        ("cylinder.bore_m.x=1", "cylinder.bore_m", "is not a table"),
        ("justakey", "justakey", "dotted.key=value"),
    ],
)
def test_bad_override_gives_one_line_and_exit_2(override, key, allowed) -> None:
    proc = run_cli("model", RODLESS, "--set", override)
    _assert_one_line_error(proc, key, allowed)


def test_loader_raises_config_error_with_key() -> None:
    with pytest.raises(ConfigError) as info:
        load_config(RODLESS, ["air.polytropic_index=1.6"])
    assert info.value.key == "air.polytropic_index"
    assert "[1, 1.4]" in info.value.message


def test_command_line_mistake_is_one_line_exit_2() -> None:
    proc = run_cli("simulate", RODLESS)  # --scenario is required
    _assert_one_line_error(proc, "--scenario")
    proc = run_cli("frobnicate")
    _assert_one_line_error(proc, "invalid choice")


def test_help_lists_every_command() -> None:
    proc = run_cli("--help")
    assert proc.returncode == 0
    for command in ("model", "synth", "generate", "simulate", "report", "robustness"):
        assert re.search(rf"^\s+{command}\b", proc.stdout, flags=re.MULTILINE), command
