"""The inner loop with what the design model leaves out: the 90 Hz spool and the one-sample
computation delay (docs/design-notes.md, section 9).

Independent of the synthesis: python-control builds the sampled loop from the config's spool
(second order, ``valve.spool_bandwidth_Hz``, ``valve.spool_damping_ratio``) in series with the
linearized integrator, ZOH at the inner sample time, one sample of delay, and the discrete
H-infinity controller of the design, and computes its margins.
"""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim.run import with_overrides
from pneucascade.synthesis import hinf

from conftest import CONFIGS


def loop_margins(cfg):
    d = hinf.design_inner(cfg.controller.hinf, cfg.controller.inner_sample_time_s)
    ts = cfg.controller.inner_sample_time_s
    wn, zeta = 2 * math.pi * cfg.valve.spool_bandwidth_Hz, cfg.valve.spool_damping_ratio
    plant = control.c2d(control.ss(control.tf([wn**2], [1.0, 2 * zeta * wn, wn**2, 0.0])), ts, "zoh")
    delay = control.tf([1.0], [1.0, 0.0], ts)
    k = control.ss(d.Ad, d.Bd, d.Cd, d.Dd, ts)
    loop = -k * delay * plant                  # u_aux = K (y - y_ref): K is negative (eq. 43)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _, wc = control.margin(loop)
    poles = control.poles(control.feedback(loop, 1))
    return pm, wc, float(np.max(np.abs(poles)))


@pytest.mark.parametrize("config", ["paper_rodless", "paper_double_acting"])
def test_shipped_inner_loop_keeps_its_margin_with_spool_and_delay(config):
    pm, wc, rho = loop_margins(load_config(CONFIGS / f"{config}.toml"))
    assert rho < 1.0
    assert pm > 45.0, (pm, wc)                 # measured 56 deg at 146 rad/s


def test_the_high_gain_disk_is_unstable_with_this_valve():
    # the high-gain-step scenario's disk at -450 rad/s: a negative phase margin, a pole outside
    # the unit circle, hence the rail-to-rail limit cycle its valve trace shows (measured -5 deg)
    cfg = with_overrides(load_config(CONFIGS / "paper_rodless.toml"),
                         ('controller.hinf.region=[{kind="disk",center=-450.0,radius=15.0}]',), "test")
    pm, _, rho = loop_margins(cfg)
    assert pm < 0.0 and rho > 1.0
    # and the paper's -300 disk, the first default, has only about 24 deg
    cfg300 = with_overrides(load_config(CONFIGS / "paper_rodless.toml"),
                            ('controller.hinf.region=[{kind="disk",center=-300.0,radius=15.0}]',), "test")
    assert loop_margins(cfg300)[0] < 30.0
