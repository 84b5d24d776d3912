"""Discretisation of the inner-loop controller and the discrete closed loop.

The controller runs at the inner sample time ``Ts`` [s]. Two methods:

* ``"tustin"``: bilinear ``s = c (z - 1)/(z + 1)`` with prewarping, ``c = w0 / tan(w0 Ts / 2)``,
  so that the discrete frequency response equals the continuous one at ``w0`` [rad/s];
* ``"zoh"``: zero-order-hold equivalent of the controller.

The plant seen by the discrete controller is the zero-order-hold equivalent of the continuous
plant (for the inner loop, the integrator ``dy/dt = u_aux`` gives ``y[k+1] = y[k] + Ts u[k]``).
The controller's output ``u[k]`` uses ``y[k]`` of the same instant (``Dd`` feeds through).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from scipy.linalg import expm

from pneucascade.errors import InfeasibleError

Method = Literal["tustin", "zoh"]

# Prewarping needs w0 Ts / 2 < pi / 2; refuse to prewarp this close to the Nyquist frequency.
MAX_PREWARP_FRACTION_OF_NYQUIST = 0.95


def zoh(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, Ts: float
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Zero-order-hold equivalent at ``Ts`` [s]: ``Ad = e^(A Ts)``, ``Bd = int_0^Ts e^(A t) dt B``."""
    n, m = A.shape[0], B.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    E = expm(block * Ts)
    return E[:n, :n], E[:n, n:], C.copy(), D.copy()


def tustin(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, Ts: float, prewarp_rad_s: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bilinear equivalent at ``Ts`` [s], prewarped at ``prewarp_rad_s`` [rad/s] (0: none).

    Raises InfeasibleError when ``prewarp_rad_s`` is at or above 95 % of the Nyquist frequency.
    """
    nyquist = math.pi / Ts
    if prewarp_rad_s >= MAX_PREWARP_FRACTION_OF_NYQUIST * nyquist:
        raise InfeasibleError(f"inner-loop crossover {prewarp_rad_s:.4g} rad/s is too close to the inner Nyquist "
                              f"frequency {nyquist:.4g} rad/s for Tustin; shorten controller.inner_sample_time_s "
                              "or move controller.hinf.region closer to the origin")
    c = prewarp_rad_s / math.tan(prewarp_rad_s * Ts / 2.0) if prewarp_rad_s > 0.0 else 2.0 / Ts
    n = A.shape[0]
    inv = np.linalg.inv(np.eye(n) - A / c)
    Ad = inv @ (np.eye(n) + A / c)
    Bd = (2.0 / c) * inv @ B
    Cd = C @ inv
    Dd = D + C @ inv @ B / c
    return Ad, Bd, Cd, Dd


def discretize(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, Ts: float, method: Method,
               prewarp_rad_s: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Discrete controller ``(Ad, Bd, Cd, Dd)`` at ``Ts`` [s] by ``method``."""
    if method == "zoh":
        return zoh(A, B, C, D, Ts)
    return tustin(A, B, C, D, Ts, prewarp_rad_s)


def discrete_closed_loop_poles(plant_A: np.ndarray, plant_B: np.ndarray, plant_C: np.ndarray,
                               Ad: np.ndarray, Bd: np.ndarray, Cd: np.ndarray, Dd: np.ndarray, Ts: float
                               ) -> np.ndarray:
    """Poles (z-plane) of the ZOH-discretised plant ``(A, B, C)`` under ``u[k] = Cd xK[k] + Dd y[k]``."""
    Ap, Bp, Cp, _ = zoh(plant_A, plant_B, plant_C, np.zeros((plant_C.shape[0], plant_B.shape[1])), Ts)
    A_cl = np.block([[Ap + Bp @ Dd @ Cp, Bp @ Cd], [Bd @ Cp, Ad]])
    return np.linalg.eigvals(A_cl)
