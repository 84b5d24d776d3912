"""Discretisation of the inner-loop controller, checked against python-control and scipy."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.signal import cont2discrete

from pneucascade.config import load_config
from pneucascade.errors import InfeasibleError
from pneucascade.synthesis import discretize as disc
from pneucascade.synthesis import hinf

from conftest import CONFIGS

# A first-order controller of the paper's form (40), as designed for the shipped config.
A, B, C, D = np.array([[-302.3]]), np.array([[1.0]]), np.array([[-89860.0 + 296.5 * 302.3]]), np.array([[-296.5]])
TS = 0.005


def _freq(Ad, Bd, Cd, Dd, z):
    return (Cd @ np.linalg.solve(z * np.eye(Ad.shape[0]) - Ad, Bd) + Dd)[0, 0]


def test_tustin_prewarp_matches_python_control():
    w0 = 296.9
    Ad, Bd, Cd, Dd = disc.tustin(A, B, C, D, TS, w0)
    # reference: control.sample_system with the same prewarp frequency
    ref = control.sample_system(control.ss(A, B, C, D), TS, method="tustin", prewarp_frequency=w0)
    for w in (1.0, 50.0, 296.9, 500.0):
        z = np.exp(1j * w * TS)
        assert np.isclose(_freq(Ad, Bd, Cd, Dd, z), _freq(ref.A, ref.B, ref.C, ref.D, z), rtol=1e-10)
    # prewarping: exact continuous response at w0
    z0 = np.exp(1j * w0 * TS)
    k_cont = (C @ np.linalg.solve(1j * w0 * np.eye(1) - A, B) + D)[0, 0]
    assert np.isclose(_freq(Ad, Bd, Cd, Dd, z0), k_cont, rtol=1e-12)


def test_zoh_matches_scipy():
    Ad, Bd, Cd, Dd = disc.zoh(A, B, C, D, TS)
    ref = cont2discrete((A, B, C, D), TS, method="zoh")   # reference: scipy
    for mine, theirs in zip((Ad, Bd, Cd, Dd), ref[:4]):
        np.testing.assert_allclose(mine, theirs, rtol=1e-12)


def test_discrete_closed_loop_poles_independent():
    Ad, Bd, Cd, Dd = disc.tustin(A, B, C, D, TS, 296.9)
    poles = disc.discrete_closed_loop_poles(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), Ad, Bd, Cd, Dd, TS)
    # reference: python-control, ZOH integrator Ts/(z - 1) in feedback with K(z), u = K (y - y_ref)
    P = control.tf([TS], [1.0, -1.0], TS)
    K = control.ss2tf(control.ss(Ad, Bd, Cd, Dd, TS))
    ref = control.poles(control.feedback(-P * K, 1))
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(ref), rtol=1e-9, atol=1e-12)


def test_prewarp_near_nyquist_refused():
    with pytest.raises(InfeasibleError, match="inner_sample_time_s"):
        disc.tustin(A, B, C, D, TS, 0.96 * math.pi / TS)


def _spec(*overrides: str):
    cfg = load_config(CONFIGS / "paper_rodless.toml", list(overrides))
    return cfg.controller.hinf, cfg.controller.inner_sample_time_s


def test_zoh_selectable_and_consistent():
    d = hinf.design_inner(*_spec('controller.hinf.discretization="zoh"'))
    assert d.method == "zoh" and d.prewarp_rad_s == 0.0
    np.testing.assert_allclose(d.Ad, np.exp(d.AK * d.sample_time_s), rtol=1e-12)
    np.testing.assert_allclose(d.Dd, d.DK)
    assert np.all(np.abs(d.discrete_poles) < 1.0)


def test_tustin_prewarp_at_crossover():
    d = hinf.design_inner(*_spec())
    w = d.prewarp_rad_s
    # the loop gain |K(jw)/(jw)| is 1 at the prewarp frequency (the crossover)
    k = np.polyval(d.num, 1j * w) / np.polyval(d.den, 1j * w)
    assert math.isclose(abs(k) / w, 1.0, rel_tol=1e-9)
    # discrete num/den reproduce (Ad, Bd, Cd, Dd)
    z = np.exp(0.3j)
    assert np.isclose(np.polyval(d.discrete_num, z) / np.polyval(d.discrete_den, z), _freq(d.Ad, d.Bd, d.Cd, d.Dd, z))


def test_inner_rate_multiple_moves_discrete_poles_towards_exp_sT():
    # At w Ts ~ 1.5 the discrete loop rings (a negative real pole); 5x faster it tracks e^(p Ts).
    # the paper's -300 disk and its weights (docs/design-notes.md, sections 2 and 5)
    paper = ('controller.hinf.region=[{kind="disk",center=-300.0,radius=15.0}]',
             "controller.hinf.weight_control=4.714045e-3", "controller.hinf.weight_disturbance=212.132034")
    slow = hinf.design_inner(*_spec(*paper, "controller.inner_sample_time_s=0.005"))
    fast = hinf.design_inner(*_spec(*paper, "controller.inner_sample_time_s=0.001"))
    assert min(slow.discrete_poles.real) < 0.0
    err_fast = np.max(np.abs(np.sort_complex(fast.discrete_poles) - np.sort_complex(np.exp(fast.poles * 0.001))))
    err_slow = np.max(np.abs(np.sort_complex(slow.discrete_poles) - np.sort_complex(np.exp(slow.poles * 0.005))))
    assert err_fast < 0.5 * err_slow


def test_high_gain_needs_faster_inner_loop():
    # Poles at -450 rad/s with the inner loop at 5 ms: ZOH integrator times gain ~440 gives
    # z = 1 - 440 * 0.005 = -1.2, unstable; the message says what to change.
    with pytest.raises(InfeasibleError, match="inner_sample_time_s") as err:
        hinf.design_inner(*_spec('controller.hinf.region=[{kind="disk",center=-450.0,radius=10.0}]',
                                 "controller.inner_sample_time_s=0.005"))
    assert "\n" not in str(err.value)
