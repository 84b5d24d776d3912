"""The compiled testbed: RK4 step convergence by halving, and agreement with CVODES.

The reference trajectory comes from CasADi's CVODES (variable-step BDF, rtol 1e-11), an
integrator independent of our fixed-step RK4 and of its C code generation. The loop is closed by
a PD law on the true state so the run stays in the scenarios' range (away from the end stops)
and includes stick-slip at rest.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.cosim.loop import balanced_rest_state
from pneucascade.cosim.plant import CompiledPlant
from pneucascade.cosim.run import plant_model

from conftest import CONFIGS

TS = 0.005
N_SAMPLES = 300          # 1.5 s
SHIPPED_SUBSTEPS = 20    # configs' simulation.plant_substeps
# Tolerance on position against CVODES: about 1/6 of an encoder count at the cylinder
# (3.14e-4 rad x r = 0.2 m, the configs' pulley_radius_m, = 6.3e-5 m per count), in this bang-bang run (the PD saturates the valve);
# measured 3.8e-6 m (rodless) and 7.9e-6 m (double-acting) at 20 substeps, 2.4e-7 / 1.0e-6 at 40;
# on the testbed of issue 15 2.7e-6 / 3.9e-6 m at 20 (the same before and after its reciprocal-math
# and pc_tanh, docs/cosim.md), 2.2e-7 / 5.1e-7 m at 40, and 4.9e-5 / 4.1e-5 m at 10: above the bound.
POS_TOL_M = 1.0e-5


def _pd(x: np.ndarray, k: int) -> float:
    """Valve command [V rel. neutral]: PD on the true state to +-26 mm steps (7.4 deg at r = 0.2 m)."""
    s_ref = 0.026 if (k // 100) % 2 == 0 else -0.026
    return float(np.clip(60.0 * (s_ref - x[0]) - 4.0 * x[1], -5.0, 5.0))


def _run_rk4(model, x0, p, substeps):
    plant = CompiledPlant(model.sim_ode, TS, substeps)
    x, traj = x0.copy(), [x0.copy()]
    for k in range(N_SAMPLES):
        plant.advance(x, _pd(x, k), p)
        traj.append(x.copy())
    return np.array(traj)


def _run_cvodes(model, x0, p):
    nx = model.sim_ode.size1_in(0)
    X, U, P = ca.SX.sym("x", nx), ca.SX.sym("u"), ca.SX.sym("p", p.size)
    F = ca.integrator("F", "cvodes", {"x": X, "p": ca.vertcat(U, P), "ode": model.sim_ode(X, U, P)},
                      0.0, TS, {"abstol": 1e-10, "reltol": 1e-11})
    x, traj = x0.copy(), [x0.copy()]
    for k in range(N_SAMPLES):
        x = np.array(F(x0=x, p=np.r_[_pd(x, k), p])["xf"]).ravel()
        traj.append(x.copy())
    return np.array(traj)


@pytest.fixture(scope="module", params=["paper_rodless", "paper_double_acting"])
def runs(request):
    cfg = load_config(CONFIGS / f"{request.param}.toml")
    model = plant_model(cfg)
    p = np.array(model.sim_nominal_parameters, dtype=float)
    x0 = balanced_rest_state(cfg, model.sim_ode, model.sim_rest_state(cfg), p)
    rk4 = {n: _run_rk4(model, x0, p, n) for n in (10, 20, 40)}
    return cfg, rk4, _run_cvodes(model, x0, p)


def test_shipped_configs_use_the_checked_step(runs):
    cfg, _, _ = runs
    assert cfg.simulation.plant_substeps == SHIPPED_SUBSTEPS


def test_the_run_moves_and_stays_away_from_the_end_stops(runs):
    cfg, _, ref = runs
    assert np.ptp(ref[:, 0]) > 0.04                       # both +-26 mm steps were made
    assert np.max(np.abs(ref[:, 0])) < 0.5 * cfg.cylinder.stroke_m - 0.05


def test_halving_the_step_converges(runs):
    _, rk4, ref = runs
    err = {n: np.max(np.abs(rk4[n][:, 0] - ref[:, 0])) for n in rk4}
    # RK4 is 4th order: halving h divides the error by ~16 on a smooth run; the valve's flow
    # regimes and the friction's tanh make it rougher, so ask for a factor 4 per halving.
    assert err[20] < err[10] / 4
    assert err[40] < err[20] / 4 or err[40] < 1e-8


def test_shipped_step_matches_cvodes(runs):
    _, rk4, ref = runs
    d = np.abs(rk4[SHIPPED_SUBSTEPS] - ref)
    assert np.max(d[:, 0]) < POS_TOL_M
    # pressures within the sensor noise (150 Pa std); measured 46.4 Pa and 70.1 Pa (64 / 126 Pa before issue 15)
    assert np.max(d[:, 2:4]) < 150.0


def test_plant_raises_on_non_finite_state():
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    model = plant_model(cfg)
    plant = CompiledPlant(model.sim_ode, TS, 20)
    x = np.array(model.sim_rest_state(cfg), dtype=float)
    x[2] = np.nan
    with pytest.raises(FloatingPointError):
        plant.advance(x, 0.0, np.array(model.sim_nominal_parameters, dtype=float))
