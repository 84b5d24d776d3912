"""Benchmark of the generated controller (issue 5): instructions per NAME_step on x86-64 -O2
(valgrind callgrind, which counts the same total on every run), beside a straightforward
implementation that recomputes the GPC free response from the full prediction matrices at every
GPC call, and the Cortex-M4F sizes of the float build.

    .venv/bin/python benchmarks/bench_codegen.py [CONFIG ...] [--json FILE]

Each count is collected inside the step function (callees included: the CasADi law) over a
recorded closed-loop sequence (tests/support/replay.py, every ref[i] = the current set-point, as
recorded), one callgrind profile per call. Two numbers per implementation: the mean over all calls (the GPC runs on every
INNER_RATE_MULTIPLE-th call only), and the worst call that runs the GPC.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from pneucascade.codegen import build  # noqa: E402
from pneucascade.codegen.render import render  # noqa: E402
from tests.support import TEMPLATES, harness, replay  # noqa: E402

STEPS = 400


@dataclass(frozen=True)
class CallCounts:
    """Callgrind instructions inside the step function: per call, and split by call kind."""

    per_call: np.ndarray     # instructions of each call, in call order
    gpc: np.ndarray          # bool per call: the call ran the GPC

    @property
    def mean(self) -> float:
        return float(self.per_call.mean())

    @property
    def gpc_max(self) -> int:
        return int(self.per_call[self.gpc].max())

    @property
    def gpc_mean(self) -> float:
        return float(self.per_call[self.gpc].mean())

    @property
    def inner_max(self) -> int:
        return int(self.per_call[~self.gpc].max())


def callgrind_calls(exe: Path, function: str, gpc: np.ndarray) -> CallCounts:
    """Instructions collected inside ``function`` for each of its calls: callgrind
    --toggle-collect=function --dump-after=function writes one profile per call (the cost since
    the previous dump, collected only inside the function); the final dump at exit is empty.
    The per-call sum is checked against the run's "Collected" total."""
    out = exe.parent / f"{exe.name}.callgrind"
    res = subprocess.run([build.tool("valgrind"), "--tool=callgrind", f"--callgrind-out-file={out}",
                          f"--toggle-collect={function}", f"--dump-after={function}", str(exe)], cwd=exe.parent,
                         check=True, capture_output=True, text=True)
    m = re.search(r"Collected\s*:\s*([0-9]+)", res.stderr)
    if m is None:
        raise RuntimeError(f"no callgrind total in: {res.stderr[-500:]}")
    dumps = sorted(exe.parent.glob(f"{out.name}.*"), key=lambda p: int(p.suffix[1:]))
    counts = []
    for dump in dumps:
        text = dump.read_text()
        total = re.search(r"^totals:\s*([0-9]+)", text, re.M) or re.search(r"^summary:\s*([0-9]+)", text, re.M)
        counts.append(int(total.group(1)) if total else 0)
        dump.unlink()
    per_call = np.array(counts[:len(gpc)], dtype=float)
    if len(per_call) != len(gpc) or any(counts[len(gpc):]) or per_call.sum() != int(m.group(1)):
        raise RuntimeError(f"{len(counts)} callgrind dumps for {len(gpc)} calls do not add up to the total")
    return CallCounts(per_call=per_call, gpc=np.asarray(gpc, dtype=bool))


def parse_output(text: str) -> tuple[np.ndarray, np.ndarray]:
    """(valve voltages [V], GPC-call flags) of the bench main's output lines."""
    rows = [line.split() for line in text.splitlines() if not line.startswith("total")]
    return np.array([float(r[0]) for r in rows]), np.array([r[1] == "1" for r in rows])


def _calls_before_rest(spec, plant, rec) -> int:
    """How many calls of the recording run before the rest gains first engage (all of them without)."""
    from pneucascade.codegen.reference import ReferenceController

    ref = ReferenceController(spec, plant)
    for k, row in enumerate(zip(rec.position, rec.p1, rec.p2, rec.setpoint)):
        ref.step(*row)
        if getattr(ref, "gpc_rest", 0):
            return k
    return len(rec.position)


def bench_config(config: Path, tmp: Path) -> dict:
    p = harness.prepare(config, tmp)
    spec, g = p.spec, p.synthesis.gpc
    rec = replay.as_float32(replay.record_closed_loop(spec, p.plant, n_steps=STEPS))
    ctx = dict(name=spec.name, uname=spec.uname, positions=list(rec.position), p1=list(rec.p1),
               p2=list(rec.p2), setpoints=list(rec.setpoint))
    main = tmp / "bench_main.c"
    main.write_text(render("bench_main.c.j2", spec.precision, template_dir=TEMPLATES, **ctx))
    sf_ctx = {k: getattr(spec, k) for k in spec.__dataclass_fields__}
    sf_ctx.update(gpc_ref_min=spec.gpc_ref_range[0], gpc_ref_max=spec.gpc_ref_range[1])
    from pneucascade.synthesis.gpc import filtered_prediction

    _, fs, gs = filtered_prediction(g.A, g.B, g.d, g.t_filter, g.N1, g.N2, g.Nu)
    t = list(g.t_filter[1:])
    ny = max(max(len(f) for f in fs), len(t) + 1)
    nu = max(max(len(x) for x in gs), len(t) + 1)
    pad = (lambda rows, n: [list(r) + [0.0] * (n - len(r)) for r in rows])
    sf_ctx.update(fm=pad(fs, ny), gp=pad(gs, nu), k=list(g.K), tf=t, t_sum=float(np.sum(g.t_filter)),
                  u_scale=g.u_scale, hinf_order=spec.hinf_order)
    (tmp / "bench_straightforward.c").write_text(render("bench_straightforward.c.j2", spec.precision, template_dir=TEMPLATES, **sf_ctx))
    gen = p.gen_dir.resolve()
    flags = [*build.STRICT_FLAGS, "-O2", "-I", str(gen), "-I", str(tmp)]
    gen_exe, sf_exe = tmp / "bench_generated", tmp / "bench_straightforward"
    subprocess.run([build.tool("gcc"), *flags, str(main), str(gen / f"{spec.name}.c"),
                    str(gen / f"{spec.name}_fl.c"), "-o", str(gen_exe), "-lm"], cwd=tmp, check=True)
    subprocess.run([build.tool("gcc"), *flags, "-DBENCH_STRAIGHTFORWARD", "-Wno-missing-prototypes", str(main),
                    str(gen / f"{spec.name}_fl.c"), "-o", str(sf_exe), "-lm"], cwd=tmp, check=True)
    v_gen, gpc_gen = parse_output(build.run_host(gen_exe))
    v_sf, gpc_sf = parse_output(build.run_host(sf_exe))
    if len(v_gen) != STEPS or not np.array_equal(gpc_gen, gpc_sf):
        raise RuntimeError("the two implementations did not make the same calls")
    m4_objects = build.build_m4_objects(p.gen_dir, tmp / "m4")
    m4 = build.object_sizes(m4_objects)
    return {
        "config": spec.name, "horizon": spec.horizon, "precision": spec.precision, "calls": STEPS,
        "inner_rate_multiple": spec.inner_rate_multiple, "gpc_calls": int(gpc_gen.sum()),
        "generated": callgrind_calls(gen_exe, f"{spec.name}_step", gpc_gen),
        "straightforward": callgrind_calls(sf_exe, "sf_step", gpc_sf),
        # the straightforward controller has no rest gains (docs/firmware.md "The rest gains"): compared
        # over the calls before they first engage (the float64 reference on the same recording says when)
        "max_valve_voltage_difference_V": float(np.max(np.abs(v_gen - v_sf)[:_calls_before_rest(spec, p.plant, rec)])),
        "calls_compared": _calls_before_rest(spec, p.plant, rec),
        "valve_voltage_range_V": float(np.ptp(v_gen)),
        "cortex_m4_float": {**m4, "static_ram": m4["data"] + m4["bss"]},
        "struct_bytes": json.loads((p.gen_dir / "manifest.json").read_text())["sizes"]["struct_bytes"],
        "payload": payload_costs(p.gen_dir, spec, tmp, m4_objects),
    }


def payload_costs(gen_dir: Path, spec, tmp: Path, m4_objects: list[Path]) -> dict:
    """The payload scheduling's cost: callgrind instructions of one NAME_set_payload (mean over
    calls at 0.3 .. 4.9 kg, all segments), and the bytes of its tables in the Cortex-M4 float
    objects (``arm-none-eabi-nm -S``: ``*_gpc_*_tab`` and ``*_payload_grid``)."""
    main = tmp / "bench_payload.c"
    kgs = [0.3 + 0.4 * i for i in range(12) if 0.3 + 0.4 * i <= spec.max_payload_kg]
    main.write_text(
        f'#include <stdio.h>\n#include "{spec.name}.h"\n'
        f"static const {spec.name}_real_t kg[{len(kgs)}] = {{ {', '.join(f'({spec.name}_real_t){float(k)!r}' for k in kgs)} }};\n"
        f"int main(void) {{ static {spec.name}_t c; unsigned i; uint32_t st = 0u; {spec.name}_init(&c);\n"
        f"  for (i = 0u; i < {len(kgs)}u; ++i) {{ st |= {spec.name}_set_payload(&c, kg[i]); }}\n"
        f'  printf("%u %.9g\\n", (unsigned)st, (double)c.gpc_ke[0]); return 0; }}\n')
    exe = tmp / "bench_payload"
    subprocess.run([build.tool("gcc"), *build.STRICT_FLAGS, "-O2", "-I", str(gen_dir), str(main),
                    str(gen_dir / f"{spec.name}.c"), str(gen_dir / f"{spec.name}_fl.c"), "-o", str(exe), "-lm"],
                   cwd=tmp, check=True)
    calls = callgrind_calls(exe, f"{spec.name}_set_payload", np.zeros(len(kgs), dtype=bool))
    res = subprocess.run([build.tool("arm-none-eabi-nm"), "-S", "-t", "d", *map(str, m4_objects)], cwd=tmp,
                         check=True, capture_output=True, text=True)
    table = 0
    for line in res.stdout.splitlines():
        parts = line.split()
        if len(parts) == 4 and (parts[3].endswith("_tab") or parts[3].endswith("_payload_grid")):
            table += int(parts[1])
    return {"set_payload_instructions": float(calls.per_call.mean()), "table_bytes": table,
            "grid_kg": list(spec.payload_grid_kg)}


def as_json(r: dict) -> dict:
    """``r`` with the call counts as numbers (for --json)."""
    out = dict(r)
    for impl in ("generated", "straightforward"):
        c = r[impl]
        out[impl] = {"instructions_per_step": c.mean, "instructions_gpc_call_max": c.gpc_max,
                     "instructions_gpc_call_mean": c.gpc_mean, "instructions_inner_call_max": c.inner_max}
    return out


def run() -> list[dict]:
    """benchmarks/run protocol (rows); M4 sizes are reported by bench_m4_stack.py."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-codegen-") as tmp:
        for name in ("paper_rodless", "paper_double_acting"):
            d = Path(tmp) / name
            d.mkdir()
            r = bench_config(REPO / "configs" / f"{name}.toml", d)
            gen, sf = r["generated"], r["straightforward"]
            how = (f"callgrind inside the step, one profile per call, over {r['calls']} recorded closed-loop calls "
                   f"({r['gpc_calls']} run the GPC: every {r['inner_rate_multiple']}th), gcc -O2 x86-64, "
                   f"{r['precision']}")
            dv = r["max_valve_voltage_difference_V"]
            # the issue's < 400 target is the generated controller's; the straightforward one is the comparison
            for label, c, extra, target in (("generated controller", gen, "", True),
                                    ("straightforward (full matrices)", sf,
                                     f"; free response recomputed from Fm, Gp on each GPC call; max |dV| vs "
                                     f"generated {dv:.2g} V (valve range used {r['valve_voltage_range_V']:.2g} V)",
                                     False)):
                rows.append({"name": f"{name}: instructions/step (mean of all calls), {label}",
                             "value": round(c.mean, 1), "unit": "instr", "target": "< 400" if target else "",
                             "ok": (c.mean < 400) if target else None, "detail": how + extra})
                rows.append({"name": f"{name}: instructions of a GPC call (worst), {label}",
                             "value": c.gpc_max, "unit": "instr", "target": "< 400" if target else "",
                             "ok": (c.gpc_max < 400) if target else None,
                             "detail": f"{how}; max over the GPC calls (mean {c.gpc_mean:.1f}); worst call without "
                                       f"the GPC {c.inner_max}"})
            pay = r["payload"]
            rows.append({"name": f"{name}: payload tables (Cortex-M4 float, flash)", "value": pay["table_bytes"],
                         "unit": "B", "target": "", "ok": None,
                         "detail": f"GPC gains at {pay['grid_kg']} kg: the *_gpc_*_tab and *_payload_grid arrays "
                                   f"(arm-none-eabi-nm -S); NAME_t {r['struct_bytes']['NAME_t']} B holds the "
                                   "interpolated gains"})
            rows.append({"name": f"{name}: instructions of one NAME_set_payload", "value": round(pay["set_payload_instructions"], 1),
                         "unit": "instr", "target": "", "ok": None,
                         "detail": "callgrind inside NAME_set_payload, mean over calls from 0.3 to 4.9 kg (every "
                                   "segment), gcc -O2 x86-64; called when the payload changes, not per step"})
            rows.append({"name": f"{name}: straightforward vs generated, same valve voltages", "value": dv,
                         "unit": "V", "target": "< 1e-2", "ok": dv < 1e-2,
                         "detail": f"max |dV| over the first {r['calls_compared']} of {r['calls']} calls (the "
                                   "straightforward controller has no rest gains; they engage after them); mean-instruction ratio "
                                   f"{sf.mean / gen.mean:.2f}x, GPC-call ratio {sf.gpc_max / gen.gpc_max:.2f}x"})
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("configs", nargs="*", default=[str(REPO / "configs" / "paper_rodless.toml"),
                                                    str(REPO / "configs" / "paper_double_acting.toml")])
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-codegen-") as tmp:
        for i, cfg in enumerate(args.configs):
            d = Path(tmp) / str(i)
            d.mkdir()
            rows.append(bench_config(Path(cfg), d))
    print(f"{'config':22} {'N':>3} {'impl':16} {'instr/step':>10} {'GPC call':>8} {'inner call':>10} "
          f"{'M4 text':>8} {'data+bss':>8} {'NAME_t':>6} {'max|dV|':>8}")
    for r in rows:
        m4 = r["cortex_m4_float"]
        for impl in ("generated", "straightforward"):
            c = r[impl]
            print(f"{r['config']:22} {r['horizon']:3d} {impl:16} {c.mean:10.1f} {c.gpc_max:8d} {c.inner_max:10d} "
                  f"{m4['text']:8d} {m4['static_ram']:8d} {r['struct_bytes']['NAME_t']:6d} "
                  f"{r['max_valve_voltage_difference_V']:8.2g}")
    print("instr/step: mean over all calls; GPC call / inner call: the worst call that runs / skips the GPC; "
          "issue target < 400 instructions per NAME_step (x86-64, gcc -O2, callgrind)")
    if args.json:
        Path(args.json).write_text(json.dumps([as_json(r) for r in rows], indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
