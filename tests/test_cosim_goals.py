"""Issue 6 goals for the default cascade design, in co-simulation (generated C, config precision).

Thresholds are the paper's measured values (section IV-A/B) and the issue's comparison rule.
The shipped default design (paper's region and GPC weights, inner loop at 5 ms) misses them in
our testbed: the inner loop chatters between the valve rails at 200 Hz and the outer loop hunts
in a stick-slip limit cycle (docs/cosim.md, "What misses and why"). These tests are therefore
``xfail(strict=True)``: they run and measure every time, and turn into failures the day the
design meets the goal, so that the marker is removed rather than forgotten.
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
MISSES = pytest.mark.xfail(strict=True, reason="default design misses the paper's numbers in simulation; "
                                               "see docs/cosim.md")


@lru_cache(maxsize=None)
def _metrics(config: str, scenario: str, controller: str = "cascade"):
    return simulate(load_config(CONFIGS / f"{config}.toml"), scenario, controller).metrics


@MISSES
@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_pulse_rise_time(config):
    assert _metrics(config, "pulse").rise_time_s <= PULSE_RISE_MAX_S


@MISSES
@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_pulse_settling_time(config):
    assert _metrics(config, "pulse").settling_time_s <= PULSE_SETTLING_MAX_S


@MISSES
@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_pulse_steady_state_error(config):
    assert _metrics(config, "pulse").steady_state_error_deg <= PULSE_SSE_MAX_DEG


@MISSES
@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_load_step_static_error(config):
    assert _metrics(config, "load-step").steady_state_error_deg <= LOAD_STEP_SSE_MAX_DEG


@MISSES
@pytest.mark.parametrize("scenario", ["chirp", "unmodeled-mass"])
@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_tracking_rms_half_of_sliding_mode(config, scenario):
    cascade = _metrics(config, scenario).rms_error_deg
    smc = _metrics(config, scenario, "sliding-mode").rms_error_deg
    assert cascade <= RMS_RATIO_TO_SLIDING_MODE * smc
