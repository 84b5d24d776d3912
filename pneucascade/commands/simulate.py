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
        m = result.metrics
        fmt = (lambda v, spec: "n/a" if v is None else format(v, spec))
        print(f"{cfg.name} {args.scenario} ({result.scenario.figure}), {args.controller} [{result.controller_impl}]")
        print(f"  rise time (10-90 %)   {fmt(m.rise_time_s, '.4f')} s")
        print(f"  settling time (2 %)   {fmt(m.settling_time_s, '.4f')} s")
        print(f"  overshoot             {fmt(m.overshoot_pct, '.2f')} %")
        print(f"  steady-state error    {fmt(m.steady_state_error_deg, '.4f')} deg")
        print(f"  limit cycle           {fmt(m.limit_cycle_deg, '.4f')} deg")
        print(f"  RMS / max error       {m.rms_error_deg:.4f} / {m.max_error_deg:.4f} deg")
        print(f"  valve saturated       {100 * m.saturation_fraction:.1f} % of samples")
        print(f"  wall time             {result.result.wall_seconds:.3f} s "
              f"({result.result.realtime_factor:.0f}x real time)")
        if written:
            print(f"  plot                  {written}")
    return 0
