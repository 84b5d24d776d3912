"""The ``pneucascade`` command line.

This module only parses arguments and dispatches: each sub-command's work lives in
``pneucascade/commands/<name>.py`` (a ``run(args) -> int`` function), imported lazily so that
``--help`` stays fast. Any :class:`~pneucascade.errors.UserError` becomes one line on stderr and
exit code 2; so does a command-line mistake.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from . import __version__
from .errors import UserError


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump) and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _add_config(p: argparse.ArgumentParser, *, optional: bool = False, many: bool = False) -> None:
    if many:
        p.add_argument("configs", nargs="*", metavar="CONFIG",
                       help="TOML config files (default: configs/paper_rodless.toml and configs/paper_double_acting.toml)")
    elif optional:
        p.add_argument("config", nargs="?", metavar="CONFIG", help="TOML config file (default: every shipped config)")
    else:
        p.add_argument("config", metavar="CONFIG", help="TOML config file, e.g. configs/paper_rodless.toml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set controller.gpc.lambda=1e-5 (repeatable)")


def _add_engine(p: argparse.ArgumentParser) -> None:
    p.add_argument("--jobs", type=int, default=None, metavar="J",
                   help="local worker processes, >= 1 (default: every local core; ignored with --scheduler)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on the Dask cluster whose scheduler is at HOST:PORT (docs/campaigns.md)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pneucascade", description=(
        "GPC / H-infinity cascade position control of pneumatic cylinders: symbolic model, "
        "LMI synthesis, static C generation and co-simulation of the generated C."))
    parser.add_argument("--version", action="version", version=f"pneucascade {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("model", help="validate a config and summarise the plant model and valve fit")
    _add_config(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")

    p = sub.add_parser("synth", help="synthesise the H-infinity inner loop and the GPC outer loop")
    _add_config(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")

    p = sub.add_parser("hinfsyn", help="H-infinity synthesis with LMI pole regions for a plant in a TOML file")
    p.add_argument("plant", metavar="PLANT.toml", help="A, B, C, D of the generalized plant (see docs/hinfsyn.md)")
    p.add_argument("--nmeas", type=int, metavar="N", help="number of measurements (last outputs)")
    p.add_argument("--ncon", type=int, metavar="M", help="number of controls (last inputs)")
    p.add_argument("--region", metavar="JSON", help='pole region list, e.g. \'[{"kind": "disk", "center": -300, "radius": 15}]\'')
    p.add_argument("--json", action="store_true", help="print one JSON object")

    p = sub.add_parser(
        "generate", help="generate the static C controller into generated/NAME",
        description="Generate the static C controller of CONFIG. The output folder is --out DIR if given, "
        "else the repository's generated/NAME for a shipped config (in configs/), else generated/NAME "
        "beside the config file. Without CONFIG: every shipped config, into the repository's generated/NAME. "
        "A folder is replaced only if it is new, empty or holds only a previous generation (per its "
        "manifest.json); a folder with other files is refused (exit 2) and nothing is written.")
    _add_config(p, optional=True)
    p.add_argument("--out", metavar="DIR",
                   help="the folder that receives NAME.h, NAME.c, ... and manifest.json (needs a CONFIG; "
                        "created if missing)")
    p.add_argument("--check", action="store_true",
                   help="regenerate and compare with the files in the output folder (for shipped configs the "
                        "committed generated/NAME); exit 1 naming the files that differ; writes nothing")

    p = sub.add_parser("simulate", help="co-simulate the generated C controller against the nonlinear testbed")
    _add_config(p)
    p.add_argument("--scenario", default=None, metavar="NAME",
                   help="pulse, high-gain-step, load-step, chirp or unmodeled-mass")
    p.add_argument("--controller", default="cascade", choices=("cascade", "sliding-mode", "pid"))
    p.add_argument("--impl", default="generated-c", choices=("generated-c", "python", "pil"),
                   help="run the generated C (default), the Python reference of the cascade, or the cascade's "
                        "float build as a Cortex-M4F image in qemu (processor-in-the-loop, docs/firmware.md)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE.png",
                   help="write a PNG plot of the run to FILE.png (the name must end in .png; its folder must "
                        "exist); the path written is printed")
    p.add_argument("--trace", metavar="FILE.csv",
                   help="write one CSV row per controller sample (format in docs/cosim.md)")
    p.add_argument("--payload-kg", default="0", metavar="M",
                   help="payload [kg] at the tip, told to the controller (0 to load.max_payload_kg; "
                        "--set plant.added_tip_mass_kg=M is the untold case)")
    p.add_argument("--open-loop", default=None, metavar="PLAN.csv",
                   help="play an excitation plan open loop instead of a scenario (pneucascade experiment); "
                        "--set plant.blocked_position_m=X clamps the piston")
    p.add_argument("--fault", dest="faults", action="append", default=[], metavar="SPEC",
                   help="inject a fault, KIND@START_S[+DURATION_S][:VALUE], e.g. p1-dropout@1.2+0.05; "
                        "repeatable; kinds and values in docs/cosim.md")

    p = sub.add_parser("experiment", help="write an excitation plan for identifying a rig (docs/identification.md)")
    _add_config(p)
    p.add_argument("--kind", required=True, metavar="KIND", help="valve (piston blocked), motion or closed-loop")
    p.add_argument("--out", required=True, metavar="PLAN.csv", help="the plan file (t_s, valve_V; # lines say how to run it)")
    p.add_argument("--duration-s", default=None, metavar="T", help="length of a motion plan [s] (default 8)")

    p = sub.add_parser("identify", help="estimate valve, volumes, mass and friction from rig logs into NEW.toml")
    _add_config(p)
    p.add_argument("logs", nargs="+", metavar="LOG.csv",
                   help="logs with t_s, valve_V, p1_Pa, p2_Pa, position (other columns ignored)")
    p.add_argument("--out", required=True, metavar="NEW.toml", help="CONFIG with the identified values replaced")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="DIR", help="folder for measured-versus-identified PNGs (created if missing)")

    p = sub.add_parser(
        "export-fmu", help="export the controller or the testbed as an FMI co-simulation FMU",
        description="Write an FMI 2.0 (or 3.0) co-simulation FMU (docs/fmu.md): the controller (the generated C of "
        "CONFIG, as simulate uses it) or the plant (the nonlinear testbed with its sensor and DAC models). "
        "The FMU carries its C sources and a binary for this platform; an existing FILE is replaced only "
        "if pneucascade wrote it.")
    _add_config(p)
    p.add_argument("--kind", required=True, choices=("controller", "plant"), help="which FMU to write")
    p.add_argument("--out", required=True, metavar="FILE.fmu", help="the FMU file (its folder must exist)")
    p.add_argument("--precision", choices=("float", "double"),
                   help="C build of the controller FMU (default: the config's codegen.precision)")
    p.add_argument("--fmi-version", choices=("2", "3"), default="2",
                   help="FMI 2.0 (default) or FMI 3.0 co-simulation")

    p = sub.add_parser("report", help="run every scenario for every controller and write an HTML report")
    _add_config(p, many=True)
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder for index.html and its PNGs (created with its parents if missing; other files "
                        "in it are left alone)")
    p.add_argument("--robustness-samples", type=int, default=200, metavar="N",
                   help="Monte-Carlo robustness samples per config, with a histogram (default 200; 0: none)")

    p = sub.add_parser("robustness", help="Monte-Carlo robustness of the cascade over plant variations")
    _add_config(p)
    p.add_argument("--samples", type=int, required=True, metavar="N",
                   help="number of perturbed testbeds to simulate (1 to 1000000)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="seed of the perturbations and sensor noise (>= 0, default 0): the same seed gives "
                        "the same samples")
    _add_engine(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", metavar="DIR",
                   help="folder for NAME_robustness.png and NAME_robustness.json (created if missing)")

    p = sub.add_parser("tune", help="search controller designs over a SPACE.toml, scored on the goal matrix",
                       description="Seeded search (Latin hypercube, then a refinement around the best) over the "
                       "design keys of SPACE.toml; each candidate is scored on the smooth-control goal matrix on "
                       "the nominal plant and on N perturbed testbeds. Writes DIR/results.csv (appended as "
                       "results arrive; a rerun with the same DIR resumes), DIR/pareto.csv and DIR/best.toml "
                       "(docs/campaigns.md).")
    _add_config(p)
    p.add_argument("--space", required=True, metavar="SPACE.toml",
                   help="the design keys and their ranges or choices (format in docs/campaigns.md)")
    p.add_argument("--samples", type=int, default=20, metavar="N",
                   help="perturbed testbeds per candidate (0 to 10000, default 20)")
    p.add_argument("--budget", type=int, default=50, metavar="K",
                   help="candidates in all (1 to 100000, default 50): 3/4 Latin hypercube, then refinement")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the search and of the samples (>= 0)")
    _add_engine(p)
    p.add_argument("--out", required=True, metavar="DIR", help="campaign folder (created if missing)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    module = importlib.import_module(f"pneucascade.commands.{args.command.replace('-', '_')}")
    try:
        code = int(module.run(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except UserError as err:
        print(f"pneucascade {args.command}: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print(f"pneucascade {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`pneucascade synth ... | head -5`): stop quietly, as other CLI tools
        # do. Point stdout at /dev/null so that the interpreter's final flush does not fail again.
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, what a shell reports for a process killed by the signal


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
