"""``synthesis.hinfsyn`` (issue 19): regional H-infinity synthesis, each number checked a second way.

References, named at each assertion:
* gamma* without region: python-control's ``control.hinfsyn`` (slycot SB10AD, Riccati), used only
  where slycot's own closed loop is stable and has the norm it claims (``slycot_reference``);
* gamma with a binding region: ``cg_reference`` below, the Chilali-Gahinet LMIs written again here
  (Scherer-Gahinet-Chilali 1997 variables X, Y, K, L, M, N) and solved in the plant's own
  coordinates, without our scaling, balancing or region shrink;
* closed loops: ``P.lft(K)`` by python-control, norms by ``control.linfnorm`` (slycot AB13DD),
  region membership by plain geometry.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
import warnings

import control
import cvxpy as cp
import numpy as np
import pytest

from pneucascade.config import load_config
from pneucascade.errors import ConfigError, InfeasibleError
from pneucascade.synthesis import conditioning, hinf, hinfsyn
from pneucascade.synthesis.regional import PlantError

from conftest import CONFIGS

LMI_OPT_RTOL = 5e-3    # issue 19: the LMI optimum within 0.5 % of slycot's gamma*
DELIVERED_RTOL = 1.5e-2  # issue 19: the delivered gamma within 1.5 %
BINDING_RTOL = 1e-2    # issue 19: binding regions within 1 % of the independent CG LMIs
NORM_RTOL = 1e-4       # AB13DD may exceed the claimed gamma by the solver tolerance (synthesis/verify.py)


@pytest.fixture(scope="module", autouse=True)
def single_thread_blas():
    """OpenBLAS threads thrash on this shared 2-core machine (SB10AD 20x slower); one thread here."""
    import slycot

    libs = [ctypes.CDLL(p) for p in glob.glob(os.path.join(os.path.dirname(slycot.__file__), "..", "slycot.libs",
                                                            "libscipy_openblas*.so"))]
    before = [lib.scipy_openblas_get_num_threads() for lib in libs]
    for lib in libs:
        lib.scipy_openblas_set_num_threads(1)
    yield
    for lib, n in zip(libs, before):
        lib.scipy_openblas_set_num_threads(n)


def sp_example_2_11() -> control.StateSpace:
    """Skogestad & Postlethwaite Example 2.11: G = 200/((10s+1)(0.05s+1)^2), W1 = (s/1.5 + 10)/(s + 1e-3),
    W2 = 1, as in python-control's own mixed-sensitivity test."""
    G = control.tf(200, np.polymul([10, 1], np.polymul([0.05, 1], [0.05, 1])))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return control.augw(G, control.tf([1 / 1.5, 10], [1, 1e-3]), control.ss([], [], [], 1))


def random_plant(i: int) -> tuple[control.StateSpace, int, int]:
    """Plant i: n = 2 + i % 7 states, SISO (i even) or 2x2 MIMO (i odd), one extra w and e,
    D12 = [0; diag], D21 = [0, diag] (full rank), D11 = 0; generically stabilisable, detectable
    and without imaginary-axis zeros (checked again by hinfsyn)."""
    rng = np.random.default_rng(1000 + i)
    n = 2 + i % 7
    nu = ny = 2 if i % 2 else 1
    nw, ne = ny + 1, nu + 1
    A = rng.standard_normal((n, n)) / math.sqrt(n) - 0.7 * np.eye(n)   # mostly, not all, stable
    B = rng.standard_normal((n, nw + nu))
    C = rng.standard_normal((ne + ny, n))
    D = np.zeros((ne + ny, nw + nu))
    D[ne - nu:ne, nw:] = np.diag(rng.uniform(0.2, 1.0, nu))
    D[ne:, nw - ny:nw] = np.diag(rng.uniform(0.2, 1.0, ny))
    return control.ss(A, B, C, D), ny, nu


def slycot_reference(P, ny: int, nu: int) -> tuple[float, np.ndarray] | None:
    """(gamma*, closed-loop poles) from control.hinfsyn (slycot SB10AD), or None when slycot fails,
    returns an unstable closed loop or one whose AB13DD norm is not the gamma it claims (1 %)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            _, CL, gam, _ = control.hinfsyn(P, ny, nu)
        except Exception:
            return None
        poles = control.poles(CL)
        if np.any(poles.real >= 0):
            return None
        norm = control.linfnorm(CL)[0]
    return (float(gam), poles) if abs(norm / gam - 1.0) < 1e-2 else None


def cg_reference(P, ny: int, nu: int, parts: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """Minimal gamma of the Chilali-Gahinet LMIs with the regions ``(alpha, beta)`` (f = alpha +
    z beta + conj(z) beta^T), written here independently and solved in P's own coordinates."""
    A, B, C, D = (np.asarray(m, dtype=float) for m in (P.A, P.B, P.C, P.D))
    n, nw, ne = A.shape[0], B.shape[1] - nu, C.shape[0] - ny
    B1, B2, C1, C2 = B[:, :nw], B[:, nw:], C[:ne], C[ne:]
    D11, D12, D21 = D[:ne, :nw], D[:ne, nw:], D[ne:, :nw]
    X, Y = cp.Variable((n, n), symmetric=True), cp.Variable((n, n), symmetric=True)
    K, L, M, N = cp.Variable((n, n)), cp.Variable((n, ny)), cp.Variable((nu, n)), cp.Variable((nu, ny))
    g = cp.Variable()
    AA = cp.bmat([[A @ X + B2 @ M, A + B2 @ N @ C2], [K, Y @ A + L @ C2]])
    BB = cp.vstack([B1 + B2 @ N @ D21, Y @ B1 + L @ D21])
    CC = cp.hstack([C1 @ X + D12 @ M, C1 + D12 @ N @ C2])
    DD = D11 + D12 @ N @ D21
    XX = cp.bmat([[X, np.eye(n)], [np.eye(n), Y]])
    H = cp.bmat([[AA + AA.T, BB, CC.T], [BB.T, -g * np.eye(nw), DD.T], [CC, DD, -g * np.eye(ne)]])
    cons = [(XX + XX.T) / 2 >> 0, (H + H.T) / 2 << 0]
    for alpha, beta in parts:
        m = alpha.shape[0]
        F = cp.bmat([[alpha[k, j] * XX + beta[k, j] * AA + beta[j, k] * AA.T for j in range(m)] for k in range(m)])
        cons.append((F + F.T) / 2 << 0)
    cp.Problem(cp.Minimize(g), cons).solve(solver=cp.CLARABEL)
    return float(g.value)


def independent_check(P, ny, nu, K, CL, gamma, info, inside) -> None:
    """The returned controller on P, rebuilt by python-control: poles (geometry) and AB13DD norm."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        T = P.lft(K, nu, ny)                    # u = K y, python-control's lower LFT
        poles = control.poles(T)
        norm = control.linfnorm(T)[0]           # slycot AB13DD
    assert all(inside(z) for z in poles), poles
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(info["poles"]), rtol=1e-6, atol=1e-9)
    assert math.isclose(norm, info["hinf_norm"], rel_tol=1e-6)
    assert norm <= gamma * (1 + NORM_RTOL)
    assert math.isclose(control.linfnorm(CL)[0], norm, rel_tol=1e-6)


def stable(z: complex) -> bool:
    return z.real < 0


# ---------------------------------------------------------------------------------------------
# Without a binding region: against slycot's gamma*

def test_sp_example_2_11_matches_slycot():
    P = sp_example_2_11()
    ref = slycot_reference(P, 1, 1)
    assert ref is not None
    gam, slycot_poles = ref
    assert math.isclose(gam, 1.3659, rel_tol=1e-4)          # S&P / python-control's test: 1.3659
    # None, and half-planes left of no pole of slycot's optimum (its slowest is -1e-3: W1's pole)
    assert max(slycot_poles.real) < -5e-4
    for region in (None, [{"kind": "halfplane", "alpha": 5e-4}], [{"kind": "halfplane", "alpha": 1e-4}]):
        K, CL, gamma, info = hinfsyn(P, 1, 1, region)
        assert abs(info["gamma_optimal"] / gam - 1) < LMI_OPT_RTOL, (region, info["gamma_optimal"])
        assert gam * (1 - LMI_OPT_RTOL) <= gamma <= gam * (1 + DELIVERED_RTOL), (region, gamma)
        a = region[0]["alpha"] if region else 0.0
        independent_check(P, 1, 1, K, CL, gamma, info, lambda z, a=a: z.real < -a)


def test_paper_inner_plant_matches_slycot():
    cfg = load_config(CONFIGS / "paper_rodless.toml", [])
    P = hinf.plant_ss(hinf.inner_plant(cfg.controller.hinf))
    gam, _ = slycot_reference(P, 1, 1)
    assert math.isclose(gam, math.sqrt(2.0), rel_tol=1e-4)   # docs/design-notes.md section 2
    K, CL, gamma, info = hinfsyn(P, 1, 1)
    assert abs(info["gamma_optimal"] / gam - 1) < LMI_OPT_RTOL
    assert gamma <= gam * (1 + DELIVERED_RTOL)
    independent_check(P, 1, 1, K, CL, gamma, info, stable)


# Seeds of random_plant whose slycot reference qualifies: slycot_reference was run on i = 0..40,
# each in a subprocess with a 20 s limit; 24 qualified (the others: unstable or mis-normed slycot
# closed loops, or SB10AD running for minutes), 21 are used. Each test re-checks its seed.
RANDOM_SEEDS = [0, 1, 3, 5, 7, 12, 13, 14, 15, 16, 21, 22, 23, 24, 25, 29, 30, 31, 32, 35, 38]


def test_random_seeds_cover_the_issue():
    sizes = {random_plant(i)[0].nstates for i in RANDOM_SEEDS}
    assert len(RANDOM_SEEDS) >= 20 and sizes == set(range(2, 9))
    assert {i % 2 for i in RANDOM_SEEDS} == {0, 1}           # SISO and MIMO


@pytest.mark.parametrize("i", RANDOM_SEEDS)
def test_random_plant_matches_slycot(i):
    P, ny, nu = random_plant(i)
    ref = slycot_reference(P, ny, nu)
    assert ref is not None, "listed seed no longer qualifies"
    gam, _ = ref
    K, CL, gamma, info = hinfsyn(P, ny, nu)
    assert abs(info["gamma_optimal"] / gam - 1) < LMI_OPT_RTOL, info["gamma_optimal"] / gam
    assert gamma <= gam * (1 + DELIVERED_RTOL) and info["hinf_norm"] >= gam * (1 - LMI_OPT_RTOL)
    independent_check(P, ny, nu, K, CL, gamma, info, stable)


# ---------------------------------------------------------------------------------------------
# Binding regions: against the independent Chilali-Gahinet LMIs

BINDING = [
    (0, [{"kind": "disk", "center": -2.0, "radius": 1.0}], lambda z: abs(z + 2.0) < 1.0),
    (1, [{"kind": "sector", "min_damping": 0.9}], lambda z: z.real < 0 and -z.real / abs(z) > 0.9),
    (8, [{"kind": "vstrip", "left": -3.0, "right": -0.8}], lambda z: -3.0 < z.real < -0.8),
    (7, [{"kind": "disk", "center": -2.0, "radius": 1.5}, {"kind": "sector", "min_damping": 0.7}],
     lambda z: abs(z + 2.0) < 1.5 and -z.real / abs(z) > 0.7),
]


@pytest.mark.parametrize("i, region, inside", BINDING, ids=["disk", "sector", "vstrip", "disk+sector"])
def test_binding_region_matches_independent_cg(i, region, inside):
    from pneucascade.synthesis import regions as reg

    P, ny, nu = random_plant(i)
    K, CL, gamma, info = hinfsyn(P, ny, nu, region)
    parts = [(p.alpha, p.beta) for p in reg.primitives(reg.from_dicts(region))]
    ref = cg_reference(P, ny, nu, parts)                       # independent CG LMI in test
    free = cg_reference(P, ny, nu, [])
    assert ref > 1.1 * free                                    # the region binds
    assert abs(info["gamma_optimal"] / ref - 1) < BINDING_RTOL
    assert gamma <= ref * (1 + DELIVERED_RTOL)
    independent_check(P, ny, nu, K, CL, gamma, info, inside)


def test_half_plane_at_half_the_slowest_pole_binds_the_cg_lmis():
    # The issue counts Re z < -slow/2 (slow: slycot's slowest closed-loop pole) as non-binding.
    # For the CG LMIs it is not: one Lyapunov matrix for the region and the norm costs gamma.
    # The independent formulation shows the same excess, so the comparison is against it.
    P, ny, nu = random_plant(1)
    gam, poles = slycot_reference(P, ny, nu)
    a = 0.5 * float(min(-poles.real))
    ref = cg_reference(P, ny, nu, [(np.array([[2 * a]]), np.array([[1.0]]))])   # independent CG LMI
    assert ref > gam * (1 + LMI_OPT_RTOL)
    K, CL, gamma, info = hinfsyn(P, ny, nu, [{"kind": "halfplane", "alpha": a}])
    assert abs(info["gamma_optimal"] / ref - 1) < BINDING_RTOL
    independent_check(P, ny, nu, K, CL, gamma, info, lambda z: z.real < -a)


# ---------------------------------------------------------------------------------------------
# D22, errors, fallback, the configs

def test_d22_loop_shifting():
    P0, ny, nu = random_plant(0)
    D = np.array(P0.D)
    D[-ny:, -nu:] = 0.7                                        # D22 != 0
    P = control.ss(P0.A, P0.B, P0.C, D)
    K, CL, gamma, info = hinfsyn(P, ny, nu, [{"kind": "disk", "center": -3.0, "radius": 2.5}])
    # loop shifting maps controllers one to one: the same optimum as with D22 = 0
    _, _, _, info0 = hinfsyn(P0, ny, nu, [{"kind": "disk", "center": -3.0, "radius": 2.5}])
    assert math.isclose(info["gamma_optimal"], info0["gamma_optimal"], rel_tol=1e-6)
    gam, _ = slycot_reference(P, ny, nu)                       # slycot SB10AD handles D22 itself
    assert gam <= gamma * (1 + NORM_RTOL)
    independent_check(P, ny, nu, K, CL, gamma, info, lambda z: abs(z + 3.0) < 2.5)
    assert not np.allclose(np.asarray(K.D), np.asarray(hinfsyn(P0, ny, nu)[0].D))  # K itself differs


def _one_line(err) -> str:
    text = str(err.value)
    assert "\n" not in text and len(text) < 300
    return text


def test_infeasible_region_one_line_error():
    # W1's pole at -1e-3 is a fixed mode of S&P 2.11 (the controller cannot move it)
    with pytest.raises(InfeasibleError) as err:
        hinfsyn(sp_example_2_11(), 1, 1, [{"kind": "halfplane", "alpha": 0.01}])
    assert "infeasible" in _one_line(err)
    with pytest.raises(InfeasibleError) as err:
        hinfsyn(sp_example_2_11(), 1, 1, [{"kind": "disk", "center": -5.0, "radius": 1.0},
                                         {"kind": "vstrip", "left": -1.0, "right": -0.5}])
    assert "empty" in _one_line(err)


def _plant(A, B1, B2, C1, C2, D11, D12, D21):
    A, B1, B2, C1, C2 = map(np.atleast_2d, (A, B1, B2, C1, C2))
    return control.ss(A, np.hstack([B1, B2]), np.vstack([C1, C2]),
                      np.block([[np.atleast_2d(D11), np.atleast_2d(D12)],
                                [np.atleast_2d(D21), np.zeros((C2.shape[0], B2.shape[1]))]]))


@pytest.mark.parametrize("P, words", [
    (_plant(-1, 1, 1, [[1], [0]], 1, [[0], [0]], [[0], [0]], 1), "D12"),
    (_plant(-1, [[1, 0]], 1, [[1], [0]], 1, [[0, 0], [0, 0]], [[0], [1]], [[0, 0]]), "D21"),
    (_plant(np.diag([1.0, -1.0]), [[1, 0], [1, 0]], [[0], [1]], [[1, 1], [0, 0]], [[1, 1]],
            np.zeros((2, 2)), [[0], [1]], [[0, 1]]), "stabilisable"),
    (_plant(np.diag([1.0, -1.0]), [[1, 0], [1, 0]], [[1], [1]], [[1, 1], [0, 0]], [[0, 1]],
            np.zeros((2, 2)), [[0], [1]], [[0, 1]]), "detectable"),
    # an integrator no control reaches
    (_plant([[0.0]], [[1, 0]], [[0.0]], [[1], [0]], [[1]], np.zeros((2, 2)), [[0], [1]], [[0, 1]]),
     "stabilisable"),
    (_plant([[-1.0, 0.0], [0.0, 0.0]], [[1, 0], [0, 0]], [[1], [0]], [[1, 0], [0, 0]], [[1, 1]],
            np.zeros((2, 2)), [[0], [1]], [[0, 1]]), "stabilisable"),
    # P12 = -1/(s+1) + 1 = s/(s+1): a zero at s = 0
    (_plant([[-1.0]], [[1, 0]], [[1]], [[-1], [0]], [[1]], np.zeros((2, 2)), [[1], [0]], [[0, 1]]),
     "imaginary axis"),
], ids=["D12-rank", "D21-rank", "unstabilisable", "undetectable", "integrator-not-stabilisable",
        "uncontrollable-integrator", "jw-zero"])
def test_bad_plants_one_line(P, words):
    with pytest.raises(PlantError) as err:
        hinfsyn(P, 1, 1)
    assert words in _one_line(err)


@pytest.mark.parametrize("region, words", [
    ([{"kind": "circle", "center": -1.0}], "kind"),
    ([{"kind": "disk", "center": -1.0}], "radius"),
    ([{"kind": "disk", "center": -1.0, "radius": 1.0, "alpha": 2.0}], "alpha"),
    ([{"kind": "disk", "center": "x", "radius": 1.0}], "number"),
    ({"kind": "disk"}, "list"),
])
def test_bad_region_one_line(region, words):
    with pytest.raises(ConfigError) as err:
        hinfsyn(random_plant(0)[0], 1, 1, region)
    assert words in _one_line(err)


def test_fallback_to_raw_optimum_when_resolve_fails(monkeypatch):
    real = conditioning.solve_lmis

    def no_resolve(*args, **kw):
        return None if kw.get("gamma_bound") is not None else real(*args, **kw)

    monkeypatch.setattr(conditioning, "solve_lmis", no_resolve)
    P, ny, nu = random_plant(0)
    K, CL, gamma, info = hinfsyn(P, ny, nu, [{"kind": "disk", "center": -3.0, "radius": 2.5}])
    assert info["recovery"] == "raw optimum" and gamma == info["gamma_optimal"]
    assert "re-solve" in info["conditioning"]["rejected"][0]
    assert info["conditioning"]["min_sv_I_minus_RS"] > 0 and info["conditioning"]["cond_RI"] >= 1
    independent_check(P, ny, nu, K, CL, gamma, info, lambda z: abs(z + 3.0) < 2.5)


def test_configs_design_through_hinfsyn(monkeypatch):
    calls = []
    real = hinf.hinfsyn

    def spy(*args, **kw):
        calls.append(kw.get("region"))
        return real(*args, **kw)

    monkeypatch.setattr(hinf, "hinfsyn", spy)
    # the paper's disk with its weights: `pneucascade synth configs/paper_rodless.toml --json`
    # before issue 19 (commit 023016b, when the shipped config had this disk)
    paper = ('controller.hinf.region=[{kind="disk",center=-300.0,radius=15.0}]',
             "controller.hinf.weight_control=4.714045e-3", "controller.hinf.weight_disturbance=212.132034")
    cfg = load_config(CONFIGS / "paper_rodless.toml", list(paper))
    d = hinf.design_inner(cfg.controller.hinf, cfg.controller.inner_sample_time_s)
    assert calls == [[{"kind": "disk", "center": -300.0, "radius": 15.0}]]
    assert math.isclose(d.gamma, 1.428357443953524, rel_tol=1e-3)
    assert math.isclose(d.gamma_optimal, 1.414215290806392, rel_tol=1e-3)
    # the shipped -150 disk with weights at omega_w = 150/sqrt(2) is the same problem in time
    # scaled by 2 (docs/design-notes.md, section 2), so its gamma is the same number
    shipped = load_config(CONFIGS / "paper_rodless.toml", [])
    d2 = hinf.design_inner(shipped.controller.hinf, shipped.controller.inner_sample_time_s)
    assert calls[-1] == [{"kind": "disk", "center": -150.0, "radius": 15.0}]
    assert math.isclose(d2.gamma, 1.428357443953524, rel_tol=1e-3)
