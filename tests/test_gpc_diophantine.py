"""Diophantine recursion (paper eqs. 29-31) and the prediction matrices of eq. (33)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import lfilter

from pneucascade.synthesis.gpc import diophantine, prediction_matrices

# ZOH model of the paper's cascade with the corrected eq. (45) (see test_cascade_paper.py)
A_PAPER = np.array([1.0, -2.43996003, 1.92881898, -0.53775787, 0.04889892])
B_PAPER = np.array([4.63e-7, 1.3016e-6, -1.9863e-10, -4.3098e-8])


def _check_identity(A: np.ndarray, N: int) -> None:
    E, F = diophantine(A, N)
    at = np.convolve([1.0, -1.0], A)
    for j in range(1, N + 1):
        e, f = E[j - 1], F[j - 1]
        assert len(e) == j and len(f) == len(A)
        # eq. (29), multiplied out directly: E_j Atilde + z^-j F_j == 1
        lhs = np.convolve(e, at)
        lhs[j:j + len(f)] += f
        ref = np.zeros_like(lhs)
        ref[0] = 1.0
        scale = max(1.0, np.max(np.abs(f)), np.max(np.abs(e)))
        np.testing.assert_allclose(lhs, ref, rtol=0, atol=1e-12 * scale, err_msg=f"j = {j}")
        # every F_j(1) = 1 (eq. 29 at z = 1, where Atilde vanishes)
        assert np.sum(f) == pytest.approx(1.0, abs=1e-10 * scale)


def test_identity_every_j_paper_model():
    _check_identity(A_PAPER, 60)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-0.95, 0.95), min_size=1, max_size=4), st.integers(1, 30))
def test_identity_every_j_random_stable_models(roots, N):
    _check_identity(np.real(np.poly(roots)), N)


def test_E_is_the_series_of_one_over_Atilde():
    # independent: the impulse response of 1 / Atilde (scipy lfilter) truncated to j terms
    E, _ = diophantine(A_PAPER, 30)
    imp = np.zeros(30)
    imp[0] = 1.0
    series = lfilter([1.0], np.convolve([1.0, -1.0], A_PAPER), imp)
    for j in range(1, 31):
        np.testing.assert_allclose(E[j - 1], series[:j], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("d, N1, N2, Nu", [(0, 1, 50, 50), (0, 3, 20, 5), (2, 1, 15, 4), (1, 2, 12, 12)])
def test_G_is_the_step_response_and_predictions_are_exact(d, N1, N2, Nu):
    G, Fm, Gp = prediction_matrices(A_PAPER, B_PAPER, d, N1, N2, Nu)
    # independent: step response of z^-(d+1) B / A by lfilter; G[r, m] = step(j - d - 1 - m)
    n = N2 + 2
    step = lfilter(np.concatenate([np.zeros(d + 1), B_PAPER]), A_PAPER, np.ones(n))
    for r, j in enumerate(range(N1, N2 + 1)):
        for m in range(Nu):
            k = j - m            # samples from the move du(t+m) to the prediction y(t+j)
            expected = step[k] if k >= 0 else 0.0
            assert G[r, m] == pytest.approx(expected, rel=1e-9, abs=1e-20)
    # independent: simulate the model from random past data and random future moves; the
    # stacked predictor G u + Fm y_past + Gp du_past must give the simulated outputs
    rng = np.random.default_rng(1)
    past, fut = 30, N2 + 1
    du = np.concatenate([rng.normal(size=past), np.zeros(fut)])
    du[past:past + Nu] = rng.normal(size=Nu)
    u = np.cumsum(du)
    y = lfilter(np.concatenate([np.zeros(d + 1), B_PAPER]), A_PAPER, u)
    t = past  # "now": y(t) known, du(t) is the first free move
    na, nr = len(A_PAPER) - 1, len(B_PAPER) - 1 + d
    y_past = y[t - np.arange(na + 1)]
    du_past = du[t - 1 - np.arange(nr)]
    # u before the window starts at zero, so the model's history is the whole record: exact
    pred = G @ du[t:t + Nu] + Fm @ y_past + Gp @ du_past
    np.testing.assert_allclose(pred, y[t + np.arange(N1, N2 + 1)], rtol=1e-9, atol=1e-9 * np.max(np.abs(y)))
