"""``pneucascade hinfsyn PLANT.toml`` run as a user would (subprocess)."""

from __future__ import annotations

import json
import math
import warnings

import control
import numpy as np
import pytest

from pneucascade.cli import main

from conftest import run_cli


def _toml(P: control.StateSpace, extra: str = "") -> str:
    def m(x) -> str:
        return "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in np.asarray(x)) + "]"
    return f"A = {m(P.A)}\nB = {m(P.B)}\nC = {m(P.C)}\nD = {m(P.D)}\n{extra}"


@pytest.fixture(scope="module")
def sp211():
    G = control.tf(200, np.polymul([10, 1], np.polymul([0.05, 1], [0.05, 1])))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return control.augw(G, control.tf([1 / 1.5, 10], [1, 1e-3]), control.ss([], [], [], 1))


def test_cli_json_sp_example_2_11(tmp_path, sp211):
    path = tmp_path / "sp211.toml"
    path.write_text(_toml(sp211, "nmeas = 1\nncon = 1\n"))
    r = run_cli("hinfsyn", path, "--region", '[{"kind": "halfplane", "alpha": 5e-4}]', "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gam = control.hinfsyn(sp211, 1, 1)[2]                 # slycot SB10AD
    assert abs(out["gamma_optimal"] / gam - 1) < 5e-3 and out["gamma"] <= gam * 1.015
    # the printed K, closed with python-control's LFT: poles left of -5e-4, AB13DD <= gamma
    K = control.ss(*(np.array(out["K"][k]) for k in "ABCD"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        T = sp211.lft(K, 1, 1)
        assert max(control.poles(T).real) < -5e-4
        assert control.linfnorm(T)[0] <= out["gamma"] * (1 + 1e-4)
    assert math.isclose(out["hinf_norm"], control.linfnorm(T)[0], rel_tol=1e-6)
    assert len(out["poles"]) == 8 and out["region"]["kind"] == "halfplane"


@pytest.mark.parametrize("text, args, words", [
    # D12 = 0: no control reaches e
    ("A = [[-1.0]]\nB = [[1.0, 1.0]]\nC = [[1.0], [1.0]]\nD = [[0.0, 0.0], [1.0, 0.0]]\n", ["--nmeas", "1", "--ncon", "1"],
     "D12"),
    ("A = [[-1.0]]\nB = [[1.0, 1.0]]\nC = [[1.0], [1.0]]\n", ["--nmeas", "1", "--ncon", "1"], "D: missing"),
    ("A = [[-1.0]]\nB = [[1.0, 1.0]]\nC = [[1.0], [1.0]]\nD = [[0.0, 0.0], [1.0, 0.0]]\n", [], "nmeas"),
    ("A = [[-1.0]]\nB = [[1.0, 1.0]]\nC = [[1.0], [1.0]]\nD = [[0.0, 0.0], [1.0, 0.0]]\n",
     ["--nmeas", "1", "--ncon", "1", "--region", "[{kind: disk}]"], "not valid JSON"),
], ids=["D12-rank", "missing-D", "missing-nmeas", "bad-region-json"])
def test_cli_bad_input_one_line_exit_2(tmp_path, capsys, text, args, words):
    # in-process through the CLI's main() (the subprocess path is the test below)
    path = tmp_path / "plant.toml"
    path.write_text(text)
    assert main(["hinfsyn", str(path), *args]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in err, err
    assert out == ""


def test_cli_infeasible_region_exit_2(tmp_path, sp211):
    # as a user would: a subprocess, exit code 2, one line, nothing on stdout
    path = tmp_path / "sp211.toml"
    path.write_text(_toml(sp211))
    # W1's pole at -1e-3 is a fixed closed-loop mode: no controller puts it left of -0.01
    r = run_cli("hinfsyn", path, "--nmeas", "1", "--ncon", "1", "--region", '[{"kind": "halfplane", "alpha": 0.01}]')
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "infeasible" in r.stderr
    assert r.stdout == ""
