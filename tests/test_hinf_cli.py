"""``pneucascade synth`` for the inner loop, run as a user would (subprocess)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import CONFIGS, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"

# synth runs the whole pipeline (hinf -> cascade -> gpc). Every stage exists now, so nothing here
# skips: a missing stage is an ImportError inside the CLI, and these tests fail on it (issue 17).


def test_synth_json_hinf_member():
    r = run_cli("synth", RODLESS, "--json")
    assert r.returncode == 0, r.stderr
    h = json.loads(r.stdout)["hinf"]
    assert set(h["plant"]) == {"A", "B1", "B2", "C1", "C2", "D11", "D12", "D21"}
    # configs/paper_rodless.toml: disk centre -150, radius 15 (docs/design-notes.md, section 9)
    assert h["region"]["kind"] == "disk" and h["region"]["center"] == -150.0 and h["region"]["radius"] == 15.0
    for key in ("num", "den", "poles", "discrete_poles", "gamma", "hinf_norm", "riccati_gamma", "solver",
                "solve_seconds"):
        assert key in h, key
    # poles as [[re, im], ...], inside the disk (geometry, not the region's own test)
    assert all(abs(complex(re, im) + 150.0) < 15.0 for re, im in h["poles"])
    # K(s) of the JSON gives the JSON's closed-loop poles: s den(s) - num(s) = 0 (integrator plant)
    roots = np.roots(np.polysub(np.polymul([1.0, 0.0], h["den"]), h["num"]))
    np.testing.assert_allclose(np.sort_complex(roots), np.sort_complex([complex(*p) for p in h["poles"]]), rtol=1e-6)
    assert h["riccati_gamma"] <= h["gamma"] and h["hinf_norm"] <= h["gamma"] * (1 + 1e-4)


@pytest.mark.parametrize("override, words", [
    ('controller.hinf.region=[{kind="disk",center=300.0,radius=15.0}]', "right half-plane"),
    ('controller.hinf.region=[{kind="disk",center=-300.0,radius=15.0},{kind="vstrip",left=-100.0,right=-50.0}]',
     "empty"),
    ("controller.hinf.gamma_max=1.2", "gamma_max"),
    ('controller.hinf.region=[{kind="disk",center=-450.0,radius=10.0}]', "inner_sample_time_s"),
], ids=["right-half-plane", "empty-intersection", "gamma-too-small", "discrete-unstable"])
def test_infeasible_exits_2_with_one_line(override, words):
    # the paper's 200 Hz inner loop, at which poles at -450 rad/s cannot be discretised stably
    r = run_cli("synth", RODLESS, "--set", "controller.inner_sample_time_s=0.005", "--set", override, "--json")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in r.stderr
    assert r.stdout == ""   # no controller printed, so no NaN controller either
