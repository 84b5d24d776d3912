"""``pneucascade hinfsyn PLANT.toml --nmeas N --ncon M [--region JSON] [--json]``.

PLANT.toml holds the generalized plant as ``control.hinfsyn`` takes it, one StateSpace with
inputs (w, u) and outputs (e, y)::

    A = [[-1.0, 0.0], [1.0, -2.0]]     # n x n, rows
    B = [[...], ...]                   # n x (nw + ncon)
    C = [[...], ...]                   # (ne + nmeas) x n
    D = [[...], ...]                   # (ne + nmeas) x (nw + ncon)
    nmeas = 1                          # optional here, --nmeas wins
    ncon = 1                           # optional here, --ncon wins
    region = [{kind = "disk", center = -300.0, radius = 15.0}]   # optional, --region wins
    solver = "clarabel"                # optional

Times in seconds, poles in rad/s. A bad file, bad plant or infeasible region: one line, exit 2.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from pneucascade.errors import ConfigError
from .common import print_json


def _matrix(doc: dict, key: str, source: str) -> np.ndarray:
    if key not in doc:
        raise ConfigError(source, key, "missing (A, B, C and D are required, as lists of rows)")
    try:
        m = np.array(doc[key], dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(source, key, "must be a list of rows of numbers of equal length") from None
    if m.ndim != 2:
        raise ConfigError(source, key, f"must be a list of rows (a matrix), got {m.ndim} dimension(s)")
    return m


def load_plant(path: str) -> tuple[dict, Any]:
    """The TOML document and the ``control.StateSpace`` it describes (ConfigError when bad)."""
    import control

    source = str(path)
    try:
        doc = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(source, "file", "not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(source, "file", f"cannot be read ({err})") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(source, "file", f"is not valid TOML ({err})") from None
    A, B, C, D = (_matrix(doc, k, source) for k in "ABCD")
    n = A.shape[0]
    if A.shape != (n, n) or n == 0:
        raise ConfigError(source, "A", f"must be square and non-empty (got {A.shape[0]}x{A.shape[1]})")
    if B.shape[0] != n:
        raise ConfigError(source, "B", f"must have {n} rows like A (got {B.shape[0]})")
    if C.shape[1] != n:
        raise ConfigError(source, "C", f"must have {n} columns like A (got {C.shape[1]})")
    if D.shape != (C.shape[0], B.shape[1]):
        raise ConfigError(source, "D", f"must be {C.shape[0]}x{B.shape[1]} (rows of C x columns of B), "
                          f"got {D.shape[0]}x{D.shape[1]}")
    for k, m in zip("ABCD", (A, B, C, D)):
        if not np.all(np.isfinite(m)):
            raise ConfigError(source, k, "contains NaN or inf")
    return doc, control.ss(A, B, C, D)


def _count(value: Any, flag: str, doc: dict, key: str, source: str) -> int:
    if value is None:
        value = doc.get(key)
    if value is None:
        raise ConfigError(source, key, f"missing: give {flag} N or {key} = N in the file")
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(source, key, f"must be an integer (got {value!r})")
    return value


def run(args: Any) -> int:
    from pneucascade.synthesis.regional import hinfsyn

    source = str(args.plant)
    doc, P = load_plant(args.plant)
    nmeas = _count(args.nmeas, "--nmeas", doc, "nmeas", source)
    ncon = _count(args.ncon, "--ncon", doc, "ncon", source)
    region = doc.get("region")
    if args.region is not None:
        try:
            region = json.loads(args.region)
        except json.JSONDecodeError as err:
            raise ConfigError("--region", "region", f"is not valid JSON ({err.msg} at column {err.colno})") from None
    solver = doc.get("solver", "clarabel")
    if solver not in ("clarabel", "scs"):
        raise ConfigError(source, "solver", f"must be 'clarabel' or 'scs' (got {solver!r})")
    K, CL, gamma, info = hinfsyn(P, nmeas, ncon, region=region, solver=solver)
    out = {
        "convention": "u = K(s) y (lower LFT, as control.hinfsyn); poles in rad/s; times in s",
        "gamma": gamma, "gamma_optimal": info["gamma_optimal"], "hinf_norm": info["hinf_norm"],
        "poles": [[float(z.real), float(z.imag)] for z in np.sort_complex(info["poles"])],
        "region": info["region"].to_json() if info["region"] is not None else None,
        "K": {"A": np.asarray(K.A).tolist(), "B": np.asarray(K.B).tolist(),
              "C": np.asarray(K.C).tolist(), "D": np.asarray(K.D).tolist()},
        "recovery": info["recovery"], "conditioning": info["conditioning"],
        "solver": info["solver"], "solve_seconds": info["solve_seconds"], "total_seconds": info["total_seconds"],
    }
    if args.json:
        print_json(out)
        return 0
    where = info["region"].describe() if info["region"] is not None else "open left half-plane"
    c = info["conditioning"]
    print(f"H-infinity synthesis, u = K(s) y: {P.nstates} plant states, nmeas {nmeas}, ncon {ncon}")
    print(f"  region: {where}")
    print(f"  gamma {gamma:.6g} (LMI optimum {info['gamma_optimal']:.6g}), ||T_we||inf {info['hinf_norm']:.6g} "
          "(slycot AB13DD)")
    print("  closed-loop poles [rad/s]: " + ", ".join(f"{z.real:.5g}{z.imag:+.4g}j" if z.imag else f"{z.real:.5g}"
                                                     for z in np.sort_complex(info["poles"])))
    print(f"  recovery: {info['recovery']}, t {c['t']:.3g}, sigma_min(I - RS) {c['min_sv_I_minus_RS']:.3g}, "
          f"time scale {c['time_scale_rad_s']:.4g} rad/s, balanced {c['balanced']}")
    print(f"  controller order {K.nstates}; solver {info['solver']}, {info['total_seconds']:.3g} s")
    return 0
