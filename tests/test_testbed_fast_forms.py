"""The faster testbed of issue 15 computes the same numbers as before, bit for bit.

* The "ordered" valve edge (one evaluation of the ISO 6358 law on max/min of the pressures, then
  signed) against the two-branch form the design uses, on a grid of pressure pairs that includes
  equal pressures, reversed flow, the choked, subsonic and laminar regions and the floor.
* The RK4 step built with CasADi's CSE against the same step written here without it, on random
  states of the shipped testbed, evaluated by CasADi's virtual machine.
* The rest states from the cached flow function against the old bisection on a fresh function,
  and the bisection written as one CasADi function against the same bisection as a Python loop.
The trajectories themselves: tests/test_cosim_plant.py (CVODES) and tests/test_cosim_cloop.py.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim.plant import plant_model, rk4_step_function
from pneucascade.model import valve

from conftest import CONFIGS

RODLESS = CONFIGS / "paper_rodless.toml"


def _edge_functions(cfg):
    a, b, c = ca.SX.sym("pa"), ca.SX.sym("pb"), ca.SX.sym("C")
    v, air = cfg.valve, cfg.air
    kw = dict(b=v.critical_pressure_ratio, r_lam=v.laminar_pressure_ratio, temperature_K=air.temperature_K,
              rho0_kg_per_m3=air.reference_density_kg_per_m3, T0_K=air.reference_temperature_K)
    return [ca.Function(f"q_{form}", [c, a, b], [valve.edge_mass_flow(c, a, b, form=form, **kw)])
            for form in ("branches", "ordered")]


def test_ordered_edge_equals_two_branches_bit_for_bit():
    cfg = load_config(RODLESS)
    branches, ordered = _edge_functions(cfg)
    p = np.r_[0.0, 0.5, 1.0, np.linspace(1e5, 7e5, 61), 1.0e5 * (1 + 1e-12), 6.99999e5]
    pa, pb = np.meshgrid(p, p)
    C = 2.4e-8   # m^3/(s Pa), the order of the MPYE-5 sonic conductance
    q1 = np.asarray(branches(C, pa.ravel(), pb.ravel())).ravel()
    q2 = np.asarray(ordered(C, pa.ravel(), pb.ravel())).ravel()
    assert np.array_equal(q1, q2)
    assert np.any(q1 > 0) and np.any(q1 < 0) and np.any(q1 == 0)      # both directions and the ties
    # choked (ratio <= b), subsonic and laminar (ratio near 1) all present in the grid
    ratio = np.minimum(pa, pb).ravel() / np.maximum(np.maximum(pa, pb).ravel(), 1.0)
    b, r_lam = cfg.valve.critical_pressure_ratio, cfg.valve.laminar_pressure_ratio
    assert np.any(ratio <= b) and np.any((ratio > b) & (ratio < r_lam)) and np.any((ratio >= r_lam) & (ratio < 1))


def _rk4_plain(sim_ode):
    x = ca.SX.sym("x", sim_ode.size1_in(0))
    u, h = ca.SX.sym("u"), ca.SX.sym("h")
    p = ca.SX.sym("p", sim_ode.size1_in(2))
    k1 = sim_ode(x, u, p)
    k2 = sim_ode(x + 0.5 * h * k1, u, p)
    k3 = sim_ode(x + 0.5 * h * k2, u, p)
    k4 = sim_ode(x + h * k3, u, p)
    return ca.Function("plain", [x, u, p, h], [x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)])


def test_cse_rk4_step_equals_the_plain_one():
    cfg = load_config(RODLESS)
    model = plant_model(cfg)
    fast, plain = rk4_step_function(model.sim_ode), _rk4_plain(model.sim_ode)
    assert fast.n_instructions() < plain.n_instructions()     # the point of CSE
    rng = np.random.default_rng(5)
    p = np.asarray(model.sim_nominal_parameters, dtype=float)
    for _ in range(200):
        x = np.array([rng.uniform(-0.15, 0.15), rng.uniform(-1, 1), rng.uniform(1e5, 7e5), rng.uniform(1e5, 7e5),
                      rng.uniform(-5, 5), rng.uniform(-500, 500), 0.0])[: model.sim_ode.size1_in(0)]
        u = rng.uniform(-5, 5)
        assert np.array_equal(np.asarray(fast(x, u, p, 2.5e-4)), np.asarray(plain(x, u, p, 2.5e-4)))


def _old_rest_pressure(cfg, ps: float, fs: float) -> float:
    """The rest-state bisection as written before issue 15: a fresh function with the supply
    pressure and the flow scale folded in as constants."""
    pp = ca.SX.sym("p")
    q = ca.Function("q", [pp], [valve.chamber_mass_flows(cfg, 0.0, pp, pp, ps, fs)[0]])
    lo, hi = cfg.supply.atmospheric_Pa, ps
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if float(q(mid)) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def _rest_pressure_loop(cfg, ps: float, fs: float) -> float:
    """The rest pressure [Pa] by the bisection written as a Python loop over the cached flow
    function (one CasADi call per halving): the reference that model.cylinder._rest_pressure, the
    same bisection as one SX function, must reproduce bit for bit."""
    from pneucascade.model.cylinder import REST_BISECTIONS, _rest_flow

    q = _rest_flow(cfg)
    lo, hi = cfg.supply.atmospheric_Pa, ps
    for _ in range(REST_BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if float(q(mid, ps, fs)) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_cached_rest_flow_gives_the_old_rest_states():
    from pneucascade.cosim.robustness import draw_samples
    from pneucascade.model.cylinder import _rest_flow, sim_rest_state

    cfg = load_config(RODLESS)
    q = _rest_flow(cfg)
    pp = ca.SX.sym("p")
    p0 = np.asarray(plant_model(cfg).sim_nominal_parameters, dtype=float)
    same = 0
    for s in draw_samples(12, 9):
        ps, fs = float(p0[1] + s.supply_offset_Pa), s.valve_flow_scale
        old = ca.Function("q", [pp], [valve.chamber_mass_flows(cfg, 0.0, pp, pp, ps, fs)[0]])
        for p in np.linspace(1.1e5, ps - 1e3, 9):   # the flow: the same to rounding (constants folded or not)
            assert float(q(p, ps, fs)) == pytest.approx(float(old(p)), rel=1e-14, abs=1e-20)
        pv = p0.copy()
        pv[1], pv[3] = ps, fs
        new = sim_rest_state(cfg, 0.0, pv)[2]
        ref = _old_rest_pressure(cfg, ps, fs)
        assert new == _rest_pressure_loop(cfg, ps, fs)    # one SX function = the loop, bit for bit
        assert new == pytest.approx(ref, rel=1e-15)
        same += new == ref
    assert same >= 10        # measured: 12 of 12 bit for bit (the bisection only reads the flow's sign)


C_MINMAX = r"""
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <stdint.h>
static double mx(double x, double y) { BODY_MAX }
static double mn(double x, double y) { BODY_MIN }
int main(void)
{
    const double v[] = {0.0, -0.0, 1.0, -1.0, 1e-300, -1e-300, 3.5, INFINITY, -INFINITY, NAN, 2.0, 7e5};
    const int n = (int)(sizeof v / sizeof v[0]);
    int i, j, bad = 0;
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            volatile double a = v[i], b = v[j];
            double r[4] = {fmax(a, b), mx(a, b), fmin(a, b), mn(a, b)};
            uint64_t u[4];
            memcpy(u, r, sizeof u);
            if (!(u[0] == u[1] || (isnan(r[0]) && isnan(r[1])))) ++bad;
            if (!(u[2] == u[3] || (isnan(r[2]) && isnan(r[3])))) ++bad;
        }
    }
    printf("%d\n", bad);
    return bad != 0;
}
"""


def test_inlined_min_max_equal_libm_for_every_kind_of_value(tmp_path):
    """cosim.plant.inline_min_max against glibc's fmax/fmin, bit patterns compared, on zeros of
    both signs, infinities, NaN and ordinary values (every ordered pair)."""
    import subprocess

    from conftest import require_tool
    from pneucascade.cosim.plant import _MIN_MAX, inline_min_max

    gcc = require_tool("gcc")
    src = C_MINMAX.replace("BODY_MAX", _MIN_MAX["return fmax(x, y);"]).replace("BODY_MIN", _MIN_MAX["return fmin(x, y);"])
    (tmp_path / "t.c").write_text(src)
    subprocess.run([gcc, "-O2", "-fno-math-errno", "-std=c99", "-o", "t", "t.c", "-lm"], cwd=tmp_path, check=True)
    out = subprocess.run(["./t"], cwd=tmp_path, capture_output=True, text=True, check=False)
    assert out.returncode == 0 and out.stdout.strip() == "0"
    generated = "casadi_real f(casadi_real x, casadi_real y) {\n  return fmax(x, y);\n}\n"
    assert "fmax(" not in inline_min_max(generated).split("{", 1)[1]


C_TANH = r"""
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "pc_tanh.h"
static double ulps(double got, long double ref)
{
    double r = (double)ref;
    double u = nextafter(fabs(r), INFINITY) - fabs(r);
    return (double)(fabsl((long double)got - ref) / u);
}
int main(void)
{
    const double special[] = {0.0, 1e-300, 5e-324, 22.0, 1e300, INFINITY};
    double worst = 0.0, worst_libm = 0.0;
    int i, bad = 0;
    srand(11);
    for (i = 0; i < 400000; ++i) {   /* uniform on [0, 25] and log-uniform on [4e-18, 1], both signs */
        double u = (double)rand() / RAND_MAX;
        double x = (i & 1 ? -1.0 : 1.0) * (i < 200000 ? 25.0 * u : exp(-40.0 * u));
        long double ref = tanhl((long double)x);
        double e = ulps(pc_tanh(x), ref), el = ulps(tanh(x), ref);
        if (e > worst) worst = e;
        if (el > worst_libm) worst_libm = el;
        if (pc_tanh(-x) != -pc_tanh(x)) ++bad;
    }
    for (i = 0; i < 6; ++i) {
        double x = special[i];
        if (pc_tanh(x) != tanh(x) || pc_tanh(-x) != tanh(-x) || signbit(pc_tanh(-x)) != signbit(tanh(-x))) ++bad;
    }
    if (!isnan(pc_tanh(NAN))) ++bad;
    printf("%.4f %.4f %d\n", worst, worst_libm, bad);
    return 0;
}
"""


def test_pc_tanh_is_as_accurate_as_libm(tmp_path):
    """cosim/csrc/pc_tanh.h, compiled as in the testbed (after the reciprocal-math pragma), against
    the long double tanhl of libm (64-bit significand: an independent, more precise reference) on
    400000 points over every branch: at most 3 ulp (measured 2.3; glibc's tanh 2.1 on the same
    points); odd; and exactly libm's value on zeros of both signs, tiny and huge arguments,
    infinities, the upper branch point and NaN."""
    import subprocess

    from conftest import require_tool
    from pneucascade.cosim.plant import CSRC, RECIPROCAL_PRAGMA, use_pc_tanh

    gcc = require_tool("gcc")
    (tmp_path / "pc_tanh.h").write_text((CSRC / "pc_tanh.h").read_text())
    (tmp_path / "t.c").write_text(RECIPROCAL_PRAGMA + C_TANH)
    subprocess.run([gcc, "-O2", "-fno-math-errno", "-std=c99", "-o", "t", "t.c", "-lm"], cwd=tmp_path, check=True)
    out = subprocess.run(["./t"], cwd=tmp_path, capture_output=True, text=True, check=True).stdout.split()
    worst, worst_libm, bad = float(out[0]), float(out[1]), int(out[2])
    assert bad == 0
    assert worst <= 3.0, f"pc_tanh: {worst} ulp (libm's tanh: {worst_libm} ulp)"
    assert worst_libm < 3.0      # the reference itself is sound: libm's tanh agrees with it
    generated = "#include <math.h>\n  a20=tanh(a20);\n  a22=tanh(a22);\n"
    assert use_pc_tanh(generated) == '#include <math.h>\n#include "pc_tanh.h"\n  a20=pc_tanh(a20);\n  a22=pc_tanh(a22);\n'
