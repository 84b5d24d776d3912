"""The matched preview of the two-degree-of-freedom GPC (synthesis/preview.py).

The fit builds the closed-loop response column by column from one injection response
(superposition). It is checked here against an independent closed loop: synthesis/linear_sim.py
running the firmware's recurrence (synthesis.gpc.FixedLaw, safe form) sample by sample on the
told load's CARIMA model, with the matched weights.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.synthesis import cascade, gpc, hinf, linear_sim, preview

from conftest import CONFIGS


@pytest.fixture(scope="module", params=["paper_rodless", "paper_double_acting"])
def designs(request):
    cfg = load_config(CONFIGS / f"{request.param}.toml")
    spec = cfg.controller.gpc
    assert spec.preview_design == "matched" and spec.robust_payload_kg > 0.0   # the shipped default
    inner = hinf.design_inner(cfg.controller.hinf, cfg.controller.inner_sample_time_s)
    feedback = gpc.design_gpc(cascade.position_model(cfg, inner, spec.robust_payload_kg), spec)
    told = gpc.design_gpc(cascade.position_model(cfg, inner, spec.preview_payload_kg,
                                                 cfg.friction.viscous_N_s_per_m), spec)
    matched = preview.matched_preview(feedback, told, spec.preview_smoothing_s, spec.preview_chirp_weight)   # as shipped
    return feedback, told, matched


def _closed_loop(design, plant, reference):
    """linear_sim's loop: ``design``'s recurrence on ``plant``'s CARIMA model."""
    on_plant = dataclasses.replace(design, A=plant.A, B=plant.B, d=plant.d)
    return linear_sim.simulate(on_plant, reference, preview=True).theta


def test_feedback_and_steady_state_are_kept(designs):
    feedback, _, matched = designs
    assert np.sum(matched.ke) == pytest.approx(feedback.ke_sum, rel=1e-9)
    assert matched.ke_sum == feedback.ke_sum
    np.testing.assert_array_equal(matched.c_dy, feedback.c_dy)
    np.testing.assert_array_equal(matched.r, feedback.r)
    assert not np.allclose(matched.ke, feedback.ke)      # the preview did change


def test_superposition_matches_a_sample_by_sample_loop(designs):
    feedback, told, matched = designs
    w = linear_sim.pulse_reference(feedback.Ts)
    h, _ = preview._injection_response(matched, told, len(w))
    fit_view = preview._columns(h, w, matched.N1, matched.N2) @ matched.ke
    independent = _closed_loop(matched, told, w)
    scale = np.max(np.abs(w))
    assert np.max(np.abs(fit_view - independent)) <= 1e-9 * scale


def test_matched_preview_tracks_the_told_load_better(designs):
    # on the told model, the matched weights track the paper's chirp closer than the feedback
    # design's own preview (designed for the heavier load); their step overshoot stays within the
    # cheap-control GPC's own (5.9 % in its linear design with preview, docs/design-notes.md
    # section 9) plus the share the chirp's weight in the fit takes
    feedback, told, matched = designs
    refs = preview.training_references(feedback.Ts, 0.0)
    chirp = refs[1][0]
    rms = lambda d: math.sqrt(float(np.mean((_closed_loop(d, told, chirp) - chirp) ** 2)))   # noqa: E731
    assert rms(matched) < 0.7 * rms(feedback)
    step = linear_sim.pulse_reference(feedback.Ts)
    peak = lambda d: float(np.max(_closed_loop(d, told, step)) / np.max(step) - 1.0)       # noqa: E731
    assert peak(matched) < 0.08


def test_matched_preview_weights_have_no_kick_pairs(designs):
    # A pair of neighbouring weights (k, -k) adds a one-GPC-sample pulse of k times a reference step to
    # dp_ref while the step passes that point of the horizon, ahead of the edge. The fit's training
    # references start at rest for longer than the horizon, so no weight is left free to take such a
    # pair; with the former 0.2 s lead-in (shorter than N2 Ts = 0.25 s) ke[39], ke[40] were
    # +-0.38 ke_sum (docs/design-notes.md, section 9, rung 17). 0.1 ke_sum is about a 1 V valve jump.
    _, _, matched = designs
    steps = np.abs(np.diff(np.asarray(matched.ke))) / matched.ke_sum
    assert float(np.max(steps)) <= 0.1
