#!/usr/bin/env python3
"""Measurement behind docs/design-notes.md, section 9 ("an inner loop that sees the spool and the
delay"): the inner generalized plant augmented with the valve's spool (second order, 90 Hz,
damping 0.7, from configs/paper_rodless.toml) and a first-order Pade approximant of the one-sample
computation delay, synthesised with ``pneucascade.synthesis.hinfsyn`` for the balanced weights at
omega_w = w / sqrt(2), discretised (Tustin, 1 ms), and checked on the sampled loop with the exact
one-sample delay (python-control margins).

    .venv/bin/python benchmarks/augmented_inner_plant.py
"""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import control
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pneucascade.config import load_config  # noqa: E402
from pneucascade.synthesis import hinfsyn  # noqa: E402
from pneucascade.synthesis.discretize import discretize  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def augmented_plant(wn: float, zeta: float, tau: float, wb: float, wu: float) -> control.StateSpace:
    """States [y, x_v, dx_v/dt, pade]; w = (b, v); e = (-y, wu u); measured y + v.
    u (the commanded dy/dt) -> Pade (1 - s tau/2)/(1 + s tau/2) -> spool wn^2/(s^2 + 2 zeta wn s + wn^2)
    -> integrator -> y; the disturbance b enters dy/dt with weight wb."""
    a = 2.0 / tau
    A = np.zeros((4, 4))
    B = np.zeros((4, 3))
    A[0, 1], B[0, 0] = 1.0, wb
    A[1, 2] = 1.0
    A[2, 1], A[2, 2], A[2, 3], B[2, 2] = -wn**2, -2 * zeta * wn, 2 * wn**2, -wn**2   # Pade output 2 d - u
    A[3, 3], B[3, 2] = -a, a
    C = np.array([[-1.0, 0, 0, 0], [0, 0, 0, 0], [1.0, 0, 0, 0]])
    D = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, wu], [0.0, 1.0, 0.0]])
    return control.ss(A, B, C, D)


def sampled_margins(Ad, Bd, Cd, Dd, wn: float, zeta: float, ts: float) -> tuple[float, float, float]:
    """(phase margin [deg], crossover [rad/s], largest closed-loop |z|) with the exact one-sample delay."""
    plant = control.c2d(control.ss(control.tf([wn**2], [1.0, 2 * zeta * wn, wn**2, 0.0])), ts, "zoh")
    loop = control.ss(Ad, Bd, Cd, Dd, ts) * control.tf([1.0], [1.0, 0.0], ts) * plant   # u = K y
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, pm, _, wc = control.margin(-loop)
    return pm, wc, float(np.max(np.abs(control.poles(control.feedback(loop, 1, sign=1)))))


def main() -> int:
    cfg = load_config(REPO / "configs" / "paper_rodless.toml")
    wn, zeta = 2 * math.pi * cfg.valve.spool_bandwidth_Hz, cfg.valve.spool_damping_ratio
    ts = cfg.controller.inner_sample_time_s
    print("omega_w*sqrt(2) [rad/s] | gamma | slowest closed-loop poles [rad/s] | PM [deg] at [rad/s] | max |z|")
    for w in (150.0, 250.0, 350.0, 450.0):
        wb = w / math.sqrt(2)
        K, _, gamma, info = hinfsyn(augmented_plant(wn, zeta, ts, wb, 1.0 / wb), 1, 1)
        Ad, Bd, Cd, Dd = discretize(np.asarray(K.A), np.asarray(K.B), np.asarray(K.C), np.asarray(K.D), ts, "tustin", 0.0)
        pm, wc, rho = sampled_margins(Ad, Bd, Cd, Dd, wn, zeta, ts)
        slow = sorted(info["poles"], key=abs)[:3]
        print(f"{w:6.0f} | {gamma:.3f} | " + ", ".join(f"{p.real:.0f}{p.imag:+.0f}j" for p in slow)
              + f" | {pm:.1f} at {wc:.0f} | {rho:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
