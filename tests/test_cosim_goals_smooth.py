"""Issue 10 goals: a quiet valve, payload moves that settle, the paper's high-gain result.

Every cell of the issue's goal table, for both shipped configs, with the generated C in the
compiled loop and the shipped default design (docs/design-notes.md, section 9). Thresholds are the
issue's; they are never loosened. A goal the design does not meet yet carries
``conftest.shortfall`` with the measured value: a strict xfail, so the test still runs and
asserts the goal everywhere and fails the day the goal is met (then the mark goes).

Measured on 2026-12-21 (the two-degree-of-freedom default, rung 18: feedback designed for the told
payload + 2.5 kg, preview matched to the told payload + 1 kg rodless / + 1.5 kg double-acting, its
fit's lead-in longer than the preview horizon, chirp weight 0.5; with issue 18's bumpless start and
issue 16's plausibility check) with ``pneucascade simulate CONFIG --scenario S --json`` (``--payload-kg M``
for told payloads, ``--set plant.added_tip_mass_kg=M`` for untold ones); the values in the
shortfall reasons are rodless / double-acting.

Metric definitions: cosim/metrics.py (overshoot and settling are the worst over the scenario's
edges; the plateau valve TV uses the steady-state windows).
"""

from __future__ import annotations

from functools import lru_cache

import pytest

from pneucascade.config import load_config
from pneucascade.cosim.run import simulate, with_overrides

from conftest import CONFIGS, shortfall

CONFIG_NAMES = ("paper_rodless", "paper_double_acting")

# issue 10, item 5 (goal table)
PULSE_RISE_MAX_S = 0.045
PULSE_SETTLING_MAX_S = 0.24
PULSE_OVERSHOOT_MAX_PCT = 5.0
PULSE_SSE_MAX_DEG = 0.05
PULSE_TV_MAX_V_PER_S = 100.0
PULSE_JUMP_MAX = 0.01
PULSE_PLATEAU_TV_MAX_V_PER_S = 10.0
TOLD_PAYLOADS_KG = (1.0, 2.0, 3.0, 5.0)
TOLD_OVERSHOOT_MAX_PCT = 10.0
TOLD_SETTLING_MAX_S = 0.3
TOLD_SSE_MAX_DEG = 0.05
TOLD_TV_MAX_V_PER_S = 150.0
TOLD_JUMP_MAX = 0.02
UNTOLD_PAYLOADS_KG = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
UNTOLD_OVERSHOOT_MAX_PCT = 20.0
UNTOLD_SETTLING_MAX_S = 0.5
UNTOLD_SSE_MAX_DEG = 0.1
HIGH_GAIN_SSE_MAX_DEG = 0.02        # paper Fig. 8
HIGH_GAIN_LIMIT_CYCLE_MAX_DEG = 0.02  # paper Fig. 8: no limit cycle
HIGH_GAIN_SATURATION_MAX = 0.05
HIGH_GAIN_TV_MAX_V_PER_S = 300.0


@lru_cache(maxsize=None)
def _run(config: str, scenario: str, controller: str = "cascade", payload_kg: float = 0.0,
         untold_kg: float = 0.0):
    cfg = load_config(CONFIGS / f"{config}.toml")
    if untold_kg:
        cfg = with_overrides(cfg, (f"plant.added_tip_mass_kg={untold_kg!r}",), "--set")
    run = simulate(cfg, scenario, controller, payload_kg=payload_kg)
    if controller == "cascade":
        assert run.controller_impl == "generated-c" and run.result.engine == "c"
    return run


def _m(*args, **kw):
    return _run(*args, **kw).metrics


# --- pulse, no payload

@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_pulse_timing_and_accuracy(config):
    m = _m(config, "pulse")
    assert m.rise_time_s <= PULSE_RISE_MAX_S
    assert m.settling_time_s <= PULSE_SETTLING_MAX_S
    assert m.steady_state_error_deg <= PULSE_SSE_MAX_DEG


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_pulse_overshoot(config):
    assert _m(config, "pulse").overshoot_pct <= PULSE_OVERSHOOT_MAX_PCT   # measured 4.31 % / 3.91 %


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_pulse_valve_is_smooth(config):
    assert _m(config, "pulse").valve_total_variation_V_per_s <= PULSE_TV_MAX_V_PER_S   # measured 62.5 / 59.7


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_pulse_valve_jumps_are_rare(config):
    assert _m(config, "pulse").valve_jump_fraction <= PULSE_JUMP_MAX    # measured 0.69 % / 0.62 % (1.2 % before rung 17)


_PLATEAU_SHORT = shortfall(
    "rodless plateau TV 27.8 V/s (goal 10): each encoder count, as the arm creeps through the smoothed friction "
    "at rest, moves yref for one GPC sample and the valve by about 0.4 V and back. The rest gains, "
    "T_rest = (1 - 0.7 z^-1)^2 (1 - 0.65 z^-1), meet it (9.28-9.44 V/s over seeds 0-3) but are shipped off on "
    "this config: with them the controller identified from this plant's logs misses its sse goal on the true "
    "plant, 0.056 deg against 0.05 (tests/test_identify_goals.py; docs/design-notes.md section 9, rung 23)")


@pytest.mark.parametrize("config", [pytest.param("paper_rodless", marks=_PLATEAU_SHORT), "paper_double_acting"])
def test_pulse_valve_is_quiet_on_the_plateaus(config):
    # measured: double-acting 7.81 V/s with the rest gains (1 - 0.85 z^-1)^2 (seeds 1-3: 8.18, 8.26, 7.87); 33.9 before
    assert _m(config, "pulse").plateau_valve_total_variation_V_per_s <= PULSE_PLATEAU_TV_MAX_V_PER_S


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_pulse_air_at_most_the_sliding_modes(config):
    cascade, smc = _m(config, "pulse").air_consumption_NL, _m(config, "pulse", "sliding-mode").air_consumption_NL
    assert 0.0 < cascade <= smc                                        # measured 5.89 vs 17.5 / 5.54 vs 27.4 NL


# --- pulse with a payload the controller is told (NAME_set_payload)

@pytest.mark.parametrize("kg", TOLD_PAYLOADS_KG)
@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_told_payload_moves_settle_cleanly(config, kg):
    m = _m(config, "pulse", payload_kg=kg)
    assert m.overshoot_pct <= TOLD_OVERSHOOT_MAX_PCT                   # measured at most 4.2 % / 3.5 %
    assert m.settling_time_s <= TOLD_SETTLING_MAX_S                    # at most 0.192 / 0.174 s
    assert m.steady_state_error_deg <= TOLD_SSE_MAX_DEG
    assert m.valve_total_variation_V_per_s <= TOLD_TV_MAX_V_PER_S      # at most 73 / 78 V/s
    assert m.valve_jump_fraction <= TOLD_JUMP_MAX                      # at most 0.84 % / 1.4 %


# --- pulse with a payload the controller is not told

# measured, rodless / double-acting: overshoot at most 17.2 % / 15.7 % (5 kg; the bare-arm design had
# 52 % / 53 %), settling at most 0.235 / 0.204 s
_UNTOLD_OVERSHOOT: dict[float, str] = {}
_UNTOLD_SETTLING: dict[float, str] = {}


def _untold_cases(which: dict, goal: str):
    out = []
    for kg in UNTOLD_PAYLOADS_KG:
        marks = [shortfall(f"{kg:g} kg untold: {which[kg]} (goal {goal}); docs/design-notes.md, section 9")
                 ] if kg in which else []
        for config in CONFIG_NAMES:
            out.append(pytest.param(config, kg, marks=marks, id=f"{config}-{kg:g}kg"))
    return out


@pytest.mark.parametrize("config, kg", _untold_cases(_UNTOLD_OVERSHOOT, "20 %"))
def test_untold_payload_overshoot(config, kg):
    assert _m(config, "pulse", untold_kg=kg).overshoot_pct <= UNTOLD_OVERSHOOT_MAX_PCT


@pytest.mark.parametrize("config, kg", _untold_cases(_UNTOLD_SETTLING, "0.5 s"))
def test_untold_payload_settling(config, kg):
    assert _m(config, "pulse", untold_kg=kg).settling_time_s <= UNTOLD_SETTLING_MAX_S


@pytest.mark.parametrize("config, kg", _untold_cases({}, ""))
def test_untold_payload_steady_state_error(config, kg):
    assert _m(config, "pulse", untold_kg=kg).steady_state_error_deg <= UNTOLD_SSE_MAX_DEG   # at most 0.028°


# --- high-gain step (paper Figs. 7-8), load step (Fig. 9), tracking (Figs. 10-11)

@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_high_gain_step_accuracy(config):
    m = _m(config, "high-gain-step")
    assert m.steady_state_error_deg <= HIGH_GAIN_SSE_MAX_DEG          # measured 0.0020° / 0.0024°
    assert m.limit_cycle_deg <= HIGH_GAIN_LIMIT_CYCLE_MAX_DEG        # 0.0064° / 0.0043°
    assert m.saturation_fraction <= HIGH_GAIN_SATURATION_MAX         # 2.8 % / 0.03 %


@shortfall("valve TV 741 / 503 V/s (goal 300; double-acting 464 before its rest gains): with the 90 Hz spool and the 1 ms delay the -450 rad/s inner "
           "loop has a -5 deg phase margin (tests/test_inner_loop_margins.py) and limit-cycles rail to rail; "
           "the one-state generalized plant does not know either")
@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_high_gain_step_valve(config):
    assert _m(config, "high-gain-step").valve_total_variation_V_per_s <= HIGH_GAIN_TV_MAX_V_PER_S


# load-step's static error and the chirp and unmodeled-mass RMS against the sliding mode are the
# goals "as today": tests/test_cosim_goals.py asserts them; here the valve half of those cells

@pytest.mark.parametrize("scenario", ["chirp", "unmodeled-mass"])
@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_tracking_valve_quieter_than_the_sliding_modes(config, scenario):
    cascade, smc = _m(config, scenario), _m(config, scenario, "sliding-mode")
    assert _run(config, scenario, "sliding-mode").controller_impl == "python"
    assert cascade.valve_total_variation_V_per_s <= smc.valve_total_variation_V_per_s   # 114 vs 433 V/s (chirp, rodless)
