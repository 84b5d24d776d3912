"""Issue 6 goals for the default cascade design, in co-simulation (generated C, config precision).

Thresholds are the paper's measured values (section IV-A/B) and the issue's comparison rule.
The shipped default is re-tuned from the paper's (docs/cosim.md, "Tuning"): the inner loop runs
at 1 kHz, lambda = 1e-8 m^2/N^2, a Coulomb friction feedforward of 2/3 of the testbed's
friction, and an arm anchored to the paper's M = 8.85 kg. The paper's own tuning misses these
numbers in our testbed; docs/cosim.md gives its figures and the commands that measure them.
"""

from __future__ import annotations

from functools import lru_cache

import pytest

from pneucascade.config import load_config
from pneucascade.cosim.run import simulate

from conftest import CONFIGS

PULSE_RISE_MAX_S = 0.045          # paper Fig. 6: rise time 0.045 s
PULSE_SETTLING_MAX_S = 0.24       # paper Fig. 6: settling time 0.24 s
PULSE_SSE_MAX_DEG = 0.05          # paper Fig. 6: steady-state error < 0.05 deg
LOAD_STEP_SSE_MAX_DEG = 0.1       # paper Fig. 9: static error < 0.1 deg with 5 kg
RMS_RATIO_TO_SLIDING_MODE = 0.5   # issue 6: cascade RMS at most half the sliding mode's

CONFIG_NAMES = ("paper_rodless", "paper_double_acting")


@lru_cache(maxsize=None)
def _metrics(config: str, scenario: str, controller: str = "cascade"):
    return simulate(load_config(CONFIGS / f"{config}.toml"), scenario, controller).metrics


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_pulse_rise_time(config):
    assert _metrics(config, "pulse").rise_time_s <= PULSE_RISE_MAX_S


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_pulse_settling_time(config):
    assert _metrics(config, "pulse").settling_time_s <= PULSE_SETTLING_MAX_S


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_pulse_steady_state_error(config):
    assert _metrics(config, "pulse").steady_state_error_deg <= PULSE_SSE_MAX_DEG


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_load_step_static_error(config):
    assert _metrics(config, "load-step").steady_state_error_deg <= LOAD_STEP_SSE_MAX_DEG


@pytest.mark.parametrize("scenario", ["chirp", "unmodeled-mass"])
@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_tracking_rms_half_of_sliding_mode(config, scenario):
    cascade = _metrics(config, scenario).rms_error_deg
    smc = _metrics(config, scenario, "sliding-mode").rms_error_deg
    assert cascade <= RMS_RATIO_TO_SLIDING_MODE * smc
