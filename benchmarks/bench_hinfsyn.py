"""``synthesis.hinfsyn`` against python-control's ``hinfsyn`` (slycot SB10AD), and its wall time.

For each plant: gamma* by slycot (no region), our gamma without region (LMI optimum and the
delivered, conditioned level), our gamma with a pole region, and the wall time of one
``hinfsyn`` call with that region (median of RUNS, after a warm-up), which includes the
assumption checks, all LMI builds and solves, the recovery and the verification (AB13DD norm,
frequency sweep, region membership). Target (issue 19): n = 8 with a disk region under 2 s.

slycot's bundled OpenBLAS is set to one thread first: on this shared 2-core machine its thread
pool makes SB10AD up to 20x slower (tests/test_hinfsyn.py does the same).

Run alone: ``.venv/bin/python benchmarks/bench_hinfsyn.py``, or ``benchmarks/run hinfsyn``.
"""

from __future__ import annotations

import ctypes
import glob
import os
import statistics
import time
import warnings

RUNS = 3
TARGET_S = 2.0


def _single_thread_blas() -> None:
    import slycot

    for path in glob.glob(os.path.join(os.path.dirname(slycot.__file__), "..", "slycot.libs", "libscipy_openblas*.so")):
        ctypes.CDLL(path).scipy_openblas_set_num_threads(1)


def plants() -> list[tuple[str, object, int, int, list[dict]]]:
    """(name, P, nmeas, ncon, region) of the benchmark plants."""
    import control
    import numpy as np

    from pneucascade.config import load_config
    from pneucascade.synthesis import hinf

    G = control.tf(200, np.polymul([10, 1], np.polymul([0.05, 1], [0.05, 1])))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sp = control.augw(G, control.tf([1 / 1.5, 10], [1, 1e-3]), control.ss([], [], [], 1))
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    cfg = load_config(os.path.join(root, "configs", "paper_rodless.toml"), [])
    inner = hinf.plant_ss(hinf.inner_plant(cfg.controller.hinf))
    # Eight states: four masses (1 kg) in a chain of springs (k = 1..4 N/m) and dampers (0.1 N s/m);
    # force u and disturbance on mass 1, position of mass 4 measured with noise, e = (x4, 0.1 u).
    n_mass = 4
    k = np.arange(1.0, n_mass + 1.0)
    Kmat = np.diag(k + np.append(k[1:], 0.0)) - np.diag(k[1:], 1) - np.diag(k[1:], -1)
    A = np.block([[np.zeros((n_mass, n_mass)), np.eye(n_mass)], [-Kmat, -0.1 * Kmat]])
    B1 = np.zeros((8, 2)); B1[n_mass, 0] = 1.0
    B2 = np.zeros((8, 1)); B2[n_mass, 0] = 1.0
    C1 = np.zeros((2, 8)); C1[0, n_mass - 1] = 1.0
    C2 = np.zeros((1, 8)); C2[0, n_mass - 1] = 1.0
    D = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.1], [0.0, 0.1, 0.0]])
    chain = control.ss(A, np.hstack([B1, B2]), np.vstack([C1, C2]), D)
    return [
        ("S&P Example 2.11 (4 states)", sp, 1, 1, [{"kind": "halfplane", "alpha": 5e-4}]),
        ("paper inner plant (1 state)", inner, 1, 1, [{"kind": "disk", "center": -300.0, "radius": 15.0}]),
        ("mass chain (8 states)", chain, 1, 1, [{"kind": "disk", "center": -3.0, "radius": 2.5}]),
    ]


def measure() -> list[dict]:
    """One dict per plant: gamma_star, gamma_opt_none, gamma_none, gamma_region, seconds (median)."""
    import control

    from pneucascade.synthesis import hinfsyn

    _single_thread_blas()
    out = []
    for name, P, ny, nu, region in plants():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gam = float(control.hinfsyn(P, ny, nu)[2])
        _, _, g_none, info_none = hinfsyn(P, ny, nu)
        hinfsyn(P, ny, nu, region)  # warm-up
        times, cpu = [], []
        for _ in range(RUNS):
            t0, c0 = time.perf_counter(), time.process_time()
            _, _, g_reg, info = hinfsyn(P, ny, nu, region)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        out.append({"plant": name, "n": P.nstates, "region": region, "gamma_star": gam,
                    "gamma_opt_none": info_none["gamma_optimal"], "gamma_none": g_none,
                    "gamma_opt_region": info["gamma_optimal"], "gamma_region": g_reg,
                    "hinf_norm_region": info["hinf_norm"], "seconds": statistics.median(times),
                    "seconds_max": max(times), "cpu_seconds": statistics.median(cpu),
                    "load": os.getloadavg()[0]})
    return out


def run() -> list[dict]:
    rows = []
    for m in measure():
        detail = (f"slycot gamma* {m['gamma_star']:.5g}; ours, no region: optimum {m['gamma_opt_none']:.5g} "
                  f"({m['gamma_opt_none'] / m['gamma_star'] - 1:+.2%}), delivered {m['gamma_none']:.5g} "
                  f"({m['gamma_none'] / m['gamma_star'] - 1:+.2%}); region {m['region']}: optimum "
                  f"{m['gamma_opt_region']:.5g}, delivered {m['gamma_region']:.5g}, AB13DD {m['hinf_norm_region']:.5g}; "
                  f"median of {RUNS} calls, max {m['seconds_max']:.3f} s, CPU (all threads) {m['cpu_seconds']:.3f} s, "
                  f"load average {m['load']:.1f} on {os.cpu_count()} cores")
        row = {"name": f"hinfsyn {m['plant']} with region", "value": round(m["seconds"], 4), "unit": "s",
               "detail": detail}
        if m["n"] == 8:
            row.update(target=f"< {TARGET_S}", ok=m["seconds"] < TARGET_S)
        rows.append(row)
    return rows


if __name__ == "__main__":
    print("| plant | gamma* (slycot) | ours, None: optimum / delivered | region | ours, region: optimum / delivered "
          "| wall [s] | CPU [s] | load |")
    print("|---|---|---|---|---|---|---|---|")
    for m in measure():
        print(f"| {m['plant']} | {m['gamma_star']:.5g} | {m['gamma_opt_none']:.5g} / {m['gamma_none']:.5g} | "
              f"{m['region']} | {m['gamma_opt_region']:.5g} / {m['gamma_region']:.5g} | {m['seconds']:.3f} | "
              f"{m['cpu_seconds']:.3f} | {m['load']:.1f} |")
