"""Processor-in-the-loop: the cascade as a Cortex-M4F image in qemu, in closed loop with the testbed.

The image is the float build of the generated C (the same folder ``simulate`` uses,
:func:`cosim.cascade.generated_dir`), linked with ``templates/pil_main.c.j2`` and the M4
start-up, linker script and semihosting of ``codegen/pil/`` by
:func:`codegen.build.build_qemu_image` (the README's M4 flags, ``-ffp-contract=off``). qemu
(``-M mps2-an386``) runs it with the semihosting console ``:tt`` on qemu's stdio: each sample's
inputs go to the target over qemu's stdin and its outputs come back over qemu's stdout, as the
binary frames documented in the template. The host side is :class:`PilController`, a
:class:`cosim.loop.LoopController` driven by the Python loop of :func:`cosim.loop.run_loop`
(sensors, DAC, delay and plant exactly as for the generated C through ctypes).
"""

from __future__ import annotations

import select
import struct
from pathlib import Path

import numpy as np

from pneucascade import __version__
from pneucascade.codegen import build
from pneucascade.codegen.render import render
from pneucascade.config import Config

from .scenarios import Scenario

OP_QUIT, OP_STEP, OP_RESET, OP_PAYLOAD, OP_RESET_ONLY = 0, 1, 2, 3, 4
HELLO = b"PNEUPIL1"
ANSWER_TIMEOUT_S = 30.0   # one answer of the target; qemu start-up included for the hello


def qemu_command(elf: Path, extra: tuple[str, ...] = ()) -> list[str]:
    """The qemu command line of a PIL run: ``:tt`` is qemu's own stdin and stdout.

    No ``-chardev`` for the semihosting console: in qemu 7.2 a SYS_READ on ``:tt`` then reads the
    host's file descriptor 0 directly (blocking, possibly in parts), whereas with a stdio chardev
    it answered "nothing read" at once (measured here)."""
    return [build.tool("qemu-system-arm"), "-M", "mps2-an386", "-cpu", "cortex-m4", "-display", "none",
            "-monitor", "none", "-serial", "none", "-semihosting-config", "enable=on,target=native", *extra,
            "-kernel", str(elf)]


def pil_image(gen_dir: Path) -> Path:
    """The PIL image of the controller in ``gen_dir``, cached under a hash of its sources and
    flags (codegen.build.cached_qemu_image)."""
    name = build.controller_name(gen_dir)
    main = render("pil_main.c.j2", "float", name=name, version=__version__)
    return build.cached_qemu_image(gen_dir, main, "pil")


class PilTarget:
    """A running qemu with the PIL image: one request and one response per call."""

    def __init__(self, elf: Path, horizon: int, extra: tuple[str, ...] = ()) -> None:
        self.horizon = horizon
        self.proc = build.spawn(qemu_command(elf, extra))
        try:
            hello = self._read(16)
            if hello[:8] != HELLO or struct.unpack("<II", hello[8:]) != (horizon, 4):
                raise RuntimeError(f"the PIL target did not answer as expected (got {hello!r})")
        except BaseException:
            self.proc.kill()
            self.proc.wait()
            raise
        self._frame = struct.Struct(f"<I{3 + horizon}f")
        self.calls = 0

    def _read(self, n: int) -> bytes:
        data = b""
        while len(data) < n:
            ready, _, _ = select.select([self.proc.stdout], [], [], ANSWER_TIMEOUT_S)
            if not ready:
                self.proc.kill()
                raise RuntimeError(f"the PIL target gave no answer within {ANSWER_TIMEOUT_S:g} s")
            chunk = self.proc.stdout.read(n - len(data))
            if not chunk:
                err = self.proc.stderr.read().decode(errors="replace").strip()
                raise RuntimeError(f"qemu stopped (exit {self.proc.wait()}): {err or 'no message'}")
            data += chunk
        return data

    def request(self, op: int, values: np.ndarray) -> tuple[float, float, float, int]:
        """Send one frame (``values``: position, p1, p2, ref[...], as float32) and read the answer."""
        self.proc.stdin.write(self._frame.pack(op, *values))
        self.calls += 1
        return struct.unpack("<fffI", self._read(16))

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write(self._frame.pack(OP_QUIT, *np.zeros(3 + self.horizon)))
                self.proc.stdin.close()
                self.proc.wait(timeout=10)
            except (OSError, build.ProcessTimeout):
                self.proc.kill()
                self.proc.wait()
        for f in (self.proc.stdout, self.proc.stderr):
            f.close()


class PilController:
    """:class:`cosim.loop.LoopController` whose ``step`` runs NAME_step on the emulated M4.

    Inputs are rounded to float32 on the host (what the float build's ``NAME_in_t`` holds) and
    the outputs come back as the target's float32 bits. The reference window is that of
    :class:`cosim.cascade.CascadeInLoop`.
    """

    name = "cascade"
    impl = "pil"

    def __init__(self, target: PilTarget, ref_ext: np.ndarray, horizon: int, multiple: int) -> None:
        self.target, self.ref_ext, self.h, self.m = target, ref_ext, horizon, multiple
        self.status_or = 0
        self._buf = np.zeros(3 + horizon, dtype=np.float32)

    def reset(self, position: float) -> None:
        self._buf[:] = 0.0
        self._buf[0] = position
        self.target.request(OP_RESET, self._buf)
        self.status_or = 0

    def reset_only(self, position: float) -> None:
        self._buf[:] = 0.0
        self._buf[0] = position
        self.target.request(OP_RESET_ONLY, self._buf)

    def set_payload(self, kg: float) -> None:
        self._buf[:] = 0.0
        self._buf[0] = kg
        status = self.target.request(OP_PAYLOAD, self._buf)[3]
        if status != 0:
            raise ValueError(f"the controller refused the payload {kg!r} kg (status {status})")

    def step(self, k: int, position: float, p1: float, p2: float) -> tuple[float, float]:
        m, b = self.m, self._buf
        b[0], b[1], b[2] = position, p1, p2
        b[3:] = self.ref_ext[k + m: k + m * (self.h + 1): m]
        v, dp, _, status = self.target.request(OP_STEP, b)
        self.status_or |= status
        return v, dp


def pil_controller(cfg: Config, scenario: Scenario, n: int, qemu_extra: tuple[str, ...] = ()) -> PilController:
    """The cascade of ``cfg`` for ``scenario`` on a fresh qemu (close it with ``.target.close()``);
    ``qemu_extra``: more qemu options (the benchmark's instruction trace)."""
    from .cascade import design, generated_dir
    from .loop import angle_to_load

    _, _, spec = design(cfg)
    m = spec.inner_rate_multiple
    t_ext = np.arange(n + m * (spec.horizon + 1)) * spec.step_period_s
    ref_ext = scenario.reference(t_ext) * angle_to_load(cfg)
    gen_dir, _, _ = generated_dir(cfg)
    target = PilTarget(pil_image(gen_dir), spec.horizon, qemu_extra)
    return PilController(target, ref_ext, spec.horizon, m)


def trace_options(log: Path) -> tuple[str, ...]:
    """qemu options that log every executed instruction with its symbol (one TB per instruction,
    no chaining: ``-singlestep -d exec,nochain``) into ``log``."""
    return ("-singlestep", "-d", "exec,nochain", "-D", str(log))


def step_instructions(log: Path, name: str) -> list[int]:
    """Instructions of each ``NAME_step`` call in a trace of :func:`trace_options`: from the
    line of the call's first instruction (symbol ``NAME_step``) to the last one before the PC is
    back in the caller ``pil_step`` (callees such as the CasADi law and libgcc included)."""
    counts: list[int] = []
    entry, caller = f"] {name}_step", "] pil_step"
    n, inside = 0, False
    with open(log, encoding="utf-8", errors="replace") as f:
        for line in f:
            if not line.startswith("Trace"):
                continue
            sym = line.rstrip("\n")
            if inside:
                if sym.endswith(caller) or sym.endswith("] main"):
                    counts.append(n)
                    inside = False
                else:
                    n += 1
            elif sym.endswith(entry):
                inside, n = True, 1
    return counts
