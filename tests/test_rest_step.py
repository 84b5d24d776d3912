"""The rest-step split of the GPC (docs/firmware.md "The rest-step split"), generated C (double
build, codegen/ctypes_binding.py) and the Python reference: after a quiet spell at rest, a
position step of two encoder counts reaches the GPC as one count on that update, the other on the
next. Reference for the numbers: the same controller's answer to a one-count step (the GPC is
linear in the increments, and one count is never split), so no expected value is hard-coded.
"""

from __future__ import annotations

import pytest

from pneucascade.codegen import build
from pneucascade.codegen.ctypes_binding import Controller
from pneucascade.codegen.reference import ReferenceController
from pneucascade.codegen.spec import STATUS_GPC_RAN, STATUS_SATURATED
from tests.support import harness

from conftest import CONFIGS, require_tool

P = 3e5        # Pa, both chambers: y = 0, the inner reference seeded at 0
QUIET = 40     # calls at rest before the step (8 GPC updates, more than REST_N = 4)


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    require_tool("gcc")
    tmp = tmp_path_factory.mktemp("reststep")
    p = harness.prepare(CONFIGS / "paper_rodless.toml", tmp / "gen", ("codegen.precision=double",))
    return p, build.build_shared_library(p.gen_dir, "double", tmp / "lib")


def _run(p, lib, impl: str, counts: int, quiet: bool = True) -> list[tuple[float, int]]:
    """dp_ref and status of every call: at rest, then a step of ``counts`` counts on a GPC call
    (not quiet: one count 10 calls before it), then held."""
    q = p.spec.plausibility.plaus_enc_q
    ctl = Controller.from_dir(p.gen_dir, lib, "double") if impl == "c" else ReferenceController(p.spec, p.plant)
    ctl.reset(0.0)
    out = []
    for k in range(QUIET + 15):
        theta = (counts * q if k >= QUIET else 0.0) + (q if not quiet and k >= QUIET - 10 else 0.0)
        o = ctl.step(theta, P, P, 0.0)
        out.append((o[1], o[3]) if impl == "c" else (o.dp_ref, o.status))
    return out


@pytest.mark.parametrize("impl", ["c", "reference"])
def test_a_two_count_step_after_rest_reaches_the_gpc_one_count_at_a_time(prepared, impl):
    p, lib = prepared
    assert p.spec.plausibility.plaus_enc_q > 0 and p.spec.plausibility.plaus_rest_n < QUIET // 5
    one, two = _run(p, lib, impl, 1), _run(p, lib, impl, 2)
    assert all(st & STATUS_GPC_RAN for _, st in (one[QUIET], two[QUIET], one[QUIET + 5]))
    assert not any(st & STATUS_SATURATED for _, st in one + two)
    d1 = one[QUIET][0] - one[QUIET - 1][0]
    assert abs(d1) > 1e3                                # a count moves dp_ref (Pa)
    assert two[QUIET][0] - two[QUIET - 1][0] == pytest.approx(d1, rel=1e-9)   # split: one count now
    assert two[QUIET + 5][0] != pytest.approx(one[QUIET + 5][0], rel=1e-6)    # the other one next
    # not quiet before (a count 10 calls earlier): no split, the GPC's linear answer: the second
    # count adds what one count from rest gives
    a, b = _run(p, lib, impl, 1, quiet=False), _run(p, lib, impl, 2, quiet=False)
    da, db = a[QUIET][0] - a[QUIET - 1][0], b[QUIET][0] - b[QUIET - 1][0]
    assert db - da == pytest.approx(d1, rel=1e-6)
