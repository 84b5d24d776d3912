"""``pneucascade generate [CONFIG] [--set k=v] [--out DIR] [--check]``.

``--out DIR`` has one meaning: DIR is the folder that receives NAME.h, NAME.c, ... and
manifest.json. It therefore needs a CONFIG. Without ``--out`` the folder is

* the repository's generated/NAME for a config in the repository's configs/ folder, and
* generated/NAME beside the config file for any other config.

Without CONFIG every shipped config is generated into the repository's generated/NAME.

The folder is replaced only if it is new, empty or holds nothing but a previous generation
(every file listed, unedited, in its manifest.json); otherwise the command refuses with one
line and exit 2 and writes nothing: it never deletes a file it did not write.

``--check`` regenerates into a temporary folder and compares with the files in the same output
folder: exit 1, naming every file that differs, is missing or is extra.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path
from typing import Any

from pneucascade.config import SHIPPED_CONFIGS, Config, configs_dir, load_config
from pneucascade.errors import ConfigError, UserError

GENERATED = configs_dir().parent / "generated"


def _configs(args: Any) -> list[tuple[Config, Path]]:
    """(config, its output folder) for every config the command works on."""
    if args.config:
        cfg = load_config(args.config, args.overrides)
        return [(cfg, Path(args.out) if args.out else default_out_dir(Path(args.config), cfg.name))]
    if args.out:
        raise ConfigError("--out", args.out, "names one output folder, so it needs a CONFIG (without CONFIG "
                          "every shipped config goes to the repository's generated/NAME)")
    paths = [configs_dir() / f"{n}.toml" for n in SHIPPED_CONFIGS]
    cfgs = [load_config(p, args.overrides) for p in paths if p.is_file()]
    return [(c, GENERATED / c.name) for c in cfgs]


def default_out_dir(config_path: Path, name: str) -> Path:
    """The output folder without ``--out``: the repository's generated/NAME for a config in the
    repository's configs/ folder (the shipped ones), otherwise generated/NAME beside the config file."""
    try:
        shipped = config_path.resolve().parent == configs_dir().resolve()
    except OSError:
        shipped = False
    return GENERATED / name if shipped else config_path.parent / "generated" / name


def _differences(fresh: Path, committed: Path) -> list[str]:
    """Names (relative to the repository's generated/) of the files that differ."""
    a = {p.name for p in fresh.iterdir()}
    b = {p.name for p in committed.iterdir()} if committed.is_dir() else set()
    out = []
    for fname in sorted(a | b):
        if fname not in b:
            out.append(f"{committed / fname} (missing)")
        elif fname not in a:
            out.append(f"{committed / fname} (not generated)")
        elif (fresh / fname).read_bytes() != (committed / fname).read_bytes():
            out.append(f"{committed / fname} (differs)")
    return out


def _generate(generate: Any, cfg: Any, out: Path) -> Any:
    """``generate(cfg, out)``, with a failing compiler turned into one line (nothing is written)."""
    from pneucascade.codegen.build import ToolError

    try:
        return generate(cfg, out)
    except ToolError as err:   # str(err) is the wrapper's one line: "tool: first error line"
        raise UserError(f"{cfg.name}: the generated C does not compile ({err}); "
                        "check the config's name and values") from None


def run(args: Any) -> int:
    from pneucascade.codegen.generate import check_out_dir, generate

    jobs = _configs(args)
    if args.check:
        bad: list[str] = []
        with tempfile.TemporaryDirectory(prefix="pneucascade-check-") as tmp:
            for cfg, out in jobs:
                fresh = Path(tmp) / cfg.name
                _generate(generate, cfg, fresh)
                bad += _differences(fresh, out)
        if bad:
            print("pneucascade generate --check: generated code is out of date; run `pneucascade generate`:",
                  file=sys.stderr)
            for line in bad:
                print(f"  {line}", file=sys.stderr)
            return 1
        print(f"generated code is up to date ({', '.join(c.name for c, _ in jobs)})")
        return 0
    for _, out in jobs:  # every target is checked before anything is written
        check_out_dir(out)
    for cfg, out in jobs:
        try:
            files = _generate(generate, cfg, out)
        except OSError as err:  # an unwritable --out: one line, and write_tree leaves nothing behind
            raise ConfigError("--out", str(out), f"cannot be written ({err.strerror or err})") from None
        print(f"{out}: {', '.join(sorted(files))}")
    return 0
