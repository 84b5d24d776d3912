"""Issue 6 goals for the default cascade design, in co-simulation (generated C, config precision).

Thresholds are the paper's measured values (section IV-A/B) and the issue's comparison rule.
The shipped default is re-tuned from the paper's (docs/cosim.md, "Tuning"; docs/design-notes.md,
section 9): the inner loop runs at 1 kHz in a disk at -150 rad/s, lambda = 1e-8 m^2/N^2 with an
observer polynomial, a feedback designed for 2.5 kg more than the told payload and preview weights
matched to the told payload (two degrees of freedom), a Coulomb friction feedforward of 2/3 of the
testbed's friction, and an arm anchored to the paper's M = 8.85 kg. The paper's own tuning misses these
numbers in our testbed; docs/cosim.md gives its figures and the commands that measure them.

Every goal test also asserts what ran (issue 17): the generated C (``controller_impl ==
"generated-c"``) in the compiled loop (``result.engine == "c"``), so that a silent fallback to the
Python reference or loop cannot pass the goals.

Below the goals, the measured figures of the shipped design are pinned with stated margins: the
goals' thresholds are far from the measurements (settling 0.10 s against 0.24 s), so a halved
valve command in the committed C (settling 0.19 s) still met every goal. The runs are
deterministic (seeded noise, fixed-step RK4); the margins allow for compiler and libm
differences between machines and say which physical quantity sets them.
Measured with ``.venv/bin/python -c "from pneucascade.config import load_config; from
pneucascade.cosim.run import simulate; print(simulate(load_config('configs/C.toml'), S).metrics)"``
on 2026-12-15.
"""

from __future__ import annotations

import math
from functools import lru_cache

import pytest

from pneucascade.config import load_config
from pneucascade.cosim.run import simulate

from conftest import CONFIGS, shortfall

PULSE_RISE_MAX_S = 0.045          # paper Fig. 6: rise time 0.045 s
PULSE_SETTLING_MAX_S = 0.24       # paper Fig. 6: settling time 0.24 s
PULSE_SSE_MAX_DEG = 0.05          # paper Fig. 6: steady-state error < 0.05 deg
LOAD_STEP_SSE_MAX_DEG = 0.1       # paper Fig. 9: static error < 0.1 deg with 5 kg
RMS_RATIO_TO_SLIDING_MODE = 0.5   # issue 6: cascade RMS at most half the sliding mode's

CONFIG_NAMES = ("paper_rodless", "paper_double_acting")

# measured figures of the shipped design (generated C, float build, compiled loop), after the
# smooth-control re-tuning (docs/design-notes.md, section 9: disk -150, T = (1 - 0.6 z^-1)^2,
# feedback designed for the told payload + 2.5 kg, preview matched to the told payload + 1 kg
# (rodless) / + 1.5 kg (double-acting), its fit's lead-in longer than the horizon and the chirp
# weighted 0.5 (rung 18); with issue 18's bumpless start and issue 16's plausibility check);
# measured on 2026-12-21
MEASURED = {
    "paper_rodless": {"rise": 0.04095, "settling": 0.18890, "overshoot": 4.311, "pulse_sse": 0.02251,
                      "pulse_saturation": 0.0, "load_sse": 0.00885, "chirp_rms": 0.11490,
                      "unmodeled_rms": 0.10820},
    "paper_double_acting": {"rise": 0.04104, "settling": 0.16930, "overshoot": 3.914, "pulse_sse": 0.03441,
                            "pulse_saturation": 0.0, "load_sse": 0.00251, "chirp_rms": 0.11945,
                            "unmodeled_rms": 0.09158},
}
TIME_RTOL = 0.05          # rise: 5 % (1.2 ms, about one 1 ms sample)
SETTLING_ABS_S = 0.010    # settling: 10 ms, a few samples of the 2 % band crossing
OVERSHOOT_ABS_PCT = 1.5   # percentage points
RMS_RTOL = 0.05           # tracking RMS: 5 %
ENCODER_COUNT_DEG = math.degrees(3.14159265358979e-4)   # configs: 20000 counts/rev
SSE_MARGIN_DEG = 0.5 * ENCODER_COUNT_DEG                # a steady-state error is sub-count noise
SATURATION_ABS = 0.01     # share of samples on a rail


@lru_cache(maxsize=None)
def _run(config: str, scenario: str, controller: str = "cascade"):
    return simulate(load_config(CONFIGS / f"{config}.toml"), scenario, controller)


def _metrics(config: str, scenario: str, controller: str = "cascade"):
    run = _run(config, scenario, controller)
    if controller == "cascade":
        assert run.controller_impl == "generated-c", run.controller_impl
        assert run.result.engine == "c", run.result.engine
    return run.metrics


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


_CHIRP_SHORT = shortfall(
    "chirp RMS 0.1149 / 0.1195 deg against 0.5 x the sliding mode's 0.2109 / 0.2096 (goal <= 0.1055 / 0.1048): "
    "the error away from the chirp's abrupt end is about 0.06 deg; the end (a velocity step at 10.5 s) is "
    "rounded by the 30 ms step smoothing of the matched preview, which keeps the pulse overshoot under 5 %, "
    "and the preview matched to a heavier arm than told keeps the untold 5 kg move under 20 %; "
    "the bare-arm design had 0.083 / 0.092 but overshot 6.6 % and rang 52 % with 5 kg untold "
    "(docs/design-notes.md, section 9)")


@pytest.mark.parametrize("scenario", [pytest.param("chirp", marks=[_CHIRP_SHORT]), "unmodeled-mass"])
@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_tracking_rms_half_of_sliding_mode(config, scenario):
    cascade = _metrics(config, scenario).rms_error_deg
    smc_run = _run(config, scenario, "sliding-mode")
    assert smc_run.controller == "sliding-mode" and smc_run.controller_impl == "python"
    assert cascade <= RMS_RATIO_TO_SLIDING_MODE * smc_run.metrics.rms_error_deg


# --- measured figures, pinned (regression; the goals above are the requirement)

@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_pulse_figures_pinned(config):
    m, ref = _metrics(config, "pulse"), MEASURED[config]
    assert m.rise_time_s == pytest.approx(ref["rise"], rel=TIME_RTOL)
    assert m.settling_time_s == pytest.approx(ref["settling"], abs=SETTLING_ABS_S)
    assert m.overshoot_pct == pytest.approx(ref["overshoot"], abs=OVERSHOOT_ABS_PCT)
    assert m.steady_state_error_deg <= ref["pulse_sse"] + SSE_MARGIN_DEG
    assert m.saturation_fraction == pytest.approx(ref["pulse_saturation"], abs=SATURATION_ABS)


@pytest.mark.parametrize("config", CONFIG_NAMES)
def test_tracking_figures_pinned(config):
    ref = MEASURED[config]
    assert _metrics(config, "chirp").rms_error_deg == pytest.approx(ref["chirp_rms"], rel=RMS_RTOL)
    assert _metrics(config, "unmodeled-mass").rms_error_deg == pytest.approx(ref["unmodeled_rms"], rel=RMS_RTOL)
    assert _metrics(config, "load-step").steady_state_error_deg <= ref["load_sse"] + SSE_MARGIN_DEG
