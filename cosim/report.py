"""The HTML report: every scenario for every controller, per config, beside the paper's numbers."""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Sequence

import numpy as np

from pneucascade.config import Config

from .plots import plot_runs, plt
from .run import CONTROLLERS, Run, simulate, with_overrides
from .metrics import format_metric
from .scenarios import SCENARIO_NAMES, get_scenario

# The paper's measured values (section IV), per scenario: (metric key, text).
PAPER = {
    "pulse": {"rise_time_s": "0.045", "settling_time_s": "0.24", "steady_state_error_deg": "< 0.05 (neg.), < 0.2 (pos.)"},
    "high-gain-step": {"steady_state_error_deg": "0.02", "limit_cycle_deg": "removed"},
    "load-step": {"steady_state_error_deg": "< 0.1"},
    "chirp": {"rms_error_deg": "cascade clearly below sliding mode (Fig. 10)"},
    "unmodeled-mass": {"rms_error_deg": "cascade clearly below sliding mode (Fig. 11)"},
}
COLUMNS = (("rise_time_s", "rise [s]", ".4f"), ("settling_time_s", "settling 2 % [s]", ".3f"),
           ("overshoot_pct", "overshoot [%]", ".1f"), ("steady_state_error_deg", "steady-state error [deg]", ".4f"),
           ("limit_cycle_deg", "limit cycle [deg]", ".3f"), ("rms_error_deg", "RMS error [deg]", ".3f"),
           ("max_error_deg", "max error [deg]", ".2f"), ("saturation_fraction", "valve saturated", ".1%"),
           ("disturbance_peak_deg", "load: peak deviation [deg]", ".3f"),
           ("disturbance_recovery_s", "load: recovery 2 % [s]", ".3f"),
           # issue 10: the valve and the air (docs/cosim.md)
           ("valve_total_variation_V_per_s", "valve TV [V/s]", ".0f"),
           ("plateau_valve_total_variation_V_per_s", "plateau valve TV [V/s]", ".1f"),
           ("valve_jump_fraction", "valve jumps > 1 V", ".1%"), ("air_consumption_NL", "air [NL]", ".1f"))


# Marks an index.html as a pneucascade report: `pneucascade report` overwrites only such a file.
GENERATOR_META = "<meta name='generator' content='pneucascade report'>"


def _fmt(v, spec: str) -> str:
    """``n/a`` for a metric that does not apply, ``never`` for a time that never came (as in
    ``pneucascade simulate``)."""
    return format_metric(v, spec)


def _inside(region, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """1.0 where ``x + iy`` is in the LMI region (``f_D(z) < 0``, as ``region.contains``), else 0.0;
    shape (len(ys), len(xs)). All points at once: one batched Hermitian eigenvalue problem."""
    alpha, beta = np.asarray(region.alpha, float), np.asarray(region.beta, float)
    z = (xs[None, :] + 1j * ys[:, None]).reshape(-1, 1, 1)
    f = alpha[None] + z * beta[None] + np.conj(z) * beta.T[None]
    top = np.linalg.eigvalsh(0.5 * (f + np.conj(np.swapaxes(f, 1, 2))))[:, -1]
    return (top < 0.0).astype(float).reshape(len(ys), len(xs))


def pole_map(cfg: Config, path: Path, title: str | None = None) -> Path:
    """Fig. 7 style: the LMI region (shaded, with a legend entry) and the inner loop's closed-loop
    poles. ``title`` defaults to "NAME: inner-loop poles and LMI region"."""
    from matplotlib.patches import Patch

    from .cascade import design

    _, syn, _ = design(cfg)
    hinf = syn.hinf
    poles = np.asarray(hinf.poles).reshape(-1)
    re_lo = min(-1.0, float(np.min(poles.real)) * 1.6)
    span = max(abs(re_lo), 10.0)
    xs = np.linspace(re_lo, 0.1 * span, 480)
    ys = np.linspace(-0.5 * span, 0.5 * span, 360)
    inside = _inside(hinf.region, xs, ys)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    fill, edge = "#4c9fd6", "#1f5f8b"
    ax.contourf(xs, ys, inside, levels=[0.5, 1.5], colors=[fill], alpha=0.55)
    ax.contour(xs, ys, inside, levels=[0.5], colors=[edge], linewidths=1.2)
    ax.plot(poles.real, poles.imag, "rx", ms=9, mew=2, label="closed-loop poles", zorder=3)
    ax.axvline(0, color="k", lw=0.8)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_aspect("equal")   # a disk looks like a disk
    ax.set_xlabel("Re [rad/s]")
    ax.set_ylabel("Im [rad/s]")
    ax.set_title(title or f"{cfg.name}: inner-loop poles and LMI region", fontsize=10)
    handles, _ = ax.get_legend_handles_labels()
    handles.insert(0, Patch(facecolor=fill, edgecolor=edge, alpha=0.55, label="LMI region (pole set)"))
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def inner_bode(cfg: Config, path: Path) -> Path:
    """Bode plot of the inner loop: controller K(s) and closed loop y / y_ref."""
    from scipy import signal

    from .cascade import design

    _, syn, _ = design(cfg)
    h = syn.hinf
    w = np.logspace(0, 4.5, 400)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    for num, den, label in ((h.num, h.den, "K(s)"), (h.closed_loop_num, h.closed_loop_den, "closed loop y / y_ref")):
        _, resp = signal.freqs(np.asarray(num, float), np.asarray(den, float), worN=w)
        a1.semilogx(w, 20 * np.log10(np.abs(resp) + 1e-300), label=label)
        a2.semilogx(w, np.degrees(np.unwrap(np.angle(resp))), label=label)
    nyq = math.pi / cfg.controller.inner_sample_time_s
    for ax in (a1, a2):
        ax.axvline(nyq, color="gray", ls="--", lw=0.8)
        ax.grid(True, which="both", alpha=0.3)
    a1.set_ylabel("magnitude [dB]")
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency [rad/s] (dashed: inner Nyquist)")
    a1.legend(fontsize=8)
    a1.set_title(f"{cfg.name}: inner loop")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _synthesis_summary(cfg: Config) -> str:
    from .cascade import design

    _, syn, _ = design(cfg)
    h, g = syn.hinf, syn.gpc
    poles = ", ".join(f"{complex(p):.1f}" for p in np.asarray(h.poles).reshape(-1))
    num = ", ".join(f"{v:.4g}" for v in np.asarray(h.num).reshape(-1))
    den = ", ".join(f"{v:.4g}" for v in np.asarray(h.den).reshape(-1))
    return (f"<p>K(s) = [{num}] / [{den}] (descending s); closed-loop poles {poles} rad/s; "
            f"γ (LMI) {h.gamma:.4g}, independent H∞ norm {h.hinf_norm:.4g}; GPC N2 = {g.N2}, "
            f"lambda = {g.lambda_:g}, Ts = {g.Ts:g} s; inner sample {cfg.controller.inner_sample_time_s:g} s.</p>")


def _provenance(cfgs: Sequence[Config]) -> str:
    """The line that says what made the report: tool version, each config's hash, the date (UTC).
    The report is not committed, so a date does not break any determinism."""
    import datetime

    from pneucascade import __version__
    from pneucascade.config import config_hash

    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    hashes = "; ".join(f"{html.escape(c.name)} config hash {config_hash(c)[:16]}" for c in cfgs)
    return f"<p class='prov'>pneucascade {html.escape(__version__)}; {hashes}; written {when}.</p>"


def write_report(cfgs: Sequence[Config], out: Path, robustness_samples: int = 0, with_load_sweep: bool = True,
                 with_faults: bool = True) -> Path:
    """Run everything and write ``out/index.html`` with its PNGs; returns the index path.

    ``robustness_samples`` > 0 adds, per config, the Monte-Carlo robustness study of
    :mod:`cosim.robustness` with its histogram. ``with_load_sweep`` adds, per config, the pulse with
    0 to 5 kg at the tip, told and untold (:func:`load_sweep_section`). ``with_faults`` writes the
    fault page ``out/faults.html`` (:mod:`cosim.fault_page`) and links it from the index.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    parts = ["<!doctype html><html><head><meta charset='utf-8'>" + GENERATOR_META +
             "<title>pneucascade co-simulation report</title>",
             "<style>body{font-family:sans-serif;max-width:1200px;margin:auto}table{border-collapse:collapse;"
             "font-size:13px}td,th{border:1px solid #bbb;padding:3px 6px;text-align:right}"
             "th{background:#eee}td.l{text-align:left}img{max-width:100%}</style></head><body>",
             "<h1>pneucascade: co-simulation of the generated C against the nonlinear testbed</h1>",
             "<p>Chikh et al., section IV, Figs. 6-11. Plant: the nonlinear testbed model (ISO 6358 valve "
             "with spool dynamics, friction, gravity, end stops, added mass), integrated with RK4; encoder "
             "quantisation, pressure noise, DAC quantisation and a one-sample computation delay (docs/cosim.md). "
             "The cascade is the generated C controller itself; the sliding-mode and PID baselines run in "
             "Python.</p>", _provenance(cfgs)]
    if with_faults:
        from .fault_page import write_fault_page

        fault_page = write_fault_page(cfgs, out, parts[0] + parts[1])
        parts.append(f"<p><a href='{fault_page.name}'>Faults in the loop</a>: every fault kind of "
                     "<code>simulate --fault</code>, cascade and sliding mode side by side.</p>")
    for cfg in cfgs:
        parts.append(f"<h2>{html.escape(cfg.name)}</h2><p>{html.escape(cfg.description)}</p>")
        parts.append("<h3>Synthesis summary</h3>")
        pm = pole_map(cfg, out / f"{cfg.name}_poles.png")
        bd = inner_bode(cfg, out / f"{cfg.name}_bode.png")
        hg = with_overrides(cfg, get_scenario("high-gain-step").design_overrides)
        pm2 = pole_map(hg, out / f"{cfg.name}_poles_high_gain.png",
                       title=f"{cfg.name}, high-gain design (high-gain-step): inner-loop poles and LMI region")
        parts.append(_synthesis_summary(cfg))
        parts.append(f"<img src='{pm.name}' width='45%'> <img src='{pm2.name}' width='45%'> "
                     f"<img src='{bd.name}' width='45%'>")
        rows = []
        for name in SCENARIO_NAMES:
            sc = get_scenario(name)
            runs: list[Run] = [simulate(cfg, name, c) for c in CONTROLLERS]
            png = plot_runs(runs, out / f"{cfg.name}_{name}.png", f"{cfg.name}: {name} ({sc.figure})")
            parts.append(f"<h3>{html.escape(name)} ({sc.figure}): {html.escape(sc.description)}</h3>"
                         f"<img src='{png.name}'>")
            parts.append(valve_sentence(runs))
            for r in runs:
                cells = "".join(f"<td>{_fmt(getattr(r.metrics, k), f)}</td>" for k, _, f in COLUMNS)
                rows.append(f"<tr><td class='l'>{name}</td><td class='l'>{r.controller} ({r.controller_impl})</td>"
                            f"{cells}<td>{r.result.realtime_factor:.0f}x</td></tr>")
            paper = PAPER.get(name, {})
            cells = "".join(f"<td>{html.escape(paper.get(k, ''))}</td>" for k, _, _ in COLUMNS)
            rows.append(f"<tr style='background:#ffd'><td class='l'>{name}</td><td class='l'>paper (hardware)</td>"
                        f"{cells}<td></td></tr>")
        head = "".join(f"<th>{h}</th>" for _, h, _ in COLUMNS)
        parts.append(f"<h3>Metrics beside the paper's measured values</h3><table><tr><th>scenario</th>"
                     f"<th>controller</th>{head}<th>real time</th></tr>{''.join(rows)}</table>")
        parts.append(valve_note())
        if with_load_sweep:
            parts.append(load_sweep_section(cfg, out))
        if robustness_samples > 0:
            from .robustness import report_section

            parts.append(report_section(cfg, robustness_samples, out))
    parts.append("</body></html>")
    index = out / "index.html"
    index.write_text("\n".join(parts), encoding="utf-8")
    return index


# ---- issue 10: the valve, the air and the load sweep --------------------------------------------

QUIET_PLATEAU_V_PER_S = 10.0      # issue 10's plateau goal: a valve this calm at rest is "quiet"
SWEEP_PAYLOADS_KG = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
SWEEP_CONTROLLERS = ("cascade", "sliding-mode")


def valve_sentence(runs: Sequence[Run]) -> str:
    """One HTML sentence per run of a scenario on what the valve does, from its metrics."""
    parts = []
    for r in runs:
        m = r.metrics
        pl = m.plateau_valve_total_variation_V_per_s
        if pl is None:
            rest = "no plateau"
        else:
            rest = f"{'quiet' if pl <= QUIET_PLATEAU_V_PER_S else 'busy'} on the plateaus ({pl:.1f} V/s)"
        air = "" if m.air_consumption_NL is None else f", {m.air_consumption_NL:.1f} NL of air"
        parts.append(f"<b>{html.escape(r.controller)}</b>: valve {rest}, {m.valve_total_variation_V_per_s:.0f} V/s "
                     f"over the run, {100 * m.valve_jump_fraction:.1f} % of samples jump &gt; 1 V, "
                     f"{100 * m.saturation_fraction:.1f} % on a rail{air}.")
    return "<p>" + " ".join(parts) + "</p>"


def valve_note() -> str:
    """What the valve columns of the metrics table mean (HTML)."""
    return ("<p>Valve TV: sum of |v(k) - v(k-1)| of the commanded voltage at the 1 kHz controller rate over "
            "the time; plateau valve TV: the same over the steady-state windows (last 0.5 s of each plateau); "
            "jumps: share of samples whose command moves by more than 1 V; air: drawn from the supply, normal "
            "litres (ISO 8778); docs/cosim.md. The sentence under each scenario calls the valve quiet on the "
            f"plateaus at &le; {QUIET_PLATEAU_V_PER_S:g} V/s (issue 10's plateau goal).</p>")


def load_sweep(cfg: Config, payloads: Sequence[float] = SWEEP_PAYLOADS_KG,
               controllers: Sequence[str] = SWEEP_CONTROLLERS, scenario: str = "pulse") -> dict:
    """``{(controller, "told" | "untold"): [(payload_kg, Metrics or None), ...]}`` on ``scenario``.

    Told: ``simulate(..., payload_kg=M)``; untold: ``plant.added_tip_mass_kg`` raised by M. At
    M = 0 both are the same run (computed once). ``None``: the testbed blew up.
    """
    out: dict = {}
    for ctrl in controllers:
        told, untold = [], []
        for m_kg in payloads:
            try:
                a = simulate(cfg, scenario, ctrl, payload_kg=m_kg).metrics
            except FloatingPointError:
                a = None
            if m_kg == 0.0:
                b = a
            else:
                heavier = with_overrides(cfg, (f"plant.added_tip_mass_kg={cfg.plant.added_tip_mass_kg + m_kg!r}",),
                                         "load sweep")
                try:
                    b = simulate(heavier, scenario, ctrl).metrics
                except FloatingPointError:
                    b = None
            told.append((m_kg, a))
            untold.append((m_kg, b))
        out[(ctrl, "told")] = told
        out[(ctrl, "untold")] = untold
    return out


def load_sweep_section(cfg: Config, out: Path, payloads: Sequence[float] = SWEEP_PAYLOADS_KG) -> str:
    """The load-sweep section of the report: a 3-panel figure and its table (``pulse``)."""
    import time

    from .cascade import CascadeInLoop
    from .plots import plot_load_sweep

    payloads = [p for p in payloads if p <= cfg.load.max_payload_kg]
    start = time.perf_counter()
    sweep = load_sweep(cfg, payloads)
    wall = time.perf_counter() - start
    ok = {k: [(p, m) for p, m in v if m is not None] for k, v in sweep.items()}
    png = plot_load_sweep(ok, out / f"{cfg.name}_load_sweep.png", f"{cfg.name}: pulse with a payload at the tip")
    head = "".join(f"<th>{p:g} kg</th>" for p in payloads)
    rows = []
    for (ctrl, mode), points in sweep.items():
        cells = []
        for _, m in points:
            if m is None:
                cells.append("<td>blew up</td>")
            else:
                settle = _fmt(m.settling_time_s, '.3f')
                settle = settle if settle == "never" else f"{settle} s"
                cells.append(f"<td>{_fmt(m.overshoot_pct, '.1f')} % / {settle} / "
                             f"{_fmt(m.valve_total_variation_V_per_s, '.0f')} V/s</td>")
        rows.append(f"<tr><td class='l'>{ctrl}</td><td class='l'>{mode}</td>{''.join(cells)}</tr>")
    told_note = ("The cascade is told through its <code>set_payload</code>." if hasattr(CascadeInLoop, "set_payload")
                 else "<b>The cascade has no <code>set_payload</code> yet</b> (issue 10, the controller part): "
                      "its told and untold rows are the same runs.")
    return (f"<h3>Load sweep: pulse with 0 to {max(payloads):g} kg at the tip</h3>"
            "<p>Told: <code>simulate --payload-kg M</code> (the mass is in the testbed and the controller "
            "knows it: the sliding mode through its model mass). Untold: "
            "<code>--set plant.added_tip_mass_kg=M</code>. Overshoot and settling are the worst over the "
            f"pulse's four edges; a hollow marker on the top edge: never settled. {told_note} "
            f"{len(SWEEP_CONTROLLERS) * (2 * len(payloads) - (0.0 in payloads))} runs in {wall:.1f} s.</p>"
            f"<img src='{png.name}'><table><tr><th>controller</th><th>payload</th>{head}</tr>{''.join(rows)}</table>"
            "<p>Cells: overshoot / settling / valve total variation.</p>")
