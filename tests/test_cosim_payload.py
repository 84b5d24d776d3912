"""The payload as part of the API (issue 10 item 3): `simulate --payload-kg M` / `payload_kg=M`
puts M kg at the tip in the testbed and tells the controller; `plant.added_tip_mass_kg` does not."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim.loop import run_loop
from pneucascade.cosim.run import compiled_plant, make_controller, plant_model, simulate
from pneucascade.cosim.scenarios import get_scenario
from pneucascade.cosim.sensors import sensor_model
from pneucascade.errors import ConfigError

from conftest import CONFIGS, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"


@pytest.mark.parametrize("value", ["-0.5", "nan", "inf", "5.01", "heavy"])
def test_a_bad_payload_is_one_line_exit_2(value):
    proc = run_cli("simulate", RODLESS, "--scenario", "pulse", f"--payload-kg={value}")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr
    assert "--payload-kg" in lines[0] and "[0, 5] kg" in lines[0] and proc.stdout == ""


def test_the_limit_is_the_config_key():
    cfg = load_config(RODLESS)
    assert cfg.load.max_payload_kg == 5.0                          # issue 10: default 5 kg
    raised = load_config(RODLESS, ["load.max_payload_kg=8"])
    assert simulate(raised, "pulse", "pid", payload_kg=6.0).payload_kg == 6.0
    with pytest.raises(ConfigError, match=r"\[0, 5\] kg"):
        simulate(cfg, "pulse", "pid", payload_kg=6.0)
    with pytest.raises(ConfigError, match="max_payload_kg"):
        load_config(RODLESS, ["load.max_payload_kg=-1"])         # schema: >= 0


def test_the_testbed_side_equals_the_untold_added_mass():
    # the PID has no model mass, so telling it changes nothing: M told and M untold must give the
    # same trajectories bit for bit (reference: the untold --set plant.added_tip_mass_kg path)
    cfg = load_config(RODLESS)
    told = simulate(cfg, "pulse", "pid", payload_kg=2.0)
    untold = simulate(load_config(RODLESS, ["plant.added_tip_mass_kg=2.0"]), "pulse", "pid")
    assert np.array_equal(told.result.theta, untold.result.theta)
    assert np.array_equal(told.result.tip_mass_kg, untold.result.tip_mass_kg)
    assert told.result.tip_mass_kg[0] == 2.0
    nominal = simulate(cfg, "pulse", "pid")
    assert not np.array_equal(nominal.result.theta, told.result.theta)   # the mass acts
    assert told.to_json()["payload_kg"] == 2.0 and nominal.to_json()["payload_kg"] == 0.0


def test_the_sliding_mode_is_told_through_its_model_mass():
    cfg = load_config(RODLESS)
    sc = get_scenario("pulse")
    n = 100
    plain = make_controller(cfg, cfg, sc, "sliding-mode", "python", n)
    told = make_controller(cfg, cfg, sc, "sliding-mode", "python", n, payload_kg=3.0)
    # reference: the plant model of a config whose known tip mass is 3 kg heavier
    heavier = plant_model(load_config(RODLESS, [f"load.tip_mass_kg={cfg.load.tip_mass_kg + 3.0}"]))
    assert told.mass == pytest.approx(heavier.equivalent_mass_kg, rel=1e-15) and told.mass > plain.mass
    a = simulate(cfg, "pulse", "sliding-mode", payload_kg=3.0)
    b = simulate(load_config(RODLESS, ["plant.added_tip_mass_kg=3.0"]), "pulse", "sliding-mode")
    assert np.array_equal(a.result.tip_mass_kg, b.result.tip_mass_kg)   # same testbed ...
    assert not np.array_equal(a.result.volts, b.result.volts)           # ... another controller


class _Recorder:
    """A controller that records the order of the calls it gets (a LoopController with set_payload)."""

    name, impl = "recorder", "python"

    def __init__(self, neutral):
        self.calls, self.neutral = [], neutral

    def reset(self, position):
        self.calls.append(("reset", position))

    def set_payload(self, kg):
        self.calls.append(("set_payload", kg))

    def step(self, k, position, p1, p2):
        if k == 0:
            self.calls.append(("step", k))
        return self.neutral, math.nan


def test_set_payload_is_called_after_reset_and_before_the_first_step():
    cfg = load_config(RODLESS)
    model, plant = plant_model(cfg), compiled_plant(cfg)
    ctrl = _Recorder(cfg.valve.neutral_voltage_V)
    p = model.sim_nominal_parameters
    res = run_loop(cfg, plant, model.sim_ode, model.sim_rest_state(cfg, 0.0, p), p, get_scenario("pulse"), ctrl,
                   sensor_model(cfg), 0, model.linearized_output, payload_kg=1.5)
    assert [c[0] for c in ctrl.calls] == ["reset", "set_payload", "step"] and ctrl.calls[1][1] == 1.5
    assert res.payload_told and res.payload_kg == 1.5 and res.tip_mass_kg[0] == 1.5
    # started at rest with the payload balanced: the arm holds still with the valve at neutral
    # for the first 10 ms (by hand: the rest state is balanced with params[0], payload included)
    assert np.max(np.abs(res.theta[:10])) < 1e-6


def test_the_cascade_is_told_through_set_payload():
    # CascadeInLoop.set_payload -> NAME_set_payload (the generated C): same testbed as the untold
    # run, another controller
    cfg = load_config(RODLESS)
    told = simulate(cfg, "pulse", "cascade", payload_kg=2.0)
    untold = simulate(load_config(RODLESS, ["plant.added_tip_mass_kg=2.0"]), "pulse", "cascade")
    assert told.result.payload_told and untold.result.payload_kg == 0.0   # told 0 kg, carries 2 kg
    assert np.array_equal(told.result.tip_mass_kg, untold.result.tip_mass_kg) and told.result.tip_mass_kg[0] == 2.0
    assert not np.array_equal(told.result.volts, untold.result.volts)
    # the Python reference is told the same way, in the Python loop
    ref = simulate(cfg, "pulse", "cascade", "python", payload_kg=2.0)
    assert ref.result.payload_told and ref.result.engine == "python"
    proc = run_cli("simulate", RODLESS, "--scenario", "pulse", "--payload-kg", "1", "--json")
    assert proc.returncode == 0, proc.stderr
    obj = json.loads(proc.stdout)
    assert obj["payload_kg"] == 1.0 and obj["payload_told"] is True
