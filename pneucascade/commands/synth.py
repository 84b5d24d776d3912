"""``pneucascade synth CONFIG [--set k=v] [--json]``: synthesise and verify both loops."""

from __future__ import annotations

from typing import Any

from .common import config_from_args, print_json


def run(args: Any) -> int:
    cfg = config_from_args(args)
    from pneucascade.synthesis.pipeline import synthesize

    result = synthesize(cfg)
    if args.json:
        print_json(result.to_json())
    else:
        print(result.summary())
    return 0
