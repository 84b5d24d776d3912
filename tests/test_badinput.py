"""Bad input everywhere: a table of malformed configs, each run through the CLI as a user would.

Every case must give exit code 2, exactly one line on stderr naming the key (or what to relax)
and what is allowed, no traceback, nothing on stdout, and no partial write: the ``--out`` folder
(pre-filled with a previous generation), its parent and the repository's generated/ keep the
same file hashes. Config mistakes are run through ``model``, ``synth`` and ``generate --out``;
synthesis mistakes (an infeasible LMI region) through ``synth`` and ``generate``.

The expected messages are this project's own (pneucascade/config/, synthesis/regions.py,
synthesis/hinf.py); the plausibility ranges are those of pneucascade/config/testbed.py and
pneucascade/config/controller.py.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

from conftest import CONFIGS, REPO, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"
DOUBLE = CONFIGS / "paper_double_acting.toml"
GENERATED = REPO / "generated"


@dataclass(frozen=True)
class Case:
    """One malformed input.

    ``sets``: ``--set`` overrides; ``edit``: (regex, replacement) applied once to the config
    text; ``raw``: the whole file as bytes. ``expect``: fragments of the one error line.
    """

    id: str
    expect: tuple[str, ...]
    sets: tuple[str, ...] = ()
    edit: tuple[str, str] | None = None
    raw: bytes | None = None
    base: Path = RODLESS
    names_file: bool = True   # the message names the config file (ConfigError), not only the key


CONFIG_CASES = [
    # --- syntax errors
    Case("syntax-unclosed-table", ("(syntax)", "not valid TOML"), edit=(r"^\[supply\]$", "[supply")),
    Case("syntax-unterminated-string", ("(syntax)", "not valid TOML"), edit=(r'^model = "FESTO DGC.*$', 'model = "FESTO')),
    Case("syntax-duplicate-key", ("(syntax)", "not valid TOML"), edit=(r"^bore_m = .*$", "bore_m = 0.032\nbore_m = 0.04")),
    Case("syntax-missing-value", ("(syntax)", "not valid TOML"), edit=(r"^stroke_m = .*$", "stroke_m =")),
    Case("syntax-not-utf8", ("(file)", "cannot be read"), raw=b'name = "\xff\xfe"\n'),
    Case("empty-file", ("name", "missing key"), raw=b""),
    # --- wrong types
    Case("type-string-for-number", ("cylinder.bore_m", "must be a number"), edit=(r"^bore_m = .*$", 'bore_m = "32 mm"')),
    Case("type-bool-for-number", ("supply.pressure_Pa", "must be a number"), sets=("supply.pressure_Pa=true",)),
    Case("type-array-for-number", ("cylinder.stroke_m", "must be a number"), sets=("cylinder.stroke_m=[0.3]",)),
    Case("type-table-for-number", ("valve.max_voltage_V", "must be a number"), sets=("valve.max_voltage_V={a=1}",)),
    Case("type-float-for-int", ("controller.gpc.N2", "must be an integer"), sets=("controller.gpc.N2=50.5",)),
    Case("type-literal", ("cylinder.type", "one of"), sets=("cylinder.type=piston",)),
    Case("type-region-kind", ("controller.hinf.region[0].kind", "one of"),
         sets=('controller.hinf.region=[{kind="circle",center=-300.0,radius=15.0}]',)),
    Case("nan", ("cylinder.bore_m", "finite number"), edit=(r"^bore_m = .*$", "bore_m = nan")),
    Case("inf", ("supply.pressure_Pa", "finite number"), sets=("supply.pressure_Pa=inf",)),
    Case("unknown-key", ("cylinder.bore_mm", "unknown key"), edit=(r"^bore_m = .*$", "bore_m = 0.032\nbore_mm = 32")),
    # --- units out of range (the plausibility ranges of pneucascade/config/testbed.py)
    Case("unit-bore-in-mm", ("cylinder.bore_m", "[0.002, 0.5] m", "got 32"), sets=("cylinder.bore_m=32",)),
    Case("unit-stroke-in-mm", ("cylinder.stroke_m", "[0.001, 10] m"), sets=("cylinder.stroke_m=300",)),
    Case("unit-supply-in-bar", ("supply.pressure_Pa", "above atmospheric"), sets=("supply.pressure_Pa=7",)),
    Case("unit-supply-in-mbar", ("supply.pressure_Pa", "<= 2e+06 Pa"), sets=("supply.pressure_Pa=7000000",)),
    Case("unit-atmosphere-in-bar", ("supply.atmospheric_Pa", "[50000, 110000] Pa"),
         sets=("supply.atmospheric_Pa=1.01325", "supply.pressure_Pa=7e5")),
    Case("unit-celsius", ("air.temperature_K", "[200, 400] K"), sets=("air.temperature_K=20",)),
    Case("unit-conductance-l-per-s-bar", ("valve.sonic_conductance_m3_per_s_Pa", "[1e-11, 1e-06]"),
         sets=("valve.sonic_conductance_m3_per_s_Pa=2.75",)),
    Case("unit-sample-time-in-ms", ("controller.sample_time_s", "(0, 0.1] s"),
         sets=("controller.sample_time_s=5", "controller.inner_sample_time_s=5")),
    Case("negative-mass", ("cylinder.moving_mass_kg", "must be > 0 kg"), sets=("cylinder.moving_mass_kg=-0.85",)),
    Case("polytropic-out-of-range", ("air.polytropic_index", "[1, 1.4]"), sets=("air.polytropic_index=1.67",)),
    Case("voltage-range-inverted", ("valve.neutral_voltage_V", "strictly between"),
         sets=("valve.min_voltage_V=10.0", "valve.max_voltage_V=0.0")),
    # --- inconsistent geometry
    Case("dead-volume-in-litres", ("cylinder.dead_volume_1_m3", "swept volume A1*stroke_m"),
         sets=("cylinder.dead_volume_1_m3=0.012",)),
    Case("dead-volume-too-small-for-stroke", ("cylinder.dead_volume_2_m3", "swept volume A2*stroke_m"),
         sets=("cylinder.dead_volume_2_m3=1.2e-11",)),
    Case("dead-volume-vs-short-stroke", ("cylinder.dead_volume_1_m3", "times the swept volume"),
         sets=("cylinder.stroke_m=0.001",)),
    Case("rod-wider-than-bore", ("cylinder.rod_diameter_m", "A2 > 0"), sets=("cylinder.rod_diameter_m=0.04",), base=DOUBLE),
    Case("rodless-with-rod", ("cylinder.rod_diameter_m", "must be 0 for a rodless"), sets=("cylinder.rod_diameter_m=0.012",)),
    Case("double-acting-without-rod", ("cylinder.rod_diameter_m", "must be > 0 m"),
         sets=("cylinder.rod_diameter_m=0.0",), base=DOUBLE),
    # --- horizons, weights, sample times
    Case("horizon-zero", ("controller.gpc.N2", "must be in [1, 1000]"), sets=("controller.gpc.N2=0",)),
    Case("horizon-negative", ("controller.gpc.N2", "must be in [1, 1000]"), sets=("controller.gpc.N2=-5",)),
    Case("name-standard-c-type", ("name", "standard C type"), sets=("name=uint32",)),
    Case("feedforward-ramp-tiny", ("controller.friction_feedforward_velocity_m_per_s", "must be in [1e-05, 10]"),
         sets=("controller.friction_feedforward_velocity_m_per_s=1e-40",)),
    Case("guard-too-large", ("controller.min_linearizing_gain", "must be in (0, 0.5]"),
         sets=("controller.min_linearizing_gain=0.8",)),
    Case("horizon-huge", ("controller.gpc.N2", "must be in [1, 1000]"), sets=("controller.gpc.N2=100000",)),
    Case("control-horizon-zero", ("controller.gpc.Nu", "must be in [1, 1000]"), sets=("controller.gpc.Nu=0",)),
    Case("N1-zero", ("controller.gpc.N1", "must be in [1, 1000]"), sets=("controller.gpc.N1=0",)),
    Case("Nu-beyond-N2", ("controller.gpc.Nu", "must be <= N2"), sets=("controller.gpc.Nu=60",)),
    Case("lambda-negative", ("controller.gpc.lambda", "must be >= 0"), sets=("controller.gpc.lambda=-1e-6",)),
    Case("sample-time-not-dividing", ("controller.inner_sample_time_s", "must divide sample_time_s"),
         sets=("controller.inner_sample_time_s=0.003",)),
    Case("inner-slower-than-outer", ("controller.inner_sample_time_s", "must divide sample_time_s"),
         sets=("controller.inner_sample_time_s=0.01",)),
    Case("sample-time-zero", ("controller.sample_time_s", "must be > 0 s"), sets=("controller.sample_time_s=0",)),
    # --- command line
    Case("set-not-a-table", ("cylinder.bore_m", "is not a table"), sets=("cylinder.bore_m.x=1",)),
    Case("set-without-equals", ("--set", "justakey", "dotted.key=value"), sets=("justakey",), names_file=False),
]

# Synthesis mistakes: the config is valid, the design problem is not.
SYNTH_CASES = [
    Case("lmi-region-too-narrow", ("LMIs (23)-(25) are infeasible", "widen controller.hinf.region"),
         sets=('controller.hinf.region=[{kind="disk",center=-300.0,radius=1e-6}]',), names_file=False),
    Case("lmi-region-empty", ("pole region is empty", "relax controller.hinf.region"),
         sets=('controller.hinf.region=[{kind="disk",center=-300.0,radius=15.0},{kind="disk",center=-100.0,radius=10.0}]',), names_file=False),
    Case("lmi-region-unstable", ("right half-plane", "controller.hinf.region"),
         sets=('controller.hinf.region=[{kind="disk",center=300.0,radius=15.0}]',), base=DOUBLE, names_file=False),
    Case("gamma-max-unreachable", ("exceeds controller.hinf.gamma_max", "relax gamma_max"),
         sets=("controller.hinf.gamma_max=1.0",), names_file=False),
]


def tree_hashes(root: Path) -> dict[str, str]:
    """SHA-256 of every file below ``root`` (relative path -> digest); names of empty folders too."""
    out: dict[str, str] = {}
    if not root.exists():
        return out
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "<dir>"
    return out


def config_file(case: Case, tmp_path: Path) -> Path:
    """The config file of ``case`` (the base itself when the case only uses --set)."""
    if case.raw is not None:
        path = tmp_path / "bad.toml"
        path.write_bytes(case.raw)
        return path
    if case.edit is not None:
        text, n = re.subn(case.edit[0], case.edit[1], case.base.read_text(), count=1, flags=re.MULTILINE)
        assert n == 1, f"pattern {case.edit[0]!r} not found in {case.base.name}"
        path = tmp_path / "bad.toml"
        path.write_text(text)
        return path
    return case.base


def assert_one_line_error(proc, fragments: tuple[str, ...]) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stdout[-500:], proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert proc.stdout == "", proc.stdout  # no partial JSON or summary either
    for frag in fragments:
        assert frag in lines[0], (frag, lines[0])
    return lines[0]


def run_case(case: Case, command: str, tmp_path: Path, *, use_out: bool = True) -> None:
    cfg = config_file(case, tmp_path)
    sets = [a for s in case.sets for a in ("--set", s)]
    out_parent = tmp_path / "out_parent"
    out = out_parent / "previous"
    out.mkdir(parents=True)
    prev = "/* a previous generation that a failed run must keep */\n"
    (out / "previous.c").write_text(prev)
    # a genuine previous generation (every file in its manifest), which generate may replace
    (out / "manifest.json").write_text(json.dumps({
        "name": "previous", "tool_version": "0", "files": [
            {"name": "previous.c", "sha256": hashlib.sha256(prev.encode()).hexdigest()}]}))
    before_out, before_gen = tree_hashes(out_parent), tree_hashes(GENERATED)
    args = [command, cfg, *sets]
    if command == "generate" and use_out:
        args += ["--out", out]
    line = assert_one_line_error(run_cli(*args, timeout=300), case.expect)
    if case.names_file and case.sets:  # a mistake made by --set names that --set, not the file
        assert any(f"--set {s}" in line for s in case.sets), line
    elif case.names_file:
        assert str(cfg) in line, line
    assert tree_hashes(out_parent) == before_out, "a failed run changed the --out folder or left files beside it"
    assert tree_hashes(GENERATED) == before_gen, "a failed run changed generated/"


# Every command loads its config through the same loader: the whole table runs through ``model``
# (the cheapest) and ``generate --out`` (the one that writes), one case of each class through ``synth``.
SYNTH_SUBSET = ("syntax-unclosed-table", "type-string-for-number", "nan", "unit-bore-in-mm", "dead-volume-in-litres",
                "horizon-zero", "lambda-negative", "sample-time-not-dividing", "set-without-equals")
COMMAND_CASES = [(c, cmd) for c in CONFIG_CASES for cmd in ("model", "generate")] + \
                [(c, "synth") for c in CONFIG_CASES if c.id in SYNTH_SUBSET]


def test_synth_subset_names_real_cases() -> None:
    assert set(SYNTH_SUBSET) <= {c.id for c in CONFIG_CASES}


@pytest.mark.parametrize(("case", "command"), COMMAND_CASES, ids=lambda v: v.id if isinstance(v, Case) else v)
def test_config_mistake(case: Case, command: str, tmp_path: Path) -> None:
    run_case(case, command, tmp_path)


@pytest.mark.parametrize("command", ["synth", "generate"])
@pytest.mark.parametrize("case", SYNTH_CASES, ids=lambda c: c.id)
def test_infeasible_design(case: Case, command: str, tmp_path: Path) -> None:
    run_case(case, command, tmp_path)


@pytest.mark.parametrize("case", [CONFIG_CASES[0], SYNTH_CASES[0]], ids=lambda c: c.id)
def test_generate_into_generated_leaves_it_untouched(case: Case, tmp_path: Path) -> None:
    """Without --out the target is generated/NAME itself."""
    run_case(case, "generate", tmp_path, use_out=False)


def test_every_shipped_config_with_a_bad_override_writes_nothing(tmp_path: Path) -> None:
    """``generate`` without CONFIG loads every shipped config before writing any of them."""
    before = tree_hashes(GENERATED)
    proc = run_cli("generate", "--set", "controller.gpc.N2=0")
    assert_one_line_error(proc, ("--set controller.gpc.N2=0", "controller.gpc.N2", "must be in [1, 1000]"))
    assert tree_hashes(GENERATED) == before


def test_out_without_config_is_refused(tmp_path: Path) -> None:
    """--out names one output folder, so it needs a CONFIG (one meaning, see generate --help)."""
    before = tree_hashes(GENERATED)
    proc = run_cli("generate", "--out", tmp_path / "all")
    assert_one_line_error(proc, ("--out", "needs a CONFIG"))
    assert not (tmp_path / "all").exists() and tree_hashes(GENERATED) == before


def test_missing_and_directory_config(tmp_path: Path) -> None:
    for command in ("model", "synth", "generate"):
        assert_one_line_error(run_cli(command, tmp_path / "nope.toml"), ("nope.toml", "no such config file"))
        assert_one_line_error(run_cli(command, tmp_path), (str(tmp_path), "cannot be read"))


def test_out_is_an_existing_file_is_refused_and_kept(tmp_path: Path) -> None:
    """--out naming a file must not replace the user's file by a folder."""
    target = tmp_path / "notes.txt"
    target.write_text("keep me\n")
    before = tree_hashes(tmp_path)
    assert_one_line_error(run_cli("generate", RODLESS, "--out", target), ("--out", "existing file"))
    assert tree_hashes(tmp_path) == before


def test_out_unwritable_is_one_line(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    before = tree_hashes(tmp_path)
    assert_one_line_error(run_cli("generate", RODLESS, "--out", blocker / "sub"), ("--out", "cannot be written"))
    assert tree_hashes(tmp_path) == before
