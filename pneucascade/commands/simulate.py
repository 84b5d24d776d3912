"""``pneucascade simulate CONFIG --scenario NAME [--controller C] [--impl I] [--json] [--plot F]``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .common import config_from_args, print_json


def run(args: Any) -> int:
    from ..cosim.scenarios import get_scenario

    get_scenario(args.scenario)          # an unknown name fails before any work
    cfg = config_from_args(args)
    if args.plot:                         # so is a plot that could not be written
        plot = Path(args.plot)
        if plot.suffix.lower() != ".png":
            raise ConfigError("--plot", args.plot, "must be a file name ending in .png")
        if plot.is_dir() or not plot.parent.is_dir():
            raise ConfigError("--plot", args.plot, "must be a PNG file name in an existing folder")
    from ..cosim.run import simulate

    impl = args.impl if args.controller == "cascade" else "python"
    result = simulate(cfg, args.scenario, args.controller, impl)
    written = None
    if args.plot:
        from ..cosim.plots import plot_runs

        written = plot_runs([result], args.plot, f"{cfg.name}: {args.scenario} ({result.scenario.figure})")
    if args.json:
        print_json({**result.to_json(), **({"plot": str(written)} if written else {})})
    else:
        from ..cosim.metrics import format_metric as fmt

        m = result.metrics
        unit = (lambda v, u: f" {u}" if v is not None and fmt(v, "g") != "never" else "")
        print(f"{cfg.name} {args.scenario} ({result.scenario.figure}), {args.controller} [{result.controller_impl}]")
        for label, v, spec, u in (("rise time (10-90 %)", m.rise_time_s, ".4f", "s"),
                                  ("settling time (2 %)", m.settling_time_s, ".4f", "s"),
                                  ("overshoot", m.overshoot_pct, ".2f", "%"),
                                  ("steady-state error", m.steady_state_error_deg, ".4f", "deg"),
                                  ("limit cycle", m.limit_cycle_deg, ".4f", "deg")):
            print(f"  {label:<22}{fmt(v, spec)}{unit(v, u)}")
        if m.disturbances:
            print(f"  {'load peak deviation':<22}{fmt(m.disturbance_peak_deg, '.4f')}{unit(m.disturbance_peak_deg, 'deg')}")
            print(f"  {'load recovery (2 %)':<22}{fmt(m.disturbance_recovery_s, '.4f')}"
                  f"{unit(m.disturbance_recovery_s, 's')}")
        print(f"  RMS / max error       {m.rms_error_deg:.4f} / {m.max_error_deg:.4f} deg")
        print(f"  valve saturated       {100 * m.saturation_fraction:.1f} % of samples")
        print(f"  wall time             {result.result.wall_seconds:.3f} s "
              f"({result.result.realtime_factor:.0f}x real time)")
        if written:
            print(f"  plot                  {written}")
    return 0
