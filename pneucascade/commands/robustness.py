"""``pneucascade robustness CONFIG --samples N [--seed S] [--jobs J | --scheduler ADDRESS] [--json] [--out DIR]``.

``--jobs`` is >= 1; without it every local core is used. ``--scheduler HOST:PORT`` runs the
samples on an existing Dask cluster instead (cosim/campaign.py, docs/campaigns.md).

Monte-Carlo robustness of the generated cascade over perturbed testbeds (cosim/robustness.py):
prints the fraction of samples meeting the paper's 1 deg precision goal. A progress bar goes to
stderr. ``--out DIR`` writes ``NAME_robustness.png`` (histogram) and ``NAME_robustness.json``
(every sample), both complete or not at all.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from pneucascade.errors import ConfigError
from .common import check_out_folder, config_from_args, print_json

MAX_SAMPLES = 1_000_000


class ProgressBar:
    """A one-line progress bar on stderr (redrawn in place on a terminal, else every 10 %)."""

    def __init__(self, label: str, stream: Any = None) -> None:
        self.label, self.stream = label, stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self.last_decile = -1

    def __call__(self, done: int, total: int) -> None:
        decile = 10 * done // total
        if not self.tty and decile == self.last_decile and done != total:
            return
        self.last_decile = decile
        width = 30
        filled = width * done // total
        elapsed = time.perf_counter() - self.start
        eta = elapsed / done * (total - done) if done else 0.0
        line = (f"{self.label} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} "
                f"{100 * done / total:3.0f}% {elapsed:.0f} s elapsed, {eta:.0f} s left")
        self.stream.write(("\r" + line) if self.tty else (line + "\n"))
        if self.tty and done == total:
            self.stream.write("\n")
        self.stream.flush()


def check_engine_args(args: Any) -> None:
    """``--jobs`` in [1, 4 x cores] and a ``--scheduler`` that looks like HOST:PORT."""
    if args.scheduler is not None:
        addr = args.scheduler.split("://", 1)[-1]
        host, _, port = addr.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ConfigError("--scheduler", args.scheduler, "must be HOST:PORT of a Dask scheduler, e.g. 127.0.0.1:8786")
    if args.jobs is not None and not 1 <= args.jobs <= 4 * (os.cpu_count() or 1):
        raise ConfigError("--jobs", str(args.jobs),
                          f"must be an integer in [1, {4 * (os.cpu_count() or 1)}] (omit it for every local core)")


def _check_args(args: Any) -> None:
    if not 1 <= args.samples <= MAX_SAMPLES:
        raise ConfigError("--samples", str(args.samples), f"must be an integer in [1, {MAX_SAMPLES}]")
    check_engine_args(args)
    if args.seed < 0:
        raise ConfigError("--seed", str(args.seed), "must be >= 0")
    if args.out:
        check_out_folder("--out", args.out)


def _write_outputs(res: Any, out: Path) -> list[Path]:
    """Write the PNG and the JSON into ``out`` through temporary files: all or nothing."""
    import json

    from pneucascade.cosim.robustness import histogram_png

    try:
        out.mkdir(parents=True, exist_ok=True)
        png, js = out / f"{res.config_name}_robustness.png", out / f"{res.config_name}_robustness.json"
        with tempfile.TemporaryDirectory(prefix=".robustness-", dir=out) as tmp:
            tmp_png = histogram_png(res, Path(tmp) / png.name)
            tmp_js = Path(tmp) / js.name
            tmp_js.write_text(json.dumps(res.to_json(), indent=1, allow_nan=False) + "\n")
            os.replace(tmp_png, png)
            os.replace(tmp_js, js)
    except OSError as err:
        raise ConfigError("--out", str(out), f"cannot be written ({err.strerror or err})") from None
    return [png, js]


def run(args: Any) -> int:
    _check_args(args)
    cfg = config_from_args(args)
    from pneucascade.cosim.robustness import run_robustness

    res = run_robustness(cfg, args.samples, seed=args.seed, jobs=args.jobs or 0,
                         progress=ProgressBar(f"robustness {cfg.name}"), scheduler=args.scheduler)
    written = _write_outputs(res, Path(args.out)) if args.out else []
    if args.json:
        print_json({**res.summary(), "files": [str(p) for p in written]})
        return 0
    s = res.summary()
    pct = s["precision_deg"]
    where = "processes" if s["backend"] == "local" else f"Dask workers at {s['backend']}"
    print(f"{cfg.name}: {s['samples']} perturbed testbeds ({s['scenario']}), {s['jobs']} {where}, "
          f"{s['wall_seconds']:.1f} s")
    print(f"  meet the {s['goal_deg']:g} deg precision goal: {100 * s['fraction_meeting_goal']:.1f} %")
    print(f"  precision [deg]: median {pct['p50']:.3g}, 5 % {pct['p5']:.3g}, 95 % {pct['p95']:.3g}; "
          f"failed simulations {s['failed_simulations']}")
    for p in written:
        print(f"  wrote {p}")
    return 0
