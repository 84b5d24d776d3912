"""The FMUs of ``pneucascade export-fmu`` seen through fmpy, the independent FMI client.

* fmpy.validation.validate_fmu (the FMI 2.0 schema and its rules) reports no problem, and fmpy's
  own CMake build (build_platform_binary) rebuilds the controller from the FMU's sources/;
* fmpy.simulate_fmu runs each FMU alone; the plant FMU alone is checked against the testbed of
  ``pneucascade simulate`` (cosim.plant.CompiledPlant, the same sim_ode integrated by the
  co-simulation's own RK4 library) under the same held valve command;
* a closed loop of the two FMUs stepped by fmpy (docs/examples/fmu_closed_loop.py, which imports
  nothing of pneucascade) reproduces ``pneucascade simulate`` of the same scenario: to 1e-9
  relative in the double build and in the float build (docs/fmu.md says why the float build
  matches as closely: the same sources, compiler and flags on both sides);
* the plant FMU's own noise generator has the configured statistics.
"""

from __future__ import annotations

import importlib.util
import zipfile

import numpy as np
import pytest

from pneucascade.cli import main
from pneucascade.config import load_config

from conftest import CONFIGS, REPO, require_tool

CFG = CONFIGS / "paper_rodless.toml"
QUIET = ["--set", "sensors.pressure_noise_std_Pa=0"]   # the FMU's noise is its own generator, not numpy's
MATCH_STEPS = 1500     # 1.5 s of the pulse: rest, the +15 deg edge at 0.5 s and its settling
REL = 1e-9             # the bound; docs/fmu.md


def _loop_module():
    spec = importlib.util.spec_from_file_location("fmu_closed_loop", REPO / "docs" / "examples" / "fmu_closed_loop.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    require_tool("gcc")
    d = tmp_path_factory.mktemp("fmu")
    out = {}
    for key, extra in (("double", ["--kind", "controller", "--precision", "double"]),
                       ("float", ["--kind", "controller", "--precision", "float"]), ("plant", ["--kind", "plant"])):
        out[key] = d / f"{key}.fmu"
        assert main(["export-fmu", str(CFG), *QUIET, *extra, "--out", str(out[key])]) == 0
    return out


def test_fmpy_validates_both(fmus):
    from fmpy.validation import validate_fmu

    for path in fmus.values():
        assert validate_fmu(str(path)) == [], path
    from fmpy import read_model_description

    # the interface the issue asks for (issue 14, item 1)
    md = read_model_description(str(fmus["double"]))
    by = {c: [v.name for v in md.modelVariables if v.causality == c] for c in ("input", "output", "parameter")}
    assert by["input"] == ["position", "p1", "p2", *[f"ref[{i}]" for i in range(1, 51)], "payload_kg"]
    assert by["output"] == ["valve_voltage", "dp_ref", "u_aux", "status"]
    assert md.coSimulation is not None and float(md.defaultExperiment.stepSize) == 0.001
    md = read_model_description(str(fmus["plant"]))
    by = {c: [v.name for v in md.modelVariables if v.causality == c] for c in ("input", "output", "parameter")}
    assert by["input"] == ["valve_V"]
    assert set(by["output"]) >= {"position", "p1", "p2", "true_position", "true_p1", "true_p2"}
    assert {"added_tip_mass_kg", "supply_pressure_Pa", "friction_scale", "valve_flow_scale",
            "dead_volume_scale"} <= set(by["parameter"])
    for v in md.modelVariables:
        assert v.description and (v.variability == "fixed") == (v.causality == "parameter")
        if v.causality in ("input", "parameter"):
            assert v.start is not None, v.name
    with zipfile.ZipFile(fmus["double"]) as zf:
        names = set(zf.namelist())
    assert {"sources/paper_rodless.c", "sources/paper_rodless.h", "sources/fmu_glue.c",
            "binaries/linux64/paper_rodless_controller.so"} <= names


def test_export_is_deterministic(fmus, tmp_path):
    again = tmp_path / "plant.fmu"
    assert main(["export-fmu", str(CFG), *QUIET, "--kind", "plant", "--out", str(again)]) == 0
    assert again.read_bytes() == fmus["plant"].read_bytes()


def test_controller_alone_in_simulate_fmu(fmus):
    from fmpy import simulate_fmu

    # at rest at 0 with the reference at 0 and balanced pressures the controller holds the valve
    # near neutral; with the whole preview at +15 deg it opens towards chamber 1 (u > 0: fills
    # chamber 1, architecture.md) and says nothing is wrong
    still = simulate_fmu(str(fmus["double"]), stop_time=0.05, output=["valve_voltage", "status"])
    assert abs(still["valve_voltage"][-1] - 5.0) < 0.05 and not np.any(still["status"] & 2)
    start = {f"ref[{i}]": np.radians(15.0) for i in range(1, 51)}
    moving = simulate_fmu(str(fmus["double"]), stop_time=0.05, start_values=start, output=["valve_voltage"])
    assert moving["valve_voltage"][-1] > 5.5
    # a step that is not a whole number of controller periods is refused (fmi2DoStep -> fmi2Error)
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException, match="fmi2DoStep"):
        simulate_fmu(str(fmus["double"]), stop_time=0.01, output_interval=0.0015)


def test_fmpy_rebuilds_the_controller_from_its_sources(fmus, tmp_path):
    # what a tool without our binary does: fmpy's CMake build from <SourceFiles> and sources/
    require_tool("cmake")
    from fmpy import simulate_fmu
    from fmpy.build import build_platform_binary

    unzipped = tmp_path / "fmu"
    with zipfile.ZipFile(fmus["float"]) as zf:
        zf.extractall(unzipped)
    (unzipped / "binaries" / "linux64" / "paper_rodless_controller.so").unlink()
    (tmp_path / "build").mkdir()
    build_platform_binary(str(unzipped.resolve()), build_dir=str(tmp_path / "build"))
    start = {f"ref[{i}]": np.radians(15.0) for i in range(1, 51)}
    start.update(p1=4.0e5, p2=3.0e5)
    ours = simulate_fmu(str(fmus["float"]), stop_time=0.05, start_values=start, output=["valve_voltage", "dp_ref"])
    rebuilt = simulate_fmu(str(unzipped), stop_time=0.05, start_values=start, output=["valve_voltage", "dp_ref"])
    assert np.array_equal(ours["valve_voltage"], rebuilt["valve_voltage"])
    assert np.array_equal(ours["dp_ref"], rebuilt["dp_ref"]) and np.ptp(ours["dp_ref"]) > 0


def test_plant_alone_matches_the_cosim_testbed(fmus):
    from fmpy import simulate_fmu

    from pneucascade.cosim.loop import balanced_rest_state
    from pneucascade.cosim.plant import compiled_plant, plant_model
    from pneucascade.cosim.sensors import sensor_model

    cfg = load_config(CFG, ["sensors.pressure_noise_std_Pa=0"])
    volts = 6.0
    inp = np.array([(0.0, volts), (1.0, volts)], dtype=[("time", np.float64), ("valve_V", np.float64)])
    res = simulate_fmu(str(fmus["plant"]), stop_time=0.2, output_interval=0.001, input=inp,
                       output=["true_position", "true_p1", "true_p2", "position"])
    # the same 200 samples with cosim/'s compiled RK4 (the library simulate uses)
    model, plant = plant_model(cfg), compiled_plant(cfg)
    p = np.ascontiguousarray(model.sim_nominal_parameters, dtype=float)
    x = np.ascontiguousarray(balanced_rest_state(cfg, model.sim_ode, model.sim_rest_state(cfg, 0.0, p), p))
    u = sensor_model(cfg).dac(volts) - cfg.valve.neutral_voltage_V
    ref = [x.copy()]
    for _ in range(200):
        plant.advance(x, u, p)
        ref.append(x.copy())
    ref = np.array(ref)
    r = cfg.arm.pulley_radius_m
    assert len(res) == 201
    np.testing.assert_allclose(res["true_position"], ref[:, 0] / r, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(res["true_p1"], ref[:, 2], rtol=1e-9)
    np.testing.assert_allclose(res["true_p2"], ref[:, 3], rtol=1e-9)
    # u > 0 fills chamber 1 and moves the load positively; the encoder reads whole counts
    assert res["true_position"][-1] > 0.01 and res["true_p1"][20] > res["true_p1"][0]
    q = cfg.sensors.encoder_resolution
    np.testing.assert_allclose(res["position"] / q, np.round(res["position"] / q), atol=1e-6)
    assert np.all(np.abs(res["position"] - res["true_position"]) <= 0.5 * q + 1e-12)


@pytest.mark.parametrize("precision", ["double", "float"])
def test_closed_loop_of_the_fmus_reproduces_simulate(fmus, precision):
    from pneucascade.cosim.run import simulate
    from pneucascade.cosim.scenarios import get_scenario

    cfg = load_config(CFG, ["sensors.pressure_noise_std_Pa=0"])
    r = simulate(cfg, "pulse", precision=precision).result
    log = _loop_module().closed_loop(str(fmus[precision]), str(fmus["plant"]), get_scenario("pulse").reference,
                                     MATCH_STEPS, cfg.controller.inner_rate_multiple)
    n = MATCH_STEPS
    for ours, theirs in ((log["true_position"], r.theta[:n]), (log["true_p1"], r.p1[:n]),
                         (log["true_p2"], r.p2[:n]), (log["valve_voltage"], r.volts[:n]),
                         (log["dp_ref"], r.y_ref[:n])):
        scale = np.max(np.abs(theirs))
        assert np.max(np.abs(ours - theirs)) <= REL * scale
    assert np.array_equal(log["status"], r.status[:n].astype(np.int64))
    # the plant applied the DAC of the previous command, as simulate's loop does
    from pneucascade.cosim.sensors import sensor_model

    dac = sensor_model(cfg).dac
    assert np.max(np.abs([dac(v) for v in log["valve_applied"]] - r.volts_applied[:n])) <= REL * 10.0
    # the run moved: the +15 deg edge was followed to within 2 deg by 1.5 s
    assert abs(np.degrees(log["true_position"][-1]) - 15.0) < 2.0


def test_plant_noise_has_the_configured_statistics(fmus):
    from fmpy import simulate_fmu

    path = fmus["plant"]   # exported with the noise off: std and offset are parameters
    std, off = 150.0, 40.0   # configs/paper_rodless.toml's std; an offset to see it added
    res = simulate_fmu(str(path), stop_time=2.0, output_interval=0.001, output=["p1", "true_p1", "p2", "true_p2"],
                       start_values={"pressure_noise_std_Pa": std, "pressure_offset_Pa": off, "noise_seed": 7})
    e1, e2 = res["p1"] - res["true_p1"], res["p2"] - res["true_p2"]
    n = len(e1)
    for e in (e1, e2):
        # sample mean within 4 standard errors; sample std within 4 of its standard errors (std / sqrt(2n))
        assert abs(e.mean() - off) < 4 * std / np.sqrt(n)
        assert abs(e.std() - std) < 4 * std / np.sqrt(2 * n)
    assert abs(np.corrcoef(e1, e2)[0, 1]) < 4 / np.sqrt(n)
    assert abs(np.corrcoef(e1[1:], e1[:-1])[0, 1]) < 4 / np.sqrt(n)


def test_bad_options_exit_2_and_write_nothing(tmp_path, capsys):
    foreign = tmp_path / "mine.fmu"
    foreign.write_bytes(b"not ours")
    cases = [(["--kind", "plant", "--out", str(tmp_path / "x.zip")], "--out"),
             (["--kind", "plant", "--out", str(tmp_path / "missing" / "x.fmu")], "--out"),
             (["--kind", "plant", "--out", str(foreign)], "not written by pneucascade"),
             (["--kind", "plant", "--precision", "float", "--out", str(tmp_path / "p.fmu")], "--precision"),
             (["--kind", "controller", "--set", "controller.gpc.N2=0", "--out", str(tmp_path / "c.fmu")], "N2")]
    for args, word in cases:
        assert main(["export-fmu", str(CFG), *args]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and word in err, err
    assert foreign.read_bytes() == b"not ours"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.fmu"]
    with pytest.raises(SystemExit) as e:
        main(["export-fmu", str(CFG), "--kind", "both", "--out", str(tmp_path / "b.fmu")])
    assert e.value.code == 2


def test_fmi3_fmus_validate_and_close_the_loop(tmp_path):
    # FMI 3.0 (--fmi-version 3): the same model behind the FMI 3.0 glue, checked the same way
    from fmpy.validation import validate_fmu

    from pneucascade.cosim.run import simulate
    from pneucascade.cosim.scenarios import get_scenario

    require_tool("gcc")
    paths = {k: tmp_path / f"{k}3.fmu" for k in ("controller", "plant")}
    for kind, path in paths.items():
        assert main(["export-fmu", str(CFG), *QUIET, "--kind", kind, "--fmi-version", "3", "--out", str(path)]) == 0
        assert validate_fmu(str(path)) == [], path
        with zipfile.ZipFile(path) as zf:
            assert b'fmiVersion="3.0"' in zf.read("modelDescription.xml")
    cfg = load_config(CFG, ["sensors.pressure_noise_std_Pa=0"])
    r = simulate(cfg, "pulse", precision=cfg.codegen.precision).result
    n = 600   # the edge at 0.5 s and 0.1 s of its response
    log = _loop_module().closed_loop(str(paths["controller"]), str(paths["plant"]), get_scenario("pulse").reference,
                                     n, cfg.controller.inner_rate_multiple)
    for ours, theirs in ((log["true_position"], r.theta[:n]), (log["true_p1"], r.p1[:n]),
                         (log["valve_voltage"], r.volts[:n]), (log["dp_ref"], r.y_ref[:n])):
        assert np.max(np.abs(ours - theirs)) <= REL * np.max(np.abs(theirs))
    assert np.degrees(log["true_position"][-1]) > 3.0   # it moved towards +15 deg
