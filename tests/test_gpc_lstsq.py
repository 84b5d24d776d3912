"""Independent cross-check of the GPC gain (eqs. 37-38) by a state-space MPC solved by least squares.

The reference controller never sees A, B, E_j, F_j or K: it takes the continuous position model
G_position(s) of the cascade, realises it in state space (scipy tf2ss), discretises it (scipy
cont2discrete, ZOH), augments it with the integrator (incremental state [dx; y]) and, at every
sample, minimises delta |y_pred - w|^2 + lambda |du|^2 over the same horizons with
numpy.linalg.lstsq on the stacked cost. The plant is that state-space model, driven by the
least-squares moves; the GPC computes K (w - f) from the same input/output history.
"""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.signal import cont2discrete, tf2ss

from pneucascade.config import Gpc, load_config
from pneucascade.synthesis import cascade, gpc
from pneucascade.synthesis.linear_sim import pulse_reference
from tests.conftest import CONFIGS


def _published() -> cascade.CascadeModel:
    cfg = load_config(CONFIGS / "paper_published.toml")
    h = cfg.controller.hinf
    return cascade.position_model(cfg, SimpleNamespace(num=np.array(h.published_num), den=np.array(h.published_den),
                                                       source=h.source))


def _state_space(model, d: int):
    a, b, c, _ = tf2ss(model.num, model.den)
    Ad, Bd, Cd, _, _ = cont2discrete((a, b, c, np.zeros((1, 1))), model.Ts, method="zoh")
    n = Ad.shape[0]
    if d:  # input delay line u(t-1) .. u(t-d) in front of the plant
        Ad = np.block([[Ad, np.zeros((n, d - 1)), Bd],
                       [np.zeros((d, n)), np.eye(d, k=-1)]])
        Bd = np.concatenate([np.zeros((n, 1)), np.eye(d, 1)])
        Cd = np.concatenate([Cd, np.zeros((1, d))], axis=1)
    return Ad, Bd, Cd


def _stacked_cost(Ad, Bd, Cd, spec: Gpc):
    """Incremental model xi = [dx; y], its predictions y(t+j) = Phi xi + Gam du, j = N1..N2, and
    the least-squares matrix [sqrt(delta) Gam; sqrt(lambda) I] of the cost."""
    n = Ad.shape[0]
    Aa = np.block([[Ad, np.zeros((n, 1))], [Cd @ Ad, np.eye(1)]])
    Ba = np.concatenate([Bd, Cd @ Bd])
    Ca = np.concatenate([np.zeros((1, n)), np.eye(1)], axis=1)
    rows = range(spec.N1, spec.N2 + 1)
    Phi = np.vstack([Ca @ np.linalg.matrix_power(Aa, j) for j in rows])
    Gam = np.zeros((len(rows), spec.Nu))
    for r, j in enumerate(rows):
        for m in range(min(j, spec.Nu)):
            Gam[r, m] = (Ca @ np.linalg.matrix_power(Aa, j - 1 - m) @ Ba).item()
    M = np.vstack([np.sqrt(spec.delta) * Gam, np.sqrt(spec.lambda_) * np.eye(spec.Nu)])
    return Phi, M


def _lstsq_move(Phi, M, Cd, x, x_prev, W, spec: Gpc) -> float:
    xi = np.concatenate([x - x_prev, Cd @ x])
    rhs = np.concatenate([np.sqrt(spec.delta) * (W - (Phi @ xi).ravel()), np.zeros(spec.Nu)])
    return float(np.linalg.lstsq(M, rhs, rcond=None)[0][0])


@pytest.mark.parametrize("spec, d, preview", [
    (Gpc(N1=1, N2=50, Nu=50, lambda_=5e-6, delta=1.0), 0, False),   # the paper's tuning
    (Gpc(N1=1, N2=50, Nu=50, lambda_=5e-6, delta=1.0), 0, True),
    (Gpc(N1=2, N2=30, Nu=10, lambda_=1e-4, delta=2.0), 0, True),
    (Gpc(N1=3, N2=40, Nu=20, lambda_=5e-6, delta=1.0), 2, True),
])
def test_first_move_equals_least_squares_mpc(spec, d, preview):
    model = _published()
    if d:
        model = replace(model, d=d)
    _check_against_least_squares(model, spec, d, preview)


@pytest.mark.parametrize("config", ["paper_rodless", "paper_double_acting"])
def test_shipped_designs_equal_least_squares_mpc(config):
    # the shipped tuning (synthesised inner loop, lambda = 1e-8), not only the paper's
    from pneucascade.synthesis.pipeline import synthesize

    cfg = load_config(CONFIGS / f"{config}.toml")
    _check_against_least_squares(synthesize(cfg).cascade, cfg.controller.gpc, 0, True)


def _check_against_least_squares(model, spec: Gpc, d: int, preview: bool) -> None:
    design = gpc.design_gpc(model, spec)
    Ad, Bd, Cd = _state_space(model, d)
    n = Ad.shape[0]
    Phi, M = _stacked_cost(Ad, Bd, Cd, spec)
    w = pulse_reference(model.Ts, amplitude=0.026, hold_s=0.5)     # m at the cylinder
    steps = len(w)
    wpad = np.concatenate([w, np.full(spec.N2 + 1, w[-1])])
    x = x_prev = np.zeros((n, 1))
    u = 0.0
    na, nr = len(model.A) - 1, len(model.B) - 1 + d
    y_hist = np.zeros(na + 1)
    du_hist = np.zeros(nr)
    moves_ls, moves_gpc = [], []
    for t in range(steps):
        y = (Cd @ x).item()
        y_hist = np.concatenate([[y], y_hist[:-1]])
        W = wpad[t + spec.N1:t + spec.N2 + 1] if preview else np.full(spec.N2 - spec.N1 + 1, w[t])
        du_ls = _lstsq_move(Phi, M, Cd, x, x_prev, W, spec)      # independent least-squares MPC
        du_gpc = design.move(W, design.free_response(y_hist, du_hist))   # eq. (38)
        moves_ls.append(du_ls)
        moves_gpc.append(du_gpc)
        u += du_ls
        du_hist = np.concatenate([[du_ls], du_hist[:-1]])
        x_prev, x = x, Ad @ x + Bd * u
    ls, g = np.array(moves_ls), np.array(moves_gpc)
    # per-step relative error on the moves that matter; every move on the scale of the largest
    big = np.abs(ls) > 1e-3 * np.max(np.abs(ls))
    assert big.sum() > steps // 10
    assert np.max(np.abs(g[big] - ls[big]) / np.abs(ls[big])) < 1e-9
    assert np.max(np.abs(g - ls)) < 1e-9 * np.max(np.abs(ls))
    # the loop did its job, so the comparison covered a real closed-loop run
    assert abs((Cd @ x).item() - w[-1]) < 0.1 * 0.052
