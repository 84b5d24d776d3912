"""H-infinity anti-windup of NAME_step, against a no-hold counter-example (issue 17).

The plant is "stuck": position 0, p1 = p2 = 3e5 Pa, a set-point far away. The GPC ramps dp_ref
until the valve saturates; from then on its own anti-windup holds dp_ref, so the H-infinity
error ``e = y - dp_ref`` is constant (y = p1 - p2 = 0 here; no friction feedforward for a
constant reference). Without the hold the H-infinity state would obey ``x+ = Ad x + Bd e`` and
converge to ``x* = (I - Ad)^-1 Bd e`` (analytic fixed point), moving ``u_aux`` further into the
saturation: that is the counter-example computed here in numpy, independently of the code under
test. With the hold (docs/firmware.md, step 8) the state stays where saturation began.

Checked for the generated C (double build, through codegen/ctypes_binding.py) and for the
float64 reference (codegen/reference.py), at both rails.
"""

from __future__ import annotations

import numpy as np
import pytest

from pneucascade.codegen import build
from tests.support import harness
from pneucascade.codegen.ctypes_binding import Controller
from pneucascade.codegen.reference import ReferenceController
from pneucascade.codegen.spec import STATUS_SATURATED

from conftest import CONFIGS, require_tool

P_STUCK = 3e5          # Pa, both chambers
STEPS = 400            # calls: saturation is reached after about 50 (measured), then 350 more


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    require_tool("gcc")
    tmp = tmp_path_factory.mktemp("antiwindup")
    p = harness.prepare(CONFIGS / "paper_rodless.toml", tmp / "gen", ("codegen.precision=double",))
    lib = build.build_shared_library(p.gen_dir, "double", tmp / "lib")
    return p, lib


class _C:
    """The C controller with the (state, output) view this test needs."""

    def __init__(self, p, lib):
        self.c = Controller.from_dir(p.gen_dir, lib, "double")

    def step(self, target):
        v, dp, ua, st = self.c.step(0.0, P_STUCK, P_STUCK, target)
        return np.array(self.c.state.hinf_x[:], dtype=float), dp, ua, st


class _Ref:
    def __init__(self, p, lib):
        self.r = ReferenceController(p.spec, p.plant)

    def step(self, target):
        out = self.r.step(0.0, P_STUCK, P_STUCK, target)
        return np.array(self.r.hinf_x, dtype=float), out.dp_ref, out.u_aux, out.status


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["upper-rail", "lower-rail"])
@pytest.mark.parametrize("impl", [_C, _Ref], ids=["generated-c", "reference"])
def test_hinf_state_held_against_no_hold_counter_example(prepared, impl, sign):
    p, lib = prepared
    sp = p.spec
    ad, bd, cd = np.array(sp.hinf_ad, float), np.array(sp.hinf_bd, float), np.array(sp.hinf_cd, float)
    f2 = float(p.plant.gain(0.0, P_STUCK, P_STUCK))
    assert f2 > 0   # the model's own gain: u grows with u_aux here
    assert np.max(np.abs(np.linalg.eigvals(ad))) < 1   # so the no-hold recursion has a fixed point
    ctl = impl(p, lib)
    target = sign * 0.02 * sp.position_limit
    xs, dps, uas, sts = [], [], [], []
    for _ in range(STEPS):
        x, dp, ua, st = ctl.step(target)
        xs.append(x), dps.append(dp), uas.append(ua), sts.append(st)
    sat = [bool(s & STATUS_SATURATED) for s in sts]
    k0 = sat.index(True)                     # first saturated call
    assert all(sat[k0 + 5:]), "the stuck plant must stay saturated"
    assert k0 < STEPS - 300
    e = -dps[-1]                             # e = y - dp_ref, y = p1 - p2 = 0
    assert dps[-1] == dps[k0 + 5]            # GPC anti-windup: dp_ref held, so e is constant
    x_star = np.linalg.solve(np.eye(len(bd)) - ad, bd * e)        # analytic no-hold fixed point
    # no-hold counter-example from the state at saturation: x+ = Ad x + Bd e, in numpy
    x_nohold = xs[k0 + 5].copy()
    for _ in range(STEPS - (k0 + 6)):
        x_nohold = ad @ x_nohold + bd * e
    push = sign * float(cd @ (x_nohold - xs[k0 + 5])) * f2
    assert np.allclose(x_nohold, x_star, rtol=1e-6), "the counter-example has converged to x*"
    assert push > 0, "the counter-example winds up: its state pushes u further into the rail"
    windup = float(np.abs(cd @ (x_star - xs[k0 + 5])))
    assert windup > 1e3, f"too little windup to tell the two apart ({windup:.3g} Pa/s)"
    # the controller: while saturated, no state move pushes u further out ...
    for k in range(k0, STEPS - 1):
        assert sign * float(cd @ (xs[k + 1] - xs[k])) * f2 <= 0.0, k
    # ... so it ends where saturation began, far from the counter-example's wound-up state
    assert float(np.abs(cd @ (xs[-1] - x_nohold))) > 0.9 * windup
    assert float(np.abs(cd @ (xs[-1] - xs[k0 + 5]))) == 0.0

