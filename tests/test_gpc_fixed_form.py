"""The fixed-coefficient GPC forms (R, S, T and the safe form the firmware runs)."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.synthesis import cascade, gpc
from pneucascade.synthesis.gpc import FixedLaw
from pneucascade.synthesis.linear_sim import pulse_reference, simulate
from tests.conftest import CONFIGS


@pytest.fixture(scope="module")
def design() -> gpc.GpcDesign:
    cfg = load_config(CONFIGS / "paper_published.toml")
    h = cfg.controller.hinf
    model = cascade.position_model(cfg, SimpleNamespace(num=np.array(h.published_num),
                                                        den=np.array(h.published_den), source=h.source))
    return gpc.design_gpc(model, cfg.controller.gpc)


def test_cancellation_ratio_of_the_naive_form(design):
    # ../shared/NOTES.md: sum |s_i| / T is about 1.9e3 for the paper's model
    assert np.sum(np.abs(design.S)) / design.T[0] == pytest.approx(1.9e3, rel=0.05)
    # S(1) = T(1) = sum K because every F_j(1) = 1 (eq. 29 at z = 1)
    assert np.sum(design.S) == pytest.approx(np.sum(design.K), rel=1e-9)


@pytest.mark.parametrize("form", ["safe", "naive"])
@pytest.mark.parametrize("preview", [False, True])
def test_fixed_forms_equal_K_times_w_minus_f(design, form, preview):
    # independent: "direct" computes du = K (w - f) from the free response of eq. (34) each step
    w = 0.3 + pulse_reference(design.Ts, hold_s=0.6)
    ref = simulate(design, w, controller="direct", preview=preview, theta0=0.3)
    got = simulate(design, w, controller=form, preview=preview, theta0=0.3)
    scale = np.max(np.abs(ref.yref))
    assert scale > 1e4   # Pa: the pulse really drives the loop
    np.testing.assert_allclose(got.yref, ref.yref, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(got.theta, ref.theta, rtol=0, atol=1e-9 * np.max(np.abs(ref.theta)))


def test_float32_error_of_the_safe_form_is_bounded_and_naive_is_worse(design):
    # Long run: 8 pulses of +/-15 deg (16.8 s, 3368 samples) around 0.5 rad; plant in float64,
    # controller in float32 vs the same controller in float64.
    w = 0.5 + np.tile(pulse_reference(design.Ts), 8)
    err = {}
    for form in ("safe", "naive"):
        r64 = simulate(design, w, controller=form, theta0=0.5)
        r32 = simulate(design, w, controller=form, dtype=np.float32, theta0=0.5)
        err[form] = (np.max(np.abs(r32.theta - r64.theta)),
                     np.max(np.abs(r32.yref - r64.yref)) / np.max(np.abs(r64.yref)))
    # measured: safe 1.8e-5 deg and 1.7e-5 relative; the encoder quantum is 1.8e-2 deg
    assert err["safe"][0] < math.radians(1e-4)
    assert err["safe"][1] < 1e-4
    # measured: naive 2.2e-3 deg, about 100x the safe form
    assert err["naive"][0] > 10 * err["safe"][0]


def test_safe_form_rests_exactly_in_float32(design):
    # At rest on the set-point every safe-form input is exactly zero, so yref cannot drift;
    # the naive form multiplies S (entries ~1e5 N/m) by the absolute position and does drift.
    theta = np.float32(0.7)
    outs = {}
    for form in ("safe", "naive"):
        law = FixedLaw(design, form=form, dtype=np.float32, theta0=float(theta), yref0=1234.5)
        outs[form] = np.array([law.step(float(theta), float(theta)) for _ in range(400)])
    assert np.all(outs["safe"] == np.float32(1234.5))
    assert np.max(np.abs(outs["naive"] - 1234.5)) > 0.0


def test_safe_coefficients_are_folded_into_SI_and_described(design):
    fold = design.y_scale / design.u_scale          # (m/rad) / (N/Pa)
    np.testing.assert_allclose(design.ke, design.K * fold, rtol=1e-15)
    assert design.ke_sum == pytest.approx(np.sum(design.K) * fold, rel=1e-12)
    # Stilde of S(z^-1) = S(1) + (1 - z^-1) Stilde(z^-1), rebuilt by polynomial multiplication
    stilde = design.c_dy / fold
    rebuilt = np.convolve([1.0, -1.0], stilde)
    rebuilt[0] += np.sum(design.S)
    np.testing.assert_allclose(rebuilt, design.S, rtol=0, atol=1e-9 * np.max(np.abs(design.S)))
    np.testing.assert_allclose(design.r, design.R[1:], rtol=0, atol=0)
    blob = json.loads(json.dumps(design.to_json()))
    for key in ("Ts", "N1", "N2", "Nu", "lambda", "delta", "d", "A", "B", "K", "R", "S", "T", "safe", "scales"):
        assert key in blob
    assert blob["A"][0] == 1.0 and len(blob["K"]) == design.N2 - design.N1 + 1
    assert set(blob["safe"]) >= {"ke", "ke_sum", "c_dy", "r", "recurrence"}
    assert "sum|s_i|/T" in design.summary()
