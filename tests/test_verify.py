"""synthesis.verify.verify() rejects controllers that break its checks (issue 17).

Each case is a tiny closed loop whose H-infinity norm is known in closed form, so the expected
verdict does not depend on the code under test:

* first order: ``x' = -a x + w``, ``e = x``; with the controller disconnected, ``T_we = 1/(s + a)``
  and ``||T_we||_inf = 1/a`` at w = 0 (analytic);
* second order: ``T_we = wn^2 / (s^2 + 2 zeta wn s + wn^2)``, whose peak is
  ``1 / (2 zeta sqrt(1 - zeta^2))`` at ``wn sqrt(1 - 2 zeta^2)`` (analytic, zeta < 1/sqrt 2).

The controller is a one-state ``AK = -1`` with zero BK, CK, DK: it is stable, adds a pole at -1
and does not change ``T_we``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneucascade.synthesis.regions import Disk, HalfPlane
from pneucascade.synthesis.verify import (GAMMA_RTOL, RICCATI_RTOL, Controller, GeneralizedPlant,
                                          VerificationError, verify)

A_POLE = 2.0                      # rad/s
NORM_1 = 1.0 / A_POLE             # analytic: ||1/(s + a)||_inf = 1/a
ZETA, WN = 0.05, 100.0            # second order: peak 1/(2 zeta sqrt(1 - zeta^2)) = 10.0125...
NORM_2 = 1.0 / (2 * ZETA * math.sqrt(1 - ZETA**2))
W_PEAK_2 = WN * math.sqrt(1 - 2 * ZETA**2)

OPEN = Controller(AK=np.array([[-1.0]]), BK=np.zeros((1, 1)), CK=np.zeros((1, 1)), DK=np.zeros((1, 1)))


def _first_order() -> GeneralizedPlant:
    return GeneralizedPlant(A=np.array([[-A_POLE]]), B1=np.array([[1.0]]), B2=np.array([[1.0]]),
                            C1=np.array([[1.0]]), C2=np.array([[1.0]]), D11=np.zeros((1, 1)),
                            D12=np.zeros((1, 1)), D21=np.zeros((1, 1)))


def _second_order() -> GeneralizedPlant:
    A = np.array([[0.0, 1.0], [-WN**2, -2 * ZETA * WN]])
    return GeneralizedPlant(A=A, B1=np.array([[0.0], [WN**2]]), B2=np.array([[0.0], [1.0]]),
                            C1=np.array([[1.0, 0.0]]), C2=np.array([[1.0, 0.0]]), D11=np.zeros((1, 1)),
                            D12=np.zeros((1, 1)), D21=np.zeros((1, 1)))


def _region() -> HalfPlane:
    """Re z < -0.5: holds every closed-loop pole here (-2, -1; -5 +- 99.9j, -1)."""
    return HalfPlane(0.5)   # alpha_ = 0.5: Re z < -0.5


def test_accepts_a_correct_claim():
    v = verify(_first_order(), OPEN, _region(), gamma_claimed=NORM_1 * (1 + GAMMA_RTOL / 2), w_scale=1.0,
               riccati=None)
    assert v.hinf_norm == pytest.approx(NORM_1, rel=1e-8)   # analytic 1/a
    assert v.sweep_norm == pytest.approx(NORM_1, rel=1e-8)
    v2 = verify(_second_order(), OPEN, _region(), gamma_claimed=NORM_2, w_scale=WN, riccati=None)
    assert v2.hinf_norm == pytest.approx(NORM_2, rel=1e-8)  # analytic resonance peak
    assert v2.peak_frequency == pytest.approx(W_PEAK_2, rel=1e-4)


@pytest.mark.parametrize("factor", [0.5, 1.0 - 1e-3, 1.0 / (1.0 + 3 * GAMMA_RTOL)],
                         ids=["half", "0.1%-low", "3x-tolerance"])
def test_rejects_a_controller_that_violates_gamma(factor):
    """The claimed gamma is below the analytic norm by more than GAMMA_RTOL: refused."""
    with pytest.raises(VerificationError, match="exceeds the LMI gamma"):
        verify(_first_order(), OPEN, _region(), gamma_claimed=NORM_1 * factor, w_scale=1.0, riccati=None)
    with pytest.raises(VerificationError, match="exceeds the LMI gamma"):
        verify(_second_order(), OPEN, _region(), gamma_claimed=NORM_2 * factor, w_scale=WN, riccati=None)


def test_rejects_when_ab13dd_and_the_sweep_disagree():
    """A resonance outside the sweep's band: w_scale = WN / 1e6 puts the grid's top, 1e5 w_scale,
    at 10 rad/s, a decade below the 100 rad/s peak. AB13DD finds the analytic peak 10.01; the sweep
    sees about |T(j10)| = 1.01 (analytic), so the two disagree and verify() must say so."""
    w = 10.0
    t_at_10 = WN**2 / abs(complex(WN**2 - w**2, 2 * ZETA * WN * w))   # analytic, 1.0101
    assert NORM_2 / t_at_10 > 5   # the disagreement is gross, not a tolerance question
    with pytest.raises(VerificationError, match="disagrees"):
        verify(_second_order(), OPEN, _region(), gamma_claimed=None, w_scale=WN / 1e6, riccati=None)


@pytest.mark.parametrize("riccati_factor", [2.0, 1.0 + 3 * RICCATI_RTOL], ids=["double", "3x-tolerance"])
def test_rejects_a_norm_below_the_riccati_bound(riccati_factor):
    """A Riccati optimum above the achieved norm is impossible (no controller beats the
    unconstrained optimum): verify() must refuse, with or without a claimed gamma."""
    with pytest.raises(VerificationError, match="below the Riccati optimum"):
        verify(_first_order(), OPEN, _region(), gamma_claimed=None, w_scale=1.0, riccati=NORM_1 * riccati_factor)
    with pytest.raises(VerificationError, match="below the Riccati optimum"):
        verify(_first_order(), OPEN, _region(), gamma_claimed=2 * NORM_1, w_scale=1.0,
               riccati=NORM_1 * riccati_factor)


def test_rejects_a_claimed_gamma_below_the_riccati_bound():
    """The norm respects both bounds, but the claimed LMI gamma is below the Riccati optimum:
    riccati (1 - RICCATI_RTOL) = (1 - 1e-5) / a sits just below the norm 1/a, and the claim
    1/(a (1 + GAMMA_RTOL/2)) passes the norm check but is below that bound."""
    riccati = NORM_1 * (1 - 1e-5) / (1 - RICCATI_RTOL)
    gamma = NORM_1 / (1 + GAMMA_RTOL / 2)
    assert gamma < riccati * (1 - RICCATI_RTOL) <= NORM_1 <= gamma * (1 + GAMMA_RTOL)
    with pytest.raises(VerificationError, match="LMI gamma .* below the Riccati optimum"):
        verify(_first_order(), OPEN, _region(), gamma_claimed=gamma, w_scale=1.0, riccati=riccati)
    # the same claim with a Riccati optimum 1 % lower passes: the check is not always-on
    verify(_first_order(), OPEN, _region(), gamma_claimed=gamma, w_scale=1.0, riccati=0.99 * NORM_1)


def test_rejects_a_pole_outside_the_region_and_instability():
    """A disk around -300 does not hold the poles at -2 and -1: outside; a plant pole at +2: unstable."""
    with pytest.raises(VerificationError, match="outside the"):
        verify(_first_order(), OPEN, Disk(center=-300.0, radius=15.0), gamma_claimed=None, w_scale=1.0, riccati=None)
    p = _first_order()
    unstable = GeneralizedPlant(**{**p.__dict__, "A": np.array([[A_POLE]])})
    with pytest.raises(VerificationError, match="unstable"):
        verify(unstable, OPEN, _region(), gamma_claimed=None, w_scale=1.0, riccati=None)
