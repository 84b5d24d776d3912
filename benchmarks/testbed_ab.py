"""One process of the testbed A/B of bench_cosim.py: CPU-time real-time factor of the `pulse`
compiled loop with the testbed as built now ("new") or as built before issue 15 ("old": RK4 step
without CasADi's CSE, the two-branch valve edges in sim_ode, libm fmax/fmin, no reciprocal-math,
gcc -O2 only).

    .venv/bin/python benchmarks/testbed_ab.py old|new CONFIG

Prints one number: the median over 9 runs of (simulated time / CPU time of the compiled loop).
The same generated controller in both; the same trajectories to rounding (bit for bit before the
reciprocal-math of the RK4 step: tests/test_testbed_fast_forms.py, docs/cosim.md).
"""

from __future__ import annotations

import statistics
import sys
import time

import casadi as ca


def use_old_testbed() -> None:
    import pneucascade.codegen.build as build
    import pneucascade.cosim.plant as plant
    import pneucascade.model.valve as valve

    build.LIBRARY_FLAGS = ("-O2", "-std=c99", "-fPIC", "-shared")   # the testbed's flags (codegen/build.py)
    plant.inline_min_max = lambda source: source
    plant.RECIPROCAL_PRAGMA = ""

    def rk4(sim_ode, name="pc_rk4"):
        x, u = ca.SX.sym("x", sim_ode.size1_in(0)), ca.SX.sym("u")
        p, h = ca.SX.sym("p", sim_ode.size1_in(2)), ca.SX.sym("h")
        k1 = sim_ode(x, u, p)
        k2 = sim_ode(x + 0.5 * h * k1, u, p)
        k3 = sim_ode(x + 0.5 * h * k2, u, p)
        k4 = sim_ode(x + h * k3, u, p)
        return ca.Function(name, [x, u, p, h], [x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)],
                           ["x", "u", "p", "h"], ["x_next"])

    plant.rk4_step_function = rk4
    edge = valve.edge_mass_flow
    valve.edge_mass_flow = lambda *a, form="branches", **k: edge(*a, form="branches", **k)


def main(mode: str, config: str) -> float:
    if mode == "old":
        use_old_testbed()
    from pneucascade.config import load_config
    from pneucascade.cosim import cloop
    from pneucascade.cosim.run import simulate

    inner, cpu = cloop.run_compiled, []

    def timed(*args, **kw):
        t0 = time.thread_time()
        out = inner(*args, **kw)
        cpu.append(time.thread_time() - t0)
        return out

    cloop.run_compiled = timed
    cfg = load_config(config)
    run = simulate(cfg, "pulse")
    cpu.clear()
    for _ in range(9):
        simulate(cfg, "pulse")
    return run.scenario.duration_s / statistics.median(cpu)


if __name__ == "__main__":
    print(f"{main(sys.argv[1], sys.argv[2]):.1f}")
