"""Benchmark of the generated controller (issue 5): instructions per NAME_step on x86-64 -O2
(valgrind callgrind, which counts the same total on every run), beside a straightforward
implementation that recomputes the GPC free response from the full prediction matrices at every
call, and the Cortex-M4F sizes of the float build.

    .venv/bin/python benchmarks/bench_codegen.py [CONFIG ...] [--json FILE]

Each step count is the callgrind total collected inside the step function (callees included:
the CasADi law) over a recorded closed-loop sequence, divided by the number of calls.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from pneucascade.codegen import build, harness, replay  # noqa: E402
from pneucascade.codegen.render import render  # noqa: E402

STEPS = 400


def callgrind_per_call(exe: Path, function: str, calls: int) -> float:
    """Instructions collected inside ``function`` per call (callgrind --toggle-collect)."""
    out = exe.parent / f"{exe.name}.callgrind"
    res = subprocess.run([build.tool("valgrind"), "--tool=callgrind", f"--callgrind-out-file={out}",
                          f"--toggle-collect={function}", str(exe)], cwd=exe.parent, check=True,
                         capture_output=True, text=True)
    m = re.search(r"Collected\s*:\s*([0-9]+)", res.stderr)
    if m is None:
        raise RuntimeError(f"no callgrind total in: {res.stderr[-500:]}")
    return int(m.group(1)) / calls


def bench_config(config: Path, tmp: Path) -> dict:
    p = harness.prepare(config, tmp)
    spec, g = p.spec, p.synthesis.gpc
    rec = replay.as_float32(replay.record_closed_loop(spec, p.plant, n_steps=STEPS))
    ctx = dict(name=spec.name, uname=spec.uname, positions=list(rec.position), p1=list(rec.p1),
               p2=list(rec.p2), setpoints=list(rec.setpoint))
    main = tmp / "bench_main.c"
    main.write_text(render("bench_main.c.j2", spec.precision, **ctx))
    sf_ctx = {k: getattr(spec, k) for k in spec.__dataclass_fields__}
    sf_ctx.update(fm=np.asarray(g.Fm).tolist(), gp=np.asarray(g.Gp).tolist(), k=list(g.K),
                  u_scale=g.u_scale, hinf_order=spec.hinf_order)
    (tmp / "bench_straightforward.c").write_text(render("bench_straightforward.c.j2", spec.precision, **sf_ctx))
    gen = p.gen_dir.resolve()
    flags = [*build.STRICT_FLAGS, "-O2", "-I", str(gen), "-I", str(tmp)]
    gen_exe, sf_exe = tmp / "bench_generated", tmp / "bench_straightforward"
    subprocess.run([build.tool("gcc"), *flags, str(main), str(gen / f"{spec.name}.c"),
                    str(gen / f"{spec.name}_fl.c"), "-o", str(gen_exe)], cwd=tmp, check=True)
    subprocess.run([build.tool("gcc"), *flags, "-DBENCH_STRAIGHTFORWARD", "-Wno-missing-prototypes", str(main),
                    str(gen / f"{spec.name}_fl.c"), "-o", str(sf_exe)], cwd=tmp, check=True)
    v_gen = np.array([float(x) for x in build.run_host(gen_exe).split()[:-2]])
    v_sf = np.array([float(x) for x in build.run_host(sf_exe).split()[:-2]])
    m4 = build.object_sizes(build.build_m4_objects(p.gen_dir, tmp / "m4"))
    return {
        "config": spec.name, "horizon": spec.horizon, "precision": spec.precision, "calls": STEPS,
        "instructions_per_step_generated": callgrind_per_call(gen_exe, f"{spec.name}_step", STEPS),
        "instructions_per_step_straightforward": callgrind_per_call(sf_exe, "sf_step", STEPS),
        "max_valve_voltage_difference_V": float(np.max(np.abs(v_gen - v_sf))),
        "cortex_m4_float": {**m4, "static_ram": m4["data"] + m4["bss"]},
        "struct_bytes": json.loads((p.gen_dir / "manifest.json").read_text())["sizes"]["struct_bytes"],
    }


def run() -> list[dict]:
    """benchmarks/run protocol (rows); M4 sizes are reported by bench_m4_stack.py."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-codegen-") as tmp:
        for name in ("paper_rodless", "paper_double_acting"):
            d = Path(tmp) / name
            d.mkdir()
            r = bench_config(REPO / "configs" / f"{name}.toml", d)
            gen, sf = r["instructions_per_step_generated"], r["instructions_per_step_straightforward"]
            how = f"callgrind inside the step over {r['calls']} recorded closed-loop calls, gcc -O2, {r['precision']}"
            rows.append({"name": f"{name}: instructions/step, generated controller", "value": round(gen, 1),
                         "unit": "instr", "target": "", "ok": None, "detail": how})
            rows.append({"name": f"{name}: instructions/step, straightforward (full matrices)", "value": round(sf, 1),
                         "unit": "instr", "target": "same V as generated (1e-2)",
                         "ok": r["max_valve_voltage_difference_V"] < 1e-2,
                         "detail": f"{how}; free response recomputed from Fm, Gp each call; {sf / gen:.2f}x the "
                                   f"generated; max |dV| vs generated {r['max_valve_voltage_difference_V']:.2g} V"})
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
    print(f"{'config':22} {'N':>3} {'instr/step':>10} {'straightfwd':>11} {'ratio':>6} {'M4 text':>8} "
          f"{'data+bss':>8} {'NAME_t':>6} {'max|dV|':>8}")
    for r in rows:
        gen, sf = r["instructions_per_step_generated"], r["instructions_per_step_straightforward"]
        m4 = r["cortex_m4_float"]
        print(f"{r['config']:22} {r['horizon']:3d} {gen:10.1f} {sf:11.1f} {sf / gen:6.2f} {m4['text']:8d} "
              f"{m4['static_ram']:8d} {r['struct_bytes']['NAME_t']:6d} {r['max_valve_voltage_difference_V']:8.2g}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
