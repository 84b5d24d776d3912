"""``pneucascade simulate CONFIG --scenario NAME [--controller C] [--impl I] [--payload-kg M]
[--json] [--plot F.png] [--trace F.csv]``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pneucascade.errors import ConfigError
from .common import config_from_args, print_json


def run(args: Any) -> int:
    from pneucascade.cosim.scenarios import get_scenario

    if (args.scenario is None) == (getattr(args, "open_loop", None) is None):
        raise ConfigError("--scenario", str(args.scenario), "give exactly one of --scenario NAME and --open-loop PLAN.csv")
    if args.scenario is None:
        return run_open_loop(args)
    get_scenario(args.scenario)          # an unknown name fails before any work
    cfg = config_from_args(args)
    if cfg.plant.blocked_position_m is not None:
        raise ConfigError("--set", "plant.blocked_position_m", "clamps the piston for --open-loop runs only")
    if args.plot:                         # so is a plot that could not be written
        plot = Path(args.plot)
        if plot.suffix.lower() != ".png":
            raise ConfigError("--plot", args.plot, "must be a file name ending in .png")
        if plot.is_dir() or not plot.parent.is_dir():
            raise ConfigError("--plot", args.plot, "must be a PNG file name in an existing folder")
    if args.trace:                        # and a trace
        from pneucascade.cosim.trace import check_target

        try:
            check_target(args.trace)
        except ValueError:
            raise ConfigError("--trace", args.trace, "must be a CSV file name in an existing folder") from None
    from pneucascade.cosim.run import check_payload, simulate

    payload = check_payload(cfg, args.payload_kg)
    impl = args.impl if args.controller == "cascade" else "python"
    result = simulate(cfg, args.scenario, args.controller, impl, payload_kg=payload, faults=tuple(args.faults))
    written = None
    if args.plot:
        from pneucascade.cosim.plots import plot_runs

        written = plot_runs([result], args.plot, f"{cfg.name}: {args.scenario} ({result.scenario.figure})")
    traced = None
    if args.trace:
        from pneucascade.cosim.loop import angle_to_load
        from pneucascade.cosim.trace import write_trace

        traced = write_trace(result, args.trace, angle_to_load(cfg), "rad" if cfg.arm.type == "rotary" else "m")
    if args.json:
        print_json({**result.to_json(), **({"plot": str(written)} if written else {}),
                    **({"trace": str(traced)} if traced else {})})
    else:
        from pneucascade.cosim.metrics import format_metric as fmt

        m = result.metrics
        unit = (lambda v, u: f" {u}" if v is not None and fmt(v, "g") != "never" else "")
        told = "" if payload == 0 else (f", payload {payload:g} kg "
                                        f"({'told' if result.result.payload_told else 'not told: no set_payload'})")
        print(f"{cfg.name} {args.scenario} ({result.scenario.figure}), {args.controller} "
              f"[{result.controller_impl}]{told}")
        for label, v, spec, u in (("rise time (10-90 %)", m.rise_time_s, ".4f", "s"),
                                  ("settling time (2 %)", m.settling_time_s, ".4f", "s (worst edge)"),
                                  ("overshoot", m.overshoot_pct, ".2f", "% (worst edge)"),
                                  ("steady-state error", m.steady_state_error_deg, ".4f", "deg"),
                                  ("limit cycle", m.limit_cycle_deg, ".4f", "deg")):
            print(f"  {label:<22}{fmt(v, spec)}{unit(v, u)}")
        if m.disturbances:
            print(f"  {'load peak deviation':<22}{fmt(m.disturbance_peak_deg, '.4f')}{unit(m.disturbance_peak_deg, 'deg')}")
            print(f"  {'load recovery (2 %)':<22}{fmt(m.disturbance_recovery_s, '.4f')}"
                  f"{unit(m.disturbance_recovery_s, 's')}")
        print(f"  RMS / max error       {m.rms_error_deg:.4f} / {m.max_error_deg:.4f} deg")
        print(f"  valve saturated       {100 * m.saturation_fraction:.1f} % of samples")
        print(f"  valve total variation {m.valve_total_variation_V_per_s:.1f} V/s "
              f"(plateaus {fmt(m.plateau_valve_total_variation_V_per_s, '.1f')} V/s)")
        print(f"  valve jumps > 1 V     {100 * m.valve_jump_fraction:.1f} % of samples")
        print(f"  air consumption       {fmt(m.air_consumption_NL, '.2f')} NL (ANR)")
        print(f"  wall time             {result.result.wall_seconds:.3f} s "
              f"({result.result.realtime_factor:.0f}x real time)")
        if written:
            print(f"  plot                  {written}")
        if traced:
            print(f"  trace                 {traced}")
    return 0


def run_open_loop(args: Any) -> int:
    """``simulate CONFIG --open-loop PLAN.csv --trace LOG.csv [--json]``: the plan on the testbed."""
    from pneucascade.cosim.loop import angle_to_load
    from pneucascade.cosim.openloop import open_loop_run, read_plan
    from pneucascade.cosim.trace import check_target, write_trace

    for opt, val in (("--plot", args.plot), ("--fault", args.faults)):
        if val:
            raise ConfigError(opt, str(val), "is not available with --open-loop")
    if args.controller != "cascade" or args.payload_kg != "0":
        raise ConfigError("--open-loop", args.open_loop, "runs without a controller: drop --controller and --payload-kg")
    if not args.trace:
        raise ConfigError("--trace", "(missing)", "--open-loop needs --trace LOG.csv to write the log")
    try:
        check_target(args.trace)
    except ValueError:
        raise ConfigError("--trace", args.trace, "must be a CSV file name in an existing folder") from None
    cfg = config_from_args(args)
    plan = read_plan(args.open_loop, cfg)
    run = open_loop_run(cfg, plan, Path(args.open_loop).name)
    traced = write_trace(run, args.trace, angle_to_load(cfg), "rad" if cfg.arm.type == "rotary" else "m")
    r = run.result
    summary = {"config": cfg.name, "plan": str(args.open_loop), "blocked_position_m": cfg.plant.blocked_position_m,
               "samples": int(r.t.size), "duration_s": float(r.t[-1]), "trace": str(traced),
               "position_range": [float(r.theta.min() * angle_to_load(cfg)), float(r.theta.max() * angle_to_load(cfg))],
               "wall_seconds": r.wall_seconds}
    if args.json:
        print_json(summary)
    else:
        print(f"{cfg.name}: plan {args.open_loop} played open loop"
              + ("" if cfg.plant.blocked_position_m is None else f", piston blocked at {cfg.plant.blocked_position_m:g} m")
              + f": {r.t.size} samples, trace {traced}")
    return 0
