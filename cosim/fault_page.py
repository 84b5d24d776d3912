"""The report's fault page (issue 16, item 5): one plot per fault kind of :mod:`cosim.faults`,
the fault window shaded, the cascade (generated C) and the sliding mode side by side.

Every run is the ``pulse`` cut at :data:`DURATION_S` (its +15 deg edge at 0.5 s and the plateau
before the GPC previews the 2.5 s edge); the faults land mid-plateau (1.2 s, the supply drop at
1.0 s for 0.5 s) or in the move (the 30 ms encoder dropout just after the edge, the DAC hold at
0.48 s), as in the goal tests (tests/test_cosim_fault_goals.py).
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Sequence

import numpy as np

from pneucascade.config import Config

from .faults import KINDS, parse_fault
from .run import simulate

DURATION_S = 2.3
PAGE_FAULTS = ("p1-dropout@1.2+0.05", "p2-dropout@1.2+0.05", "p1-stuck@1.2+0.05", "p2-stuck@1.2+0.05",
               "encoder-dropout@0.5+0.03", "encoder-glitch@1.2:0.01", "encoder-stuck@1.2+0.05",
               "supply-drop@1.0+0.5:4e5", "dac-hold@0.48+0.03", "reset@1.2")
CONTROLLERS = ("cascade", "sliding-mode")
STATUS_NAMES = ((1, "SATURATED"), (2, "BAD_INPUT"), (4, "SINGULAR"), (8, "REF_LIMITED"), (16, "SENSOR_FAULT"))

assert sorted(f.split("@")[0] for f in PAGE_FAULTS) == sorted(KINDS)   # one plot per kind


def _flags(word: int) -> str:
    return ", ".join(n for bit, n in STATUS_NAMES if word & bit) or "none"


def fault_section(cfg: Config, out: Path, faults: Sequence[str] = PAGE_FAULTS) -> str:
    """One config's part of the page: a figure and a line of numbers per fault (HTML)."""
    from .plots import plot_fault

    free = [simulate(cfg, "pulse", c, duration_s=DURATION_S) for c in CONTROLLERS]
    ts = cfg.controller.inner_sample_time_s
    parts = [f"<h2>{html.escape(cfg.name)}</h2>"]
    for spec in faults:
        f = parse_fault(spec, DURATION_S, ts, cfg.supply.atmospheric_Pa, cfg.supply.pressure_Pa)
        runs = [simulate(cfg, "pulse", c, faults=(spec,), duration_s=DURATION_S) for c in CONTROLLERS]
        window = (f.start_s, f.start_s + f.duration_s)
        png = plot_fault(runs, free, window, out / f"{cfg.name}_fault_{f.kind}.png", f"{cfg.name}: {spec}")
        k0, k1 = int(round(window[0] / ts)), int(round(window[1] / ts))
        cells = []
        for run, base in zip(runs, free):
            r = run.result
            gap = float(np.nanmax(np.abs(r.theta - base.result.theta))) * 180.0 / np.pi
            flags = _flags(int(np.bitwise_or.reduce(r.status[k0:k1 + 5]))) if run.controller == "cascade" else "n/a"
            cells.append(f"<b>{html.escape(run.controller)}</b>: largest gap to the fault-free run {gap:.2f} deg, "
                         f"status during the fault: {flags}")
        parts.append(f"<h3>{html.escape(f.kind)}: <code>{html.escape(spec)}</code></h3><img src='{png.name}'>"
                     f"<p>{'; '.join(cells)}.</p>")
    return "\n".join(parts)


def write_fault_page(cfgs: Sequence[Config], out: Path, head: str) -> Path:
    """``out/faults.html`` for ``cfgs``; ``head`` is the report's own document head (styles, meta)."""
    body = [head, "<h1>Faults in the loop</h1>",
            "<p>Each fault of <code>simulate --fault</code> (docs/cosim.md, docs/firmware.md \"Faults\") on the "
            f"pulse, cut at {DURATION_S:g} s. Shaded: the fault's window. Dashed: the same controller's fault-free "
            "run (the same noise). Left the cascade in generated C, right the sliding-mode baseline, which has no "
            "fault handling (a NaN command is not drawn; the DAC then puts out mid-scale).</p>"]
    body += [fault_section(cfg, out) for cfg in cfgs]
    body.append("</body></html>")
    page = out / "faults.html"
    tmp = out / ".faults.html.tmp"
    tmp.write_text("\n".join(body), encoding="utf-8")
    tmp.replace(page)
    return page
