"""PNG plots of co-simulation runs (matplotlib, Agg backend, no display needed)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

RAD2DEG = 180.0 / math.pi
COLORS = {"cascade": "tab:blue", "sliding-mode": "tab:red", "pid": "tab:green"}


def plot_runs(runs: Sequence, path: str | Path, title: str | None = None) -> Path:
    """Position with its reference, linearized output (with the inner reference) and valve voltage
    of one or more runs of the same scenario, stacked on a shared time axis; writes ``path``."""
    path = Path(path)
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(9, 8), sharex=True,
                                        gridspec_kw={"height_ratios": [2, 1.3, 1]})
    first = runs[0].result
    ax1.plot(first.t, first.reference * RAD2DEG, color="k", lw=1.0, ls="--", label="reference")
    scale = 1e-5 if first.y_unit == "Pa" else 1.0
    yname = "p1 - p2 [bar]" if first.y_unit == "Pa" else "A1 p1 - A2 p2 [N]"
    for run in runs:
        r, c = run.result, COLORS.get(run.controller, None)
        label = f"{run.controller} ({run.controller_impl})"
        ax1.plot(r.t, r.theta * RAD2DEG, color=c, lw=1.2, label=label)
        ax2.plot(r.t, r.y * scale, color=c, lw=1.0, alpha=0.8, label=f"{run.controller}: measured")
        if np.any(np.isfinite(r.y_ref)):
            # drawn on top, in black dashes: the measured output tracks it closely and would hide it
            ax2.plot(r.t, r.y_ref * scale, color="k", lw=1.1, ls="--", dashes=(4, 2), zorder=3,
                     label=f"{run.controller}: inner reference")
        ax3.plot(r.t, r.volts, color=c, lw=0.8, label=run.controller)
    ax1.set_ylabel("arm angle [deg]")
    ax2.set_ylabel(yname)
    ax3.set_ylabel("valve command [V]")
    ax3.set_xlabel("time [s]")
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.3)
    ax1.legend(loc="best", fontsize=8)
    ax2.legend(loc="best", fontsize=7)
    if title:
        ax1.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_load_sweep(sweep: dict, path: str | Path, title: str | None = None) -> Path:
    """Overshoot, settling time and valve total variation against the payload [kg].

    ``sweep`` maps (controller, "told" | "untold") to a list of (payload_kg, Metrics). A run that
    never settled (``inf``) is drawn as a hollow marker on the top edge of the settling panel.
    """
    path = Path(path)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    panels = (("overshoot_pct", "overshoot (worst edge) [%]"), ("settling_time_s", "settling 2 % (worst edge) [s]"),
              ("valve_total_variation_V_per_s", "valve total variation [V/s]"))
    top = {}
    for (ctrl, mode), points in sorted(sweep.items()):
        m_kg = np.array([p for p, _ in points], dtype=float)
        style = "-o" if mode == "told" else "--s"
        for ax, (key, _) in zip(axes, panels):
            v = np.array([np.nan if getattr(m, key) is None else float(getattr(m, key)) for _, m in points])
            never = ~np.isfinite(v) & ~np.isnan(v)
            v = np.where(np.isfinite(v), v, np.nan)
            ax.plot(m_kg, v, style, color=COLORS.get(ctrl), ms=4, lw=1.2, label=f"{ctrl}, {mode}")
            if never.any():
                top.setdefault(key, []).append((m_kg[never], COLORS.get(ctrl), style[-1]))
    for ax, (key, label) in zip(axes, panels):
        for xs, color, marker in top.get(key, ()):
            lo, hi = ax.get_ylim()
            ax.plot(xs, np.full(xs.shape, hi), marker, mfc="none", color=color, ms=7, clip_on=False)
        ax.set_xlabel("payload at the tip [kg]")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_fault(runs: Sequence, free: Sequence, window: tuple[float, float], path: str | Path,
               title: str | None = None) -> Path:
    """One fault, controllers side by side: per column (one per run of ``runs``) the arm angle with
    the fault-free run of the same controller (``free``, same order) dashed, and the valve command;
    the fault's window ``(start_s, end_s)`` [s] shaded, the time axis around it. Writes ``path``."""
    path = Path(path)
    t0, t1 = window
    fig, axes = plt.subplots(2, len(runs), figsize=(6 * len(runs), 5.5), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [1.6, 1]})
    for j, (run, base) in enumerate(zip(runs, free)):
        r, b, c = run.result, base.result, COLORS.get(run.controller, None)
        sel = (r.t >= t0 - 0.2) & (r.t <= t1 + 0.6)
        ax1, ax2 = axes[0, j], axes[1, j]
        ax1.plot(r.t[sel], r.reference[sel] * RAD2DEG, color="k", lw=0.8, ls=":", label="reference")
        ax1.plot(b.t[sel], b.theta[sel] * RAD2DEG, color="0.5", lw=1.0, ls="--", label="fault-free")
        ax1.plot(r.t[sel], r.theta[sel] * RAD2DEG, color=c, lw=1.3, label=f"{run.controller}, with the fault")
        ax2.plot(r.t[sel], r.volts[sel], color=c, lw=0.9, label="command (NaN: not drawn)")
        ax2.plot(r.t[sel], r.volts_applied[sel], color="0.3", lw=0.6, alpha=0.7, label="applied by the DAC")
        for ax in (ax1, ax2):
            ax.axvspan(t0, t1, color="tab:orange", alpha=0.2, lw=0)
            ax.grid(True, alpha=0.3)
        ax1.set_title(f"{run.controller} ({run.controller_impl})", fontsize=10)
        ax1.set_ylabel("arm angle [deg]")
        ax2.set_ylabel("valve [V]")
        ax2.set_xlabel("time [s]")
        ax1.legend(loc="best", fontsize=7)
        ax2.legend(loc="best", fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path
