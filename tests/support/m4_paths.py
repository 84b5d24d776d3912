"""Instructions per path of NAME_step on the emulated Cortex-M4 (qemu-system-arm, mps2-an386).

:func:`count_paths` renders ``tests/support/templates/m4_paths_main.c.j2`` (a recorded closed loop, then a
saturated GPC call, BAD_INPUT, SINGULAR and the GPC calls after gaps), links it with the float
controller into the qemu image of :func:`codegen.build.build_qemu_image` (arm-none-eabi-gcc -Os,
the M4 flags), runs it with ``-singlestep -d exec,nochain`` (one trace line per executed
instruction) and counts, for each call, the instructions from the entry of NAME_step to the
return address in the main's one call site. Each call is labelled by the main and classified by
its status word into paths (:data:`PATHS`).
"""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pneucascade.codegen import build
from pneucascade.codegen.predict import STATUS_POSITION_PREDICTED, STATUS_PRESSURE_PREDICTED
from pneucascade.codegen.render import render
from pneucascade.codegen.spec import (STATUS_BAD_INPUT, STATUS_GPC_RAN, STATUS_REF_LIMITED, STATUS_SATURATED,
                                      STATUS_SINGULAR, ControllerSpec)

from . import TEMPLATES, replay

# path name -> what it is (the classification of :func:`classify`)
PATHS = {
    "inner": "a call without the GPC, nothing flagged",
    "gpc": "a GPC call (GPC_RAN), nothing else flagged",
    "saturated inner": "a call without the GPC whose valve command saturated",
    "saturated gpc": "a GPC call whose valve command saturated",
    "bad_input": "BAD_INPUT (a NaN position and p1: neutral, with or without the sensor prediction)",
    "singular": "SINGULAR (chamber pressures beyond the valve fit)",
    "gpc after a skipped sample": "the GPC call after one skipped GPC sample: the gap split into increments",
    "gpc after 3 skipped samples": "the GPC call after GPC_INTERP_MAX = 3 skipped GPC samples (the most that are "
                                   "interpolated): the gap split into 4 increments, 3 of them filtered into the history",
    "gpc anchor after a long gap": "the first GPC call after a long gap: theta_prev taken, the sample skipped",
    "gpc fill after a long gap": "the next GPC call: the history filled from one increment",
    "position predicted": "a call without the GPC on a predicted position (a NaN encoder reading mid-move; "
                          "codegen.sensor_predict_s)",
    "gpc, position predicted": "a GPC call on a predicted position",
    "pressure predicted": "a call on a predicted y (a NaN p1 mid-move), with or without the GPC",
    "resync after a prediction": "the first call with a good encoder reading after predicted ones, with or "
                                 "without the GPC",
}
_TRACE = re.compile(rb"^Trace [0-9]+: 0x[0-9a-f]+ \[[0-9a-f]+/([0-9a-f]+)/")


@dataclass(frozen=True)
class PathCounts:
    """Instructions of each NAME_step call (in call order), with its label, phase and status."""

    per_call: np.ndarray
    labels: tuple[str, ...]
    phases: np.ndarray
    status: np.ndarray

    def path(self, name: str) -> np.ndarray:
        """The counts of the calls classified as ``name`` (one of :data:`PATHS`)."""
        return self.per_call[np.array([classify(lb, ph, st) == name
                                       for lb, ph, st in zip(self.labels, self.phases, self.status)], dtype=bool)]

    @property
    def closed_loop(self) -> np.ndarray:
        """The counts of the recorded closed-loop calls (the normal cycle of GPC and inner calls)."""
        return self.per_call[np.array([lb == "r" for lb in self.labels], dtype=bool)]


def classify(label: str, phase: int, status: int) -> str:
    """The path (a key of :data:`PATHS`) of one call, or "other"."""
    gpc = bool(status & STATUS_GPC_RAN)
    if label == "p" and status & STATUS_POSITION_PREDICTED:
        return "gpc, position predicted" if gpc else "position predicted"
    if label == "u" and status & STATUS_PRESSURE_PREDICTED:
        return "pressure predicted"
    if label == "q":
        return "resync after a prediction"
    if status & STATUS_BAD_INPUT:
        return "bad_input"
    if status & STATUS_SINGULAR:
        return "singular"
    if status & STATUS_REF_LIMITED:
        return "other"
    if label == "i" and gpc:
        return "gpc after a skipped sample"
    if label == "j" and gpc:
        return "gpc after 3 skipped samples"
    if label == "l" and phase == 0:
        return "gpc fill after a long gap" if gpc else "gpc anchor after a long gap"
    if status & STATUS_SATURATED:
        return "saturated gpc" if gpc else "saturated inner"
    if phase == 0 and not gpc:
        return "other"
    return "gpc" if gpc else "inner"


def has_prediction(spec: ControllerSpec) -> bool:
    """Whether ``spec`` generates both halves of the sensor prediction (the paths of PATHS that
    need it: position predicted, pressure predicted, resync after a prediction)."""
    pl = spec.plausibility
    return pl.pred_n > 0 and pl.pred_pos and pl.pred_y and pl.plaus_samples > 0


def _symbol(elf: Path, name: str) -> int:
    res = subprocess.run([build.tool("arm-none-eabi-nm"), str(elf)], cwd=elf.parent, check=True,
                         capture_output=True, text=True)
    for line in res.stdout.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16) & ~1
    raise RuntimeError(f"{name} not in {elf}")


def _return_address(elf: Path, caller: str, callee: str) -> int:
    """The address after the one ``bl callee`` inside ``caller`` (objdump -d)."""
    res = subprocess.run([build.tool("arm-none-eabi-objdump"), "-d", str(elf)], cwd=elf.parent, check=True,
                         capture_output=True, text=True)
    body = res.stdout.split(f"<{caller}>:\n", 1)[1].split("\n\n", 1)[0].splitlines()
    addrs = [(int(line.split(":")[0], 16), line) for line in body if re.match(r"^\s*[0-9a-f]+:", line)]
    calls = [i for i, (_, line) in enumerate(addrs) if re.search(rf"\bbl\s+[0-9a-f]+ <{callee}>", line)]
    if len(calls) != 1:
        raise RuntimeError(f"{caller} calls {callee} {len(calls)} times")
    return addrs[calls[0] + 1][0]


def count_paths(spec: ControllerSpec, plant: Any, gen_dir: Path, out_dir: Path, n_steps: int = 200,
                timeout_s: float = 300.0) -> PathCounts:
    """Build, run and count (module docstring). ``n_steps`` recorded closed-loop calls first."""
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    rec = replay.as_float32(replay.record_closed_loop(spec, plant, n_steps=n_steps))
    main = out_dir / "m4_paths_main.c"
    main.write_text(render("m4_paths_main.c.j2", "float", template_dir=TEMPLATES, name=spec.name, uname=spec.uname,
                           positions=list(rec.position), p1=list(rec.p1), p2=list(rec.p2),
                           setpoints=list(rec.setpoint), p_mid=0.5 * (plant.p_supply + plant.p_atm),
                           far_setpoint=0.5 * spec.ref_limit, p_singular=1.4e6,
                           predict=has_prediction(spec), ramp_per_call=0.1 * spec.ref_limit / 30.0))
    elf = build.build_qemu_image(gen_dir, main, out_dir)
    step = _symbol(elf, f"{spec.name}_step")
    ret = _return_address(elf, "m4_step", f"{spec.name}_step")
    trace = out_dir / "trace.log"
    cmd = [build.tool("qemu-system-arm"), "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none",
           "-serial", "none", "-semihosting-config", "enable=on,target=native", "-singlestep",
           "-d", "exec,nochain", "-D", str(trace), "-kernel", str(elf)]
    res = subprocess.run(cmd, cwd=out_dir, check=True, capture_output=True, text=True, timeout=timeout_s)
    lines = [ln.split() for ln in (res.stdout + res.stderr).splitlines() if re.fullmatch(r"[a-z] [0-9a-f]{8} [0-9a-f]{8}", ln)]
    counts, n, inside = [], 0, False
    with trace.open("rb") as fh:
        for raw in fh:
            m = _TRACE.match(raw)
            if m is None:
                continue
            pc = int(m.group(1), 16)
            if not inside:
                if pc == step:
                    inside, n = True, 1
            elif pc == ret:
                counts.append(n)
                inside = False
            else:
                n += 1
    trace.unlink()
    if len(counts) != len(lines) or "done" not in res.stdout + res.stderr:
        raise RuntimeError(f"{len(counts)} counted calls of NAME_step for {len(lines)} printed")
    return PathCounts(per_call=np.array(counts, dtype=float), labels=tuple(ln[0] for ln in lines),
                      phases=np.array([int(ln[1], 16) for ln in lines]),
                      status=np.array([int(ln[2], 16) for ln in lines]))
