"""The code-generation stage: spec -> render -> (cross-)compile for the manifest -> move into place.

``generate(cfg, out_dir)`` runs the real model and synthesis stages, renders and measures every
file in a temporary folder and writes ``out_dir`` only when everything succeeded, so bad input
never leaves a partial write. ``out_dir`` is replaced only when it is new, empty or holds nothing
but a previous generation (see :func:`write_tree`): no file that pneucascade did not write is
ever deleted or overwritten. Output is byte-for-byte deterministic: no
timestamps, no absolute paths; the tool version and the config hash are stamped instead.
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from pneucascade.config import Config
from pneucascade.errors import ConfigError, ToolMissingError
from pneucascade.jsonsafe import json_safe
from . import build
from .casadi_law import casadi_sources
from .predict import SYNC_PRED, SYNC_YPRED, pred_s_lim, pred_tol
from .render import render
from .spec import (FLUSH_TINY, STATUS_BAD_INPUT, STATUS_GPC_RAN, STATUS_REF_LIMITED, STATUS_SATURATED,
                   STATUS_POSITION_PREDICTED, STATUS_PRESSURE_PREDICTED, STATUS_SENSOR_FAULT, STATUS_SINGULAR, SYNC_GAP, GPC_INTERP_MAX, SYNC_POSITION, SYNC_REF,
                   ControllerSpec, controller_spec)


def file_names(name: str) -> list[str]:
    """The files of one generated folder, in manifest order."""
    return [f"{name}.h", f"{name}.c", f"{name}_fl.h", f"{name}_fl.c", f"{name}.mk", "CMakeLists.txt",
            "manifest.json"]


# Terms of the GPC preview sum per VLDM block on the Cortex-M4F (2 x 10 of its 32 single registers).
PREVIEW_BLOCK = 10

def template_context(spec: ControllerSpec, hinf_method: str) -> dict[str, Any]:
    """The names every template sees: the spec's fields plus derived sizes."""
    ctx = {k: getattr(spec, k) for k in spec.__dataclass_fields__}
    ctx.update(dataclasses.asdict(spec.plausibility))   # plaus_* (codegen/plausibility.py)
    ctx.update(dataclasses.asdict(spec.rest), rest_on=bool(spec.rest.rest_c_tab))   # rest_* (codegen/rest_gpc.py)
    ctx.update(version=spec.tool_version, hinf_order=spec.hinf_order, n_dtheta=spec.n_dtheta,
               n_c=len(spec.gpc_c_dy), n_r=len(spec.gpc_r), n_t=len(spec.gpc_t), n_ddp=spec.n_ddp,
               n_payload=len(spec.payload_grid_kg), ts_us=spec.ts_us, flush_tiny=FLUSH_TINY,
               hinf_method=hinf_method, vel_ss=spec.vel_ss, gpc_inv_t1=spec.gpc_inv_t1,
               sync_position=SYNC_POSITION, sync_ref=SYNC_REF, sync_gap=SYNC_GAP, sync_pred=SYNC_PRED, sync_ypred=SYNC_YPRED,
               status_gpc_ran=STATUS_GPC_RAN,
               gpc_interp_max=GPC_INTERP_MAX, gpc_ref_min=spec.gpc_ref_range[0],
               gpc_ref_max=spec.gpc_ref_range[1], valve_sum_exact=spec.valve_sum_exact,
               preview_block=PREVIEW_BLOCK)
    pl = spec.plausibility   # the sensor prediction's halves (codegen/predict.py); neither: none generated
    ctx.update(ppred=pl.pred_n > 0 and pl.pred_pos, ypred=pl.pred_n > 0 and pl.plaus_samples > 0 and pl.pred_y)
    ctx["pred_n"] = pl.pred_n if ctx["ppred"] or ctx["ypred"] else 0
    ctx.update(pred_tol=pred_tol(pl, spec.s_per_load), pred_s_lim=pred_s_lim(spec))
    return ctx


def render_sources(spec: ControllerSpec, plant: Any, hinf_method: str) -> dict[str, str]:
    """Every generated file but manifest.json, as text."""
    name, p = spec.name, spec.precision
    ctx = template_context(spec, hinf_method)
    law = casadi_sources(name, plant)
    ctx.update(casadi_version=law.casadi_version, casadi_source=law.source, casadi_header=law.header,
               casadi_static_law=law.static_law, libm=list(law.libm))
    return {
        f"{name}.h": render("header.h.j2", p, **ctx),
        f"{name}.c": render("source.c.j2", p, **ctx),
        f"{name}_fl.h": render("fl.h.j2", p, **ctx),
        f"{name}_fl.c": render("fl.c.j2", p, **ctx),
        f"{name}.mk": render("makefile.mk.j2", p, **ctx),
        "CMakeLists.txt": render("CMakeLists.txt.j2", p, **ctx),
    }


def measure(gen_dir: Path) -> tuple[list[str], dict[str, Any]]:
    """(C symbols, Cortex-M4F sizes) of the controller in ``gen_dir``; sizes None without the
    cross compiler. Symbols come from the host gcc build."""
    with tempfile.TemporaryDirectory(prefix="pneucascade-measure-") as tmp:
        objs = build.compile_objects(gen_dir, Path(tmp) / "host")
        symbols = build.defined_symbols(objs)
        try:
            m4 = build.build_m4_objects(gen_dir, Path(tmp) / "m4")
            sizes: dict[str, Any] = build.object_sizes(m4)
            sizes["static_ram"] = sizes["data"] + sizes["bss"]
            sizes["tool"] = build.m4_size_method(build.controller_name(gen_dir))
            sizes["double_precision_symbols"] = [s for s in build.undefined_symbols(m4)
                                                 if s.startswith("__aeabi_d") or s == "__aeabi_f2d"]
        except ToolMissingError as err:
            sizes = {"text": None, "data": None, "bss": None, "note": str(err)}
    return symbols, sizes


def _without_timings(obj: Any) -> Any:
    """Drop wall-clock measurements (keys ending in ``_seconds``): the manifest must be deterministic."""
    if isinstance(obj, dict):
        return {k: _without_timings(v) for k, v in obj.items() if not str(k).endswith("_seconds")}
    if isinstance(obj, (list, tuple)):
        return [_without_timings(v) for v in obj]
    return obj


def manifest(cfg: Config, spec: ControllerSpec, plant: Any, synthesis: Any, files: dict[str, str],
             symbols: list[str], sizes: dict[str, Any]) -> dict[str, Any]:
    """The manifest.json content (plain data; see docs/firmware.md)."""

    from .ctypes_binding import struct_types

    fit = plant.valve_fit
    layout = {"embedded": spec.to_json()}
    structs = {n: ctypes.sizeof(s) for n, s in zip(("NAME_t", "NAME_in_t", "NAME_out_t"),
                                                     struct_types(layout, spec.precision))}
    return json_safe({
        "name": spec.name, "tool_version": spec.tool_version, "config_hash": spec.config_hash,
        "precision": spec.precision,
        "files": [{"name": n, "sha256": hashlib.sha256(files[n].encode()).hexdigest()} for n in sorted(files)],
        "symbols": symbols,
        "UNAME_HORIZON": spec.horizon, "horizon": spec.horizon, "Ts": spec.step_period_s,
        "outer_Ts": spec.outer_period_s, "inner_rate_multiple": spec.inner_rate_multiple,
        "status_flags": {"SATURATED": STATUS_SATURATED, "BAD_INPUT": STATUS_BAD_INPUT, "SINGULAR": STATUS_SINGULAR,
                         "REF_LIMITED": STATUS_REF_LIMITED, "GPC_RAN": STATUS_GPC_RAN, "SENSOR_FAULT": STATUS_SENSOR_FAULT,
                         "POSITION_PREDICTED": STATUS_POSITION_PREDICTED,
                         "PRESSURE_PREDICTED": STATUS_PRESSURE_PREDICTED},
        "sizes": {"cortex_m4_float": sizes,
                  "struct_bytes": {**structs, "note": f"{spec.precision} build, 4-byte int32 alignment: "
                                   "the same on x86-64 and the Cortex-M4"}},
        "linearized_output": plant.linearized_output,
        "plant": {"gamma": plant.polytropic_index, "r": plant.gas_constant, "T": plant.temperature_K,
                  "A1": plant.A1, "A2": plant.A2, "V1_0": plant.V1_0, "V2_0": plant.V2_0,
                  "units": "gamma 1, r J/(kg K), T K, A m^2, V m^3; V1 = V1_0 + A1 s, V2 = V2_0 - A2 s, "
                           "s in m from mid-stroke"},
        "valve": {"p_scale": fit.p_scale, "phi": list(fit.phi), "psi": list(fit.psi),
                  "units": "q_m = phi(p/p_scale) + psi(p/p_scale) u, ascending powers, q_m kg/s, "
                           "u V relative to neutral, p_scale Pa"},
        # as `synth --json` prints them, minus solver wall times
        **_without_timings(synthesis.to_json()),
        "embedded": spec.to_json(),
    })


class NotOurFolderError(ConfigError):
    """The output folder holds files that pneucascade did not write; nothing was changed."""


def previous_generation(out_dir: Path) -> list[str] | None:
    """The file names of the previous generation in ``out_dir`` (manifest.json included), or
    None when ``out_dir`` holds anything else.

    A folder counts as a previous generation only if every entry in it is a regular file listed
    in its manifest.json, each with the sha256 recorded there (an edited file is the user's).
    An empty folder is an empty generation ([]).
    """
    entries = sorted(p.name for p in Path(out_dir).iterdir())
    if not entries:
        return []
    try:
        man = json.loads((Path(out_dir) / "manifest.json").read_text(encoding="utf-8"))
        listed = {f["name"]: f["sha256"] for f in man["files"]}
        if not isinstance(man.get("name"), str) or not isinstance(man.get("tool_version"), str):
            return None
    except (OSError, ValueError, KeyError, TypeError):
        return None
    for fname in entries:
        path = Path(out_dir) / fname
        if fname == "manifest.json":
            continue
        if fname not in listed or path.is_symlink() or not path.is_file():
            return None
        if hashlib.sha256(path.read_bytes()).hexdigest() != listed[fname]:
            return None
    return entries


def foreign_entries(out_dir: Path) -> list[str]:
    """The entries of an existing ``out_dir`` that stop :func:`write_tree` from replacing it:
    [] when it is empty or holds only a previous generation, else the names that are not ours
    (files not in its manifest.json, edited files, folders), at most five."""
    out_dir = Path(out_dir)
    if previous_generation(out_dir) is not None:
        return []
    try:
        man = json.loads((out_dir / "manifest.json").read_text(encoding="utf-8"))
        listed = {f["name"]: f["sha256"] for f in man["files"]}
    except (OSError, ValueError, KeyError, TypeError):
        listed = {}
    bad = []
    for path in sorted(out_dir.iterdir()):
        if path.name == "manifest.json" and listed:
            continue
        if path.name in listed and path.is_file() and not path.is_symlink():
            if hashlib.sha256(path.read_bytes()).hexdigest() != listed[path.name]:
                bad.append(f"{path.name}, changed since it was generated")
        else:
            bad.append(path.name + ("/" if path.is_dir() else ""))
    return bad[:5] or ["manifest.json"]


def check_out_dir(out_dir: Path) -> None:
    """Raise :class:`NotOurFolderError` (one line) unless :func:`write_tree` may write ``out_dir``:
    a new folder, an empty one, or one holding only a previous generation."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError("--out", str(out_dir), "is an existing file; give a folder")
    if out_dir.is_dir():
        bad = foreign_entries(out_dir)
        if bad:
            raise NotOurFolderError(
                "--out", str(out_dir),
                f"holds files pneucascade did not write ({'; '.join(bad)}); give a new or empty folder, "
                "or a folder of a previous generation (nothing was written)")


def _same_content(folder: Path, files: dict[str, str]) -> bool:
    try:
        return sorted(p.name for p in folder.iterdir()) == sorted(files) and all(
            (folder / n).read_bytes() == t.encode("utf-8") for n, t in files.items())
    except OSError:
        return False


def write_tree(out_dir: Path, files: dict[str, str]) -> None:
    """Write ``files`` (name -> text) as the folder ``out_dir``, never deleting a file that
    pneucascade did not write.

    * ``out_dir`` missing: the files are written into a fresh temporary sibling, which is then
      renamed into place (missing parents are created), so a reader sees all or nothing.
    * ``out_dir`` empty or holding only a previous generation (:func:`previous_generation`):
      the new files are staged in a hidden temporary folder inside it and moved over the old
      ones one by one (``os.replace``); files of the previous generation that are no longer
      generated are removed. This also works for the current folder (``--out .``).
    * anything else: :class:`NotOurFolderError` and nothing is written.
    """
    out_dir = Path(out_dir)
    check_out_dir(out_dir)
    if out_dir.is_dir():
        _replace_in_place(out_dir, files)
        return
    out_dir.parent.mkdir(parents=True, exist_ok=True)  # OSError: the generate command reports it
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        tmp.chmod(0o755)  # mkdtemp makes it private; the result is an ordinary folder
        for fname, text in files.items():
            (tmp / fname).write_text(text, encoding="utf-8", newline="\n")
        try:
            tmp.rename(out_dir)
        except OSError:
            # someone created out_dir meanwhile (a concurrent run of the same design): keep theirs
            # if it is identical, else replace it only if it is ours to replace
            if out_dir.is_dir() and _same_content(out_dir, files):
                shutil.rmtree(tmp)
                return
            check_out_dir(out_dir)
            _replace_in_place(out_dir, files)
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _replace_in_place(out_dir: Path, files: dict[str, str]) -> None:
    """Replace a previous generation (or fill an empty folder) inside ``out_dir`` itself."""
    old = previous_generation(out_dir) or []
    tmp = Path(tempfile.mkdtemp(prefix=".pneucascade.tmp-", dir=out_dir))
    try:
        for fname, text in files.items():
            (tmp / fname).write_text(text, encoding="utf-8", newline="\n")
            (tmp / fname).chmod(0o644)
        # manifest.json last: until then the folder's manifest still describes the old files
        for fname in sorted(files, key=lambda n: n == "manifest.json"):
            os.replace(tmp / fname, out_dir / fname)
        for fname in old:
            if fname not in files:
                (out_dir / fname).unlink(missing_ok=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def generate(cfg: Config, out_dir: Path, *, plant: Any = None, synthesis: Any = None) -> dict[str, str]:
    """Generate the controller of ``cfg`` into ``out_dir``; returns the files written (name -> text).

    ``plant`` and ``synthesis`` default to the real stages (``model.build_plant``,
    ``synthesis.pipeline.synthesize``); passing them avoids recomputing.
    """
    check_out_dir(out_dir)  # refuse a folder of someone else's files before any work
    if plant is None:
        from pneucascade.model import build_plant

        plant = build_plant(cfg)
    if synthesis is None:
        from pneucascade.synthesis.pipeline import synthesize

        synthesis = synthesize(cfg)
    spec = controller_spec(cfg, plant, synthesis)
    files = render_sources(spec, plant, str(getattr(synthesis.hinf, "method", "tustin")))
    with tempfile.TemporaryDirectory(prefix="pneucascade-gen-") as tmp:
        stage = Path(tmp) / spec.name
        stage.mkdir()
        for fname, text in files.items():
            (stage / fname).write_text(text, encoding="utf-8", newline="\n")
        symbols, sizes = measure(stage)
    files["manifest.json"] = json.dumps(manifest(cfg, spec, plant, synthesis, files, symbols, sizes),
                                        indent=2, allow_nan=False) + "\n"
    write_tree(out_dir, files)
    return files
