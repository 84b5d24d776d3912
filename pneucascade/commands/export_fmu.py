"""``pneucascade export-fmu CONFIG --kind controller|plant --out FILE.fmu [--precision P] [--fmi-version 2|3]
[--set k=v]``.

The controller FMU wraps the generated C that ``pneucascade simulate`` runs for CONFIG (the
committed generated/NAME when its numbers are current, else a fresh render), built in
``--precision`` (default: the config's). The plant FMU is the testbed of CONFIG, ``[plant]``
deviations as parameter start values. See docs/fmu.md.

Bad options fail before any work with one line and exit 2. An existing FILE is replaced only
when it is an FMU that pneucascade wrote (its modelDescription.xml names pneucascade as the
generation tool); the new file is written beside it and renamed over it.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

from pneucascade.errors import ConfigError
from .common import config_from_args


def check_target(out: str) -> Path:
    """``--out`` as a path when it may be written (raises ConfigError otherwise)."""
    path = Path(out)
    if path.suffix.lower() != ".fmu":
        raise ConfigError("--out", out, "must be a file name ending in .fmu")
    if path.is_dir() or not path.parent.is_dir():
        raise ConfigError("--out", out, "must be an .fmu file name in an existing folder")
    if path.exists():
        try:
            with zipfile.ZipFile(path) as zf:
                ours = b'generationTool="pneucascade ' in zf.read("modelDescription.xml")
        except (OSError, KeyError, zipfile.BadZipFile):
            ours = False
        if not ours:
            raise ConfigError("--out", out, "exists and was not written by pneucascade: refusing to overwrite it")
    return path


def run(args: Any) -> int:
    out = check_target(args.out)
    cfg = config_from_args(args)
    from pneucascade import __version__
    from pneucascade.codegen.fmu_package import write_fmu

    if args.kind == "controller":
        from pneucascade.codegen.fmu_controller import controller_model
        from pneucascade.cosim.cascade import design, generated_dir

        _, _, spec = design(cfg)
        gen_dir, _, _ = generated_dir(cfg)
        precision = args.precision or cfg.codegen.precision
        model = controller_model(spec, gen_dir, precision)
    else:
        if args.precision:
            raise ConfigError("--precision", args.precision, "applies to --kind controller only (the plant is double)")
        from pneucascade.cosim.fmu_plant import plant_fmu_model

        model = plant_fmu_model(cfg)
    write_fmu(model, __version__, out, args.fmi_version)
    print(out)
    return 0
