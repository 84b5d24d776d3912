"""``identify --plot DIR``: measured versus identified, one PNG per log, and the valve flow map."""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pneucascade.config import Config  # noqa: E402
from pneucascade.model import valve  # noqa: E402

from .estimate import Identification, free_run  # noqa: E402
from .logs import Log  # noqa: E402
from .model import symbolic_config  # noqa: E402


def _save(fig, path: Path) -> Path:
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    tmp.replace(path)
    return path


def plot_identification(cfg: Config, logs: list[Log], ident: Identification, folder: str | Path) -> list[Path]:
    """Write ``LOGSTEM_identified.png`` per log (position and both pressures, measured and the
    identified model run free from the log's first sample, driven by the logged voltage; a blocked
    log's run has the piston clamped) and ``valve_flow_map.png``."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    unit = "deg" if cfg.arm.type == "rotary" else "m"
    k = 180.0 / math.pi if cfg.arm.type == "rotary" else 1.0
    for log in logs:
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        sim = free_run(cfg, log, slice(0, log.n), ident.theta)
        axes[0].plot(log.t_s, log.position * k, lw=0.8, label="measured")
        if log.kind == "motion":
            axes[0].plot(log.t_s, sim[0] * k, lw=0.8, label="identified, free run")
        axes[0].set_ylabel(f"position [{unit}]")
        axes[0].legend(loc="best", fontsize=8)
        for ax, p, q, name in ((axes[1], log.p1_Pa, sim[1], "p1"), (axes[2], log.p2_Pa, sim[2], "p2")):
            ax.plot(log.t_s, p * 1e-5, lw=0.8, label=f"{name} measured")
            ax.plot(log.t_s, q * 1e-5, lw=0.8, label=f"{name} identified, free run")
            ax.set_ylabel(f"{name} [bar abs]")
            ax.legend(loc="best", fontsize=8)
        axes[2].set_xlabel("t [s]")
        fig.suptitle(f"{Path(log.name).name} ({log.kind})")
        written.append(_save(fig, out / f"{Path(log.name).stem}_identified.png"))
    # flow map q(u, p) into chamber 1, config versus identified
    u, p = ca.SX.sym("u"), ca.SX.sym("p")
    th = ca.DM(ident.theta)
    q_cfg = ca.Function("q", [u, p], [valve.chamber_mass_flows(cfg, u, p, p)[0]])
    q_id = ca.Function("q", [u, p], [valve.chamber_mass_flows(symbolic_config(cfg, th), u, p, p)[0]])
    us = np.linspace(-2.0, 2.0, 81)
    fig, ax = plt.subplots(figsize=(7, 5))
    for frac in (0.25, 0.5, 0.75):
        pp = cfg.supply.atmospheric_Pa + frac * (cfg.supply.pressure_Pa - cfg.supply.atmospheric_Pa)
        ax.plot(us, [float(q_cfg(x, pp)) * 1e3 for x in us], ls="--", lw=0.8, label=f"config, p = {pp * 1e-5:.2f} bar")
        ax.plot(us, [float(q_id(x, pp)) * 1e3 for x in us], lw=1.0, label=f"identified, p = {pp * 1e-5:.2f} bar")
    ax.set_xlabel("u [V rel. neutral]")
    ax.set_ylabel("q_m into chamber 1 [g/s]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    written.append(_save(fig, out / "valve_flow_map.png"))
    return written
