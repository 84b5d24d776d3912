"""The named experiments of the paper's section IV, as plain data.

A :class:`Scenario` is a reference trajectory of the arm angle (sampled at the controller rate),
a schedule of mass added at the arm tip, and the config overrides it needs: design overrides
(``controller.*``, which need a fresh synthesis and generation) and plant overrides
(``plant.*``, which change only the simulated plant).

Angles are in rad of the load coordinate (the arm angle ``theta = s / r``). For a linear axis the
same trajectories are used as ``s = r theta`` so that the metrics in degrees stay comparable.

The figures are not printed in numbers, so the timings below are our reading of them:

* ``pulse`` (Fig. 6): 0 -> +15 deg at 0.5 s, back to 0 at 2.5 s, -15 deg at 4.5 s, 0 at 6.5 s; the
  paper quotes a steady-state error for both the positive and the negative case.
* ``high-gain-step`` (Figs. 7-8): a +15 deg step with the inner poles at -450 rad/s (disk of
  radius 15 rad/s centred at -450 rad/s). Discretised at 5 ms those poles give an unstable
  inner loop (|z| = 1.17, refused by synthesis), so the inner loop runs at 1 ms here.
* ``load-step`` (Fig. 9): a +15 deg step at 0.5 s, then 5 kg at the arm tip at t = 5 s.
* ``chirp`` (Fig. 10): 15 deg amplitude, 0.2 Hz to 2 Hz linear sweep over 10 s.
* ``unmodeled-mass`` (Fig. 11): the chirp with 4 kg at the tip that the design does not know.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pneucascade.errors import UserError

DEG = math.pi / 180.0


class UnknownScenarioError(UserError):
    """The scenario name is not one of :data:`SCENARIO_NAMES`."""


@dataclass(frozen=True)
class Scenario:
    """One experiment.

    Attributes
    ----------
    name : str
    figure : str
        The paper's figure it reproduces.
    duration_s : float
    steps : tuple of (time_s, angle_rad)
        A piecewise-constant reference: the angle from each time on (starts at 0 rad at t = 0).
    chirp : tuple (start_s, amplitude_rad, f0_Hz, f1_Hz, sweep_s) or None
        A linear chirp ``A sin(2 pi (f0 tau + (f1 - f0) tau^2 / (2 T)))``, tau = t - start, added
        to the steps (it ends at ``start + sweep``).
    tip_mass_events : tuple of (time_s, mass_kg)
        Mass added at the arm tip from each time on, unknown to the controller.
    design_overrides : tuple of str
        ``--set`` style overrides that change the controller design (fresh generation).
    """

    name: str
    figure: str
    description: str
    duration_s: float
    steps: tuple[tuple[float, float], ...] = ()
    chirp: tuple[float, float, float, float, float] | None = None
    tip_mass_events: tuple[tuple[float, float], ...] = ()
    design_overrides: tuple[str, ...] = ()

    def reference(self, t: np.ndarray) -> np.ndarray:
        """The angle reference [rad] at times ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        r = np.zeros_like(t)
        for t0, angle in self.steps:
            r = np.where(t >= t0 - 1e-12, angle, r)
        if self.chirp is not None:
            start, amp, f0, f1, sweep = self.chirp
            tau = np.clip(t - start, 0.0, sweep)
            phase = 2 * math.pi * (f0 * tau + (f1 - f0) * tau**2 / (2 * sweep))
            r = r + np.where((t >= start) & (t <= start + sweep), amp * np.sin(phase), 0.0)
        return r

    def reference_derivatives(self, t: np.ndarray) -> np.ndarray:
        """First, second and third time derivatives of the reference, shape (3, len(t)).

        The steps contribute nothing (a set-point change is not differentiated); the chirp is
        differentiated analytically. Units rad/s, rad/s^2, rad/s^3.
        """
        t = np.asarray(t, dtype=float)
        out = np.zeros((3, t.size))
        if self.chirp is None:
            return out
        start, amp, f0, f1, sweep = self.chirp
        on = (t >= start) & (t <= start + sweep)
        tau = np.clip(t - start, 0.0, sweep)
        c = (f1 - f0) / sweep
        ph = 2 * math.pi * (f0 * tau + c * tau**2 / 2)
        w = 2 * math.pi * (f0 + c * tau)          # d phase / dt
        dw = 2 * math.pi * c                       # d w / dt
        s, co = np.sin(ph), np.cos(ph)
        out[0] = amp * co * w
        out[1] = amp * (-s * w**2 + co * dw)
        out[2] = amp * (-co * w**3 - 3 * s * w * dw)
        return out * on

    def tip_mass(self, t: float) -> float:
        """Mass [kg] added at the arm tip at time ``t`` [s] by the scenario."""
        return sum(m for t0, m in self.tip_mass_events if t >= t0 - 1e-12)

    def edges(self) -> list[tuple[float, float, float]]:
        """The set-point changes (time_s, from_rad, to_rad), for the step metrics."""
        out, prev = [], 0.0
        for t0, angle in self.steps:
            if angle != prev:
                out.append((t0, prev, angle))
            prev = angle
        return out

    def plateau_starts(self) -> list[float]:
        """Times [s] from which the reference stays constant (after an edge or the chirp)."""
        starts = [t0 for t0, _, _ in self.edges()]
        if self.chirp is not None:
            starts.append(self.chirp[0] + self.chirp[4])
        return sorted(starts)


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("pulse", "Fig. 6", "+15 deg then -15 deg pulses of 2 s", 8.5,
             steps=((0.5, 15 * DEG), (2.5, 0.0), (4.5, -15 * DEG), (6.5, 0.0))),
    Scenario("high-gain-step", "Figs. 7-8", "+15 deg step, inner poles at -450 rad/s", 3.0,
             steps=((0.5, 15 * DEG),),
             design_overrides=('controller.hinf.region=[{kind="disk", center=-450.0, radius=15.0}]',
                               "controller.inner_sample_time_s=0.001")),
    Scenario("load-step", "Fig. 9", "+15 deg step, 5 kg added at the tip at t = 5 s", 8.0,
             steps=((0.5, 15 * DEG),), tip_mass_events=((5.0, 5.0),)),
    Scenario("chirp", "Fig. 10", "15 deg chirp, 0.2 to 2 Hz in 10 s", 12.0,
             chirp=(0.5, 15 * DEG, 0.2, 2.0, 10.0)),
    Scenario("unmodeled-mass", "Fig. 11", "the chirp with 4 kg at the tip, unknown to the design", 12.0,
             chirp=(0.5, 15 * DEG, 0.2, 2.0, 10.0), tip_mass_events=((0.0, 4.0),)),
)}

SCENARIO_NAMES: tuple[str, ...] = tuple(SCENARIOS)


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; raises :class:`UnknownScenarioError` otherwise."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise UnknownScenarioError(f"unknown scenario {name!r} (choose from {', '.join(SCENARIO_NAMES)})") from None
