"""``pneucascade generate [CONFIG] [--set k=v] [--out DIR] [--check]``.

With CONFIG: write the controller into DIR (default generated/NAME). Without CONFIG: every
shipped config (generated/NAME each, or DIR/NAME with --out). ``--check`` regenerates into a
temporary folder and compares with the committed files: exit 1, naming every file that
differs, is missing or is extra.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from ..config import SHIPPED_CONFIGS, Config, configs_dir, load_config
from ..errors import ConfigError, UserError

GENERATED = configs_dir().parent / "generated"


def _configs(args: Any) -> list[Config]:
    if args.config:
        return [load_config(args.config, args.overrides)]
    paths = [configs_dir() / f"{n}.toml" for n in SHIPPED_CONFIGS]
    return [load_config(p, args.overrides) for p in paths if p.is_file()]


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
    try:
        return generate(cfg, out)
    except subprocess.CalledProcessError as err:
        detail = next((ln.strip() for ln in (err.stderr or "").splitlines() if "error" in ln), "") or \
            f"exit code {err.returncode}"
        raise UserError(f"{cfg.name}: the generated C does not compile ({Path(str(err.cmd[0])).name}: "
                        f"{detail[:200]}); check the config's name and values") from None


def run(args: Any) -> int:
    from ..codegen.generate import generate

    cfgs = _configs(args)
    if args.check:
        # the folder that holds NAME/ for every config; with one CONFIG and --out, --out is NAME's own
        # folder, as when writing
        single = bool(args.out and args.config)
        base = Path(args.out) if args.out else GENERATED
        bad: list[str] = []
        with tempfile.TemporaryDirectory(prefix="pneucascade-check-") as tmp:
            for cfg in cfgs:
                fresh = Path(tmp) / cfg.name
                _generate(generate, cfg, fresh)
                bad += _differences(fresh, base if single else base / cfg.name)
        if bad:
            print("pneucascade generate --check: generated code is out of date; run `pneucascade generate`:",
                  file=sys.stderr)
            for line in bad:
                print(f"  {line}", file=sys.stderr)
            return 1
        print(f"generated code is up to date ({', '.join(c.name for c in cfgs)})")
        return 0
    for cfg in cfgs:
        if args.out and args.config:
            out = Path(args.out)
        else:
            out = (Path(args.out) if args.out else GENERATED) / cfg.name
        if out.exists() and not out.is_dir():  # never replace a user's file by a folder
            raise ConfigError("--out", str(out), "is an existing file; give a folder")
        try:
            files = _generate(generate, cfg, out)
        except OSError as err:  # an unwritable --out: one line, and write_tree leaves nothing behind
            raise ConfigError("--out", str(out), f"cannot be written ({err.strerror or err})") from None
        print(f"{out}: {', '.join(sorted(files))}")
    return 0
