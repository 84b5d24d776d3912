"""Processor-in-the-loop (cosim/pil.py): the cascade's float build as a Cortex-M4F image in qemu
(mps2-an386), in closed loop with the host testbed over the semihosting console.

Reference: the host float build of the same generated C through ctypes (``simulate`` with
``precision="float"``). The M4 image is built with -ffp-contract=off and x86-64 SSE rounds every
float operation once as well, so the whole closed loop must agree bit for bit (docs/firmware.md,
"Processor-in-the-loop"); one differing bit would show as a differing encoder count or valve
voltage sooner or later in the 8500 samples of the pulse.
"""

from __future__ import annotations

import json

import numpy as np

from pneucascade.codegen import build
from pneucascade.config import load_config

from conftest import CONFIGS, require_tool


def test_pil_pulse_matches_the_host_float_build_bit_for_bit():
    require_tool(build.ARM_GCC)
    require_tool("qemu-system-arm")
    from pneucascade.cosim.run import simulate

    cfg = load_config(CONFIGS / "paper_rodless.toml")
    pil = simulate(cfg, "pulse", impl="pil")
    host = simulate(cfg, "pulse", precision="float")
    assert pil.controller_impl == "pil" and pil.result.engine == "python"
    for field in ("theta", "theta_measured", "p1", "p2", "y_ref", "volts", "volts_applied", "status"):
        a, b = getattr(pil.result, field), getattr(host.result, field)
        assert len(a) == 8500 and np.array_equal(a, b), field
    # the run did the pulse: +15 deg and -15 deg were reached (paper Fig. 6)
    deg = np.degrees(pil.result.theta)
    assert deg.max() > 14.0 and deg.min() < -14.0
    assert pil.metrics.to_json() == host.metrics.to_json()


def test_pil_from_the_command_line(capsys):
    require_tool(build.ARM_GCC)
    require_tool("qemu-system-arm")
    from pneucascade.cli import main
    from pneucascade.cosim.run import simulate
    from pneucascade.jsonsafe import json_safe

    cfg = CONFIGS / "paper_rodless.toml"
    assert main(["simulate", str(cfg), "--scenario", "pulse", "--impl", "pil", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["controller_impl"] == "pil" and out["loop"] == "python"
    host = simulate(load_config(cfg), "pulse", precision="float")   # cached design and library: cheap
    assert out["metrics"] == json.loads(json.dumps(json_safe(host.metrics.to_json())))


def test_pil_refuses_a_double_build():
    import pytest

    from pneucascade.cosim.run import simulate
    from pneucascade.errors import ConfigError

    with pytest.raises(ConfigError, match="float build"):
        simulate(load_config(CONFIGS / "paper_rodless.toml"), "pulse", impl="pil", precision="double")
