"""The generate stage: number filter, templates, determinism, manifest, atomic writes, CLI.

References: float32 round trip by numpy (IEEE single), the committed generated/ folders (drift
check), pneucascade.config.config_hash for the stamp, synth --json for the manifest members.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import struct
import tempfile
from pathlib import Path

import jinja2
import numpy as np
import pytest

from pneucascade.codegen import render
from pneucascade.codegen.generate import file_names, generate
from pneucascade.codegen.spec import controller_spec
from pneucascade.config import config_hash, load_config
from pneucascade.errors import ConfigError

from conftest import CONFIGS, REPO, require_tool, run_cli


@pytest.fixture(scope="module")
def rodless(tmp_path_factory):
    from pneucascade.model import build_plant
    from pneucascade.synthesis.pipeline import synthesize

    require_tool("gcc")  # generation compiles what it writes
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    plant, syn = build_plant(cfg), synthesize(cfg)
    out = tmp_path_factory.mktemp("gen") / "a" / cfg.name
    files = generate(cfg, out, plant=plant, synthesis=syn)
    return cfg, plant, syn, out, files


def test_number_filter_round_trips():
    rng = np.random.default_rng(0)
    values = np.concatenate([rng.normal(size=200) * 10.0 ** rng.integers(-30, 30, 200), [0.0, 1.0, -2.5, 1e-45]])
    for v in values:
        f = render.c_number(v, "float")
        d = render.c_number(v, "double")
        assert f.endswith("f") and not d.endswith("f")
        # reference: numpy's IEEE single rounding of the double value
        assert np.float32(float(f[:-1])) == np.float32(v)
        assert float(d) == float(v)
        assert any(c in f[:-1] for c in ".eE") and any(c in d for c in ".eE")
    assert struct.unpack("f", struct.pack("f", float(render.c_number(0.1, "float")[:-1])))[0] == np.float32(0.1)
    for bad in (math.nan, math.inf, -math.inf, 1e39):
        with pytest.raises(ValueError):
            render.c_number(bad, "float")
    assert float(render.c_number(1e39, "double")) == 1e39


def test_templates_are_strict():
    env = render.environment("float")
    assert env.undefined is jinja2.StrictUndefined
    with pytest.raises(jinja2.UndefinedError):
        env.from_string("{{ missing }}").render()
    with pytest.raises(jinja2.UndefinedError):  # a real template with one value left out
        render.render("makefile.mk.j2", "float", name="x", uname="X", version="0")


def test_files_and_stamp(rodless):
    cfg, plant, syn, out, files = rodless
    assert sorted(p.name for p in out.iterdir()) == sorted(file_names(cfg.name))
    h = config_hash(cfg)
    for name in file_names(cfg.name):
        text = (out / name).read_text()
        assert "/tmp" not in text and str(REPO) not in text and str(Path.home()) not in text, name
        if name != "manifest.json":
            assert h in text, f"{name} lacks the config hash"
    assert "pneucascade 0." in (out / f"{cfg.name}.h").read_text()
    assert not list(out.parent.glob(".*")), "temporary folders left behind"


def test_deterministic(rodless, tmp_path):
    cfg, plant, syn, out, files = rodless
    again = generate(cfg, tmp_path / cfg.name, plant=plant, synthesis=syn)
    assert again == files
    for name in files:
        assert (tmp_path / cfg.name / name).read_bytes() == (out / name).read_bytes()


def test_manifest_members(rodless):
    cfg, plant, syn, out, files = rodless
    m = json.loads((out / "manifest.json").read_text())
    spec = controller_spec(cfg, plant, syn)
    assert m["config_hash"] == config_hash(cfg)
    assert m["UNAME_HORIZON"] == cfg.controller.gpc.N2 and m["Ts"] == cfg.controller.inner_sample_time_s
    assert sorted(f["name"] for f in m["files"]) == sorted(n for n in file_names(cfg.name) if n != "manifest.json")
    assert all(s.startswith(cfg.name + "_") for s in m["symbols"])
    assert {"NAME_init", "NAME_reset", "NAME_step"} <= {s.replace(cfg.name, "NAME", 1) for s in m["symbols"]}
    # "hinf" / "gpc": as synth --json prints them (minus solver wall times)
    synth = json.loads(run_cli("synth", CONFIGS / "paper_rodless.toml", "--json").stdout)
    assert m["gpc"] == synth["gpc"]
    assert m["hinf"]["num"] == synth["hinf"]["num"] and m["hinf"]["den"] == synth["hinf"]["den"]
    assert "solve_seconds" not in json.dumps(m)
    # embedded plant numbers, against the config (independent of the model stage)
    c = cfg.cylinder
    A = math.pi * c.bore_m**2 / 4
    assert m["plant"]["A1"] == pytest.approx(A, rel=1e-15) and m["plant"]["A2"] == pytest.approx(A, rel=1e-15)
    assert m["plant"]["V1_0"] == pytest.approx(c.dead_volume_1_m3 + A * c.stroke_m / 2, rel=1e-15)
    assert m["plant"]["gamma"] == cfg.air.polytropic_index and m["plant"]["T"] == cfg.air.temperature_K
    assert m["plant"]["r"] == cfg.air.gas_constant_J_per_kg_K
    assert m["valve"]["phi"] == list(plant.valve_fit.phi) and len(m["valve"]["psi"]) == cfg.valve.fit_order + 1
    assert m["linearized_output"] == "pressure_difference"
    assert m["embedded"]["gpc_safe"]["ke"][0] == spec.gpc_ke[0]
    # the Cortex-M4 sizes need the cross compiler at generation time: require it, so that a
    # missing tool skips (or fails under CI=true) instead of silently dropping these checks
    from pneucascade.codegen import build

    require_tool(build.ARM_GCC)
    sizes = m["sizes"]["cortex_m4_float"]
    assert sizes["text"] is not None and sizes["text"] > 0, sizes
    assert sizes["static_ram"] == sizes["data"] + sizes["bss"]
    assert sizes["double_precision_symbols"] == []


def test_bad_input_leaves_no_partial_write(rodless, tmp_path):
    cfg, plant, syn, out, files = rodless
    target = tmp_path / "keep"
    shutil.copytree(out, target)
    before = {p.name: p.read_bytes() for p in target.iterdir()}
    bad = load_config(CONFIGS / "paper_rodless.toml", ["codegen.pressure_max_Pa=2e5"])  # below the supply
    with pytest.raises(ConfigError, match="pressure_max_Pa"):
        generate(bad, target, plant=plant, synthesis=syn)
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep"]


def test_cli_bad_input_one_line(tmp_path):
    out = tmp_path / "x"
    r = run_cli("generate", CONFIGS / "paper_rodless.toml", "--set", "codegen.pressure_max_Pa=2e5", "--out", out)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert "pressure_max_Pa" in r.stderr and not out.exists()
    r = run_cli("generate", CONFIGS / "paper_rodless.toml", "--set", "codegen.precision=quad", "--out", out)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and not out.exists()


def test_cli_out_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    r = run_cli("generate", CONFIGS / "paper_rodless.toml", "--out", f)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--out" in r.stderr
    assert f.read_text() == "x"


def test_cli_generate_out(tmp_path):
    r = run_cli("generate", CONFIGS / "paper_double_acting.toml", "--out", tmp_path / "da")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "da" / "paper_double_acting.h").is_file()
    m = json.loads((tmp_path / "da" / "manifest.json").read_text())
    assert m["linearized_output"] == "force" and m["plant"]["A1"] > m["plant"]["A2"]


def test_drift_check_passes_on_committed_and_fails_on_edit(tmp_path):
    r = run_cli("generate", "--check")
    assert r.returncode == 0, r.stderr
    # a copy of generated/ with one edited file must fail, naming that file
    copy = tmp_path / "generated"
    shutil.copytree(REPO / "generated", copy)
    victim = copy / "paper_rodless" / "paper_rodless.c"
    victim.write_text(victim.read_text().replace("PAPER_RODLESS_K(0.0)", "PAPER_RODLESS_K(1.0)", 1))
    # with one CONFIG, --out names that config's own folder, for --check as for writing
    r = run_cli("generate", "configs/paper_rodless.toml", "--check", "--out", copy / "paper_rodless")
    assert r.returncode == 1
    assert "paper_rodless.c (differs)" in r.stderr and "manifest.json" not in r.stderr


def _statements(text: str, header: str) -> list[str]:
    """The lines of the C function that follows the comment line ``header``, up to its closing brace."""
    lines = text.split("\n")
    start = lines.index(header)
    end = lines.index("}", start)
    return lines[start + 2:end]


@pytest.mark.parametrize("name", sorted(p.name for p in (REPO / "generated").iterdir() if (p / "manifest.json").is_file()))
def test_inlined_law_is_the_exported_body(name):
    """NAME.c carries CasADi's body of NAME_law_and_gain as a static function (so that NAME_step
    inlines it); its statements are those of the function NAME_fl.c exports, which the numerics
    tests call. Reference: the committed NAME_fl.c, CasADi's first generation."""
    gen = REPO / "generated" / name
    header = f"/* {name}_law_and_gain:(s,sdot,p1,p2,u_aux)->(u,f2) */"
    exported = _statements((gen / f"{name}_fl.c").read_text(), header)
    src = (gen / f"{name}.c").read_text()
    inlined = _statements(src, header)
    assert inlined == exported and len(inlined) > 20
    assert f"static int {name}_law_and_gain_sx(const casadi_real** arg," in src
    assert f"{name}_law_and_gain_sx(arg, res, iw, w, 0);" in src and f"{name}_law_and_gain(" not in src


def test_law_as_call_shape():
    """NAME_fl.c's feedback_linearization body is a call of the law_and_gain body with f2 null;
    an unexpected CasADi text (here: the two functions in the other order) is refused."""
    from pneucascade.codegen.casadi_law import law_as_call

    name = "paper_rodless"
    text = (REPO / "generated" / name / f"{name}_fl.c").read_text()
    m = re.search(rf"^/\* {name}_feedback_linearization:[^\n]*\*/\nstatic int casadi_f\d+\([^\n]*\) {{\n(.*?)^}}$", text, re.M | re.S)
    assert m is not None and "res2[1] = 0;" in m.group(1) and "return casadi_f0(arg, res2, iw, w, mem);" in m.group(1)
    assert m.group(1).count(";") == 4   # no SX statement of its own
    swapped = text.replace(f"/* {name}_law_and_gain:", "/* tmp:").replace(f"/* {name}_feedback_linearization:",
                                                                           f"/* {name}_law_and_gain:")
    with pytest.raises(ValueError, match="not before|no static body"):
        law_as_call(swapped.replace("/* tmp:", f"/* {name}_feedback_linearization:"),
                    f"{name}_feedback_linearization", f"{name}_law_and_gain")
    # a law_and_gain body that needs a work array the law's callers do not allocate is refused
    # (the law's own NAME_feedback_linearization_work figures size the caller's arrays)
    law_fn = f"{name}_feedback_linearization"
    orig = re.sub(rf"(/\* {law_fn}:[^\n]*\*/\nstatic int casadi_f\d+\([^\n]*\) {{\n).*?^}}$",
                  lambda m: m.group(1) + "  return 0;\n}", text, flags=re.M | re.S)
    law_as_call(orig, law_fn, f"{name}_law_and_gain")   # today's sizes: accepted
    bigger = re.sub(rf"(int {name}_law_and_gain_work\(.*?if \(sz_w\) \*sz_w = )\d+;", r"\g<1>7;", orig,
                    flags=re.S)
    assert bigger != orig
    with pytest.raises(ValueError, match="work sizes"):
        law_as_call(bigger, law_fn, f"{name}_law_and_gain")


def test_static_law_keeps_helpers_static():
    """CasADi helpers (here casadi_sq, from ``s * s``) come along as static functions; a
    non-static or undefined CasADi name is refused."""
    import casadi as ca

    from pneucascade.codegen.casadi_law import static_law

    s, p = ca.SX.sym("s"), ca.SX.sym("p")
    fn = ca.Function("t_law", [s, p], [s * s + p], ["s", "p"], ["u"])
    for static_aux in (True, False):
        with tempfile.TemporaryDirectory() as tmp:
            cg = ca.CodeGenerator("t_law.c", {"with_header": False, "with_mem": False, "static_aux": static_aux})
            cg.add(fn)
            cg.generate(tmp + "/")
            text = (Path(tmp) / "t_law.c").read_text()
        if static_aux:
            out = static_law(text, "t_law", "t_law_sx")
            assert "static casadi_real casadi_sq(casadi_real x)" in out
            assert "static int t_law_sx(const casadi_real** arg" in out and "casadi_f0" not in out
            assert "CASADI_PREFIX" not in out and "casadi_version" not in out and "casadi_s0" not in out
        else:
            with pytest.raises(ValueError, match="non-static"):
                static_law(text, "t_law", "t_law_sx")
