"""FMI co-simulation packaging (2.0, and 3.0 on request) shared by both FMUs (controller and testbed).

One table of :class:`Variable` rows per model is the single source of the value references: the
modelDescription.xml and the C (``model.h``, the value-reference macros and the settable table
the FMI glue checks) are rendered from it, so they cannot disagree. The FMI API itself is one
template per FMI version, ``fmu_glue.c.j2`` (2.0) and ``fmu3_glue.c.j2`` (3.0); each model adds ``model.h`` (identifier, GUID, sizes, its variables)
and a ``model.c`` with four hooks (start values, initialisation, one communication step, free).

The binary is compiled here against the standard FMI headers that fmpy installs inside its
package (``fmpy/c-code``); the sources travel in the FMU's ``sources/`` folder. The FMU archive
is deterministic: entries sorted, fixed time stamps and modes, GUID a hash of the content.
"""

from __future__ import annotations

import hashlib
import os
import platform
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pneucascade.errors import ToolMissingError
from . import build
from .render import render

Causality = Literal["parameter", "input", "output"]
Variability = Literal["fixed", "tunable", "discrete", "continuous"]
VarType = Literal["Real", "Integer"]
FmiVersion = Literal["2", "3"]
HOST_FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden")
# SI base-unit exponents of every unit a variable may carry (FMI 2.0 BaseUnit attributes)
BASE_UNITS = {"Pa": "kg=\"1\" m=\"-1\" s=\"-2\"", "Pa/s": "kg=\"1\" m=\"-1\" s=\"-3\"",
              "N": "kg=\"1\" m=\"1\" s=\"-2\"", "N/s": "kg=\"1\" m=\"1\" s=\"-3\"",
              "V": "kg=\"1\" m=\"2\" s=\"-3\" A=\"-1\"", "rad": "rad=\"1\"", "m": "m=\"1\"",
              "kg": "kg=\"1\"", "s": "s=\"1\""}


@dataclass(frozen=True)
class Variable:
    """One FMI scalar variable. ``start`` is None for a calculated output; ``unit`` is SI text."""

    name: str
    type: VarType
    causality: Causality
    variability: Variability
    description: str
    start: float | int | None = None
    unit: str = ""

    @property
    def initial(self) -> str | None:
        """The FMI ``initial`` attribute: exact for a parameter and an output with a start value."""
        if self.causality == "output":
            return "exact" if self.start is not None else "calculated"
        return None

    @property
    def settable(self) -> int:
        """0 output, 1 input (settable at any time), 2 parameter (settable before initialisation ends)."""
        return {"output": 0, "input": 1, "parameter": 2}[self.causality]


@dataclass(frozen=True)
class FmuModel:
    """What one FMU is made of: its variables and the C sources (name -> text) besides the glue."""

    identifier: str
    description: str
    variables: tuple[Variable, ...]
    sources: dict[str, str]        # model.c and every other C file; model.h is rendered here
    step_size_s: float              # the default communication step [s]
    stop_time_s: float
    units: tuple[str, ...] = ()     # the C files compiled (default: every *.c of sources)

    @property
    def compile_units(self) -> list[str]:
        """The files of ``sources/`` that the binary is compiled from (modelDescription's SourceFiles)."""
        return sorted(self.units) if self.units else sorted(n for n in self.sources if n.endswith(".c"))

    def numbered(self, vtype: VarType) -> list[tuple[int, Variable]]:
        """(value reference, variable) of one type; references count from 0 per type."""
        return list(enumerate(v for v in self.variables if v.type == vtype))


def c_macro(name: str) -> str:
    """``ref[3]`` -> ``REF_3``: the C macro name of a variable's value reference."""
    return "".join(ch if ch.isalnum() else "_" for ch in name.upper()).strip("_")


def _xml_number(v: float | int) -> str:
    return repr(int(v)) if isinstance(v, int) else repr(float(v))


def render_model(model: FmuModel, tool_version: str, fmi: FmiVersion = "2") -> tuple[str, str, str]:
    """(modelDescription.xml, model.h, the FMI glue) for ``model`` in FMI ``fmi``; the GUID
    (FMI 3.0: instantiation token) hashes everything else."""
    reals, ints = model.numbered("Real"), model.numbered("Integer")
    digest = hashlib.sha256(fmi.encode())
    for name in sorted(model.sources):
        digest.update(name.encode() + b"\0" + model.sources[name].encode() + b"\0")
    for v in model.variables:
        digest.update(repr(v).encode())
    guid = "{" + str(uuid.UUID(bytes=digest.digest()[:16])) + "}"
    # ModelVariables are listed Reals first, then Integers; their 1-based index in that list is
    # what ModelStructure refers to
    ordered = [(vr, v) for vr, v in reals] + [(vr, v) for vr, v in ints]
    outputs = [i + 1 for i, (_, v) in enumerate(ordered) if v.causality == "output"]
    initial_unknowns = [i + 1 for i, (_, v) in enumerate(ordered) if v.causality == "output" and v.start is None]
    # FMI 3.0: value references unique over all types, 0 for time (templates/fmu3_glue.c.j2)
    ordered3 = [(i + 1, v) for i, (_, v) in enumerate(ordered)]
    outputs3 = [vr for vr, v in ordered3 if v.causality == "output"]
    initial_unknowns3 = [vr for vr, v in ordered3 if v.causality == "output" and v.start is None]
    used = {v.unit for v in model.variables if v.unit} | ({"s"} if fmi == "3" else set())   # FMI 3.0: time [s]
    units = [(u, BASE_UNITS[u]) for u in sorted(used)]
    ctx = dict(identifier=model.identifier, description=model.description, guid=guid, version=tool_version,
               ordered=ordered, outputs=outputs, initial_unknowns=initial_unknowns,
               ordered3=ordered3, outputs3=outputs3, initial_unknowns3=initial_unknowns3, units=units, step_size=repr(model.step_size_s),
               stop_time=repr(model.stop_time_s), num=_xml_number, units_c=sorted({*model.compile_units, "fmu_glue.c"}), reals=reals, ints=ints, macro=c_macro)
    if fmi == "3":
        return (render("fmu3_model_description.xml.j2", "double", **ctx), render("fmu_model.h.j2", "double", **ctx),
                render("fmu3_glue.c.j2", "double", **ctx))
    return (render("fmu_model_description.xml.j2", "double", **ctx), render("fmu_model.h.j2", "double", **ctx),
            render("fmu_glue.c.j2", "double", **ctx))


def fmi_headers() -> Path:
    """The folder of the FMI 2.0 and 3.0 headers installed with fmpy (``fmpy/c-code``)."""
    try:
        import fmpy
    except ImportError as err:  # pragma: no cover - fmpy is a dependency
        raise ToolMissingError(f"fmpy is not installed ({err}); it provides the FMI 2.0 headers") from err
    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    for header in ("fmi2Functions.h", "fmi3Functions.h"):
        if not (folder / header).is_file():
            raise ToolMissingError(f"{folder}: no {header} in the installed fmpy")
    return folder


def platform_folder(fmi: FmiVersion = "2") -> str:
    """The binaries folder name of this host: FMI 2.0 linux64, darwin64, win64; FMI 3.0 the
    platform tuple (x86_64-linux, ...)."""
    if fmi == "3":
        system = {"Linux": "linux", "Darwin": "darwin", "Windows": "windows"}.get(platform.system(), "linux")
        arch = {"AMD64": "x86_64", "arm64": "aarch64"}.get(platform.machine(), platform.machine())
        return f"{arch}-{system}"
    bits = "64" if platform.architecture()[0] == "64bit" else "32"
    system = {"Linux": "linux", "Darwin": "darwin", "Windows": "win"}.get(platform.system(), "linux")
    return system + bits


def build_binary(files: dict[str, str], identifier: str, units: list[str], work: Path,
                 fmi: FmiVersion = "2") -> bytes:
    """Compile ``units`` (C files among ``files``) into the FMU's shared library with the host gcc."""
    cc = build.host_cc()
    src = work / "src"
    src.mkdir(parents=True)
    for name, text in files.items():
        (src / name).write_text(text, encoding="utf-8", newline="\n")
    out = work / f"{identifier}.so"
    cmd = [cc, *HOST_FLAGS, "-I", ".", "-I", str(fmi_headers()), *units, "-o", str(out), "-lm"]
    build.compile_in(cmd, src)
    return out.read_bytes()


def fmu_entries(model: FmuModel, tool_version: str, work: Path, fmi: FmiVersion = "2") -> dict[str, bytes]:
    """Every file of the FMU archive (path inside the zip -> bytes)."""
    xml, header, glue = render_model(model, tool_version, fmi)
    files = dict(model.sources)
    files["model.h"] = header
    files["fmu_glue.c"] = glue
    units = sorted({*model.compile_units, "fmu_glue.c"})
    binary = build_binary(files, model.identifier, units, work, fmi)
    entries = {"modelDescription.xml": xml.encode()}
    for name, text in files.items():
        entries[f"sources/{name}"] = text.encode()
    entries["sources/BUILD.txt"] = (
        "Build the binary from these files (host C compiler, FMI 2.0 headers on the include path):\n"
        f"  gcc {' '.join(HOST_FLAGS)} -I . -I <fmi{fmi} headers> {' '.join(units)} "
        f"-o {model.identifier}.so -lm\n").encode()
    if fmi == "3":
        entries["sources/buildDescription.xml"] = render("fmu3_build_description.xml.j2", "double",
                                                         identifier=model.identifier, units_c=units).encode()
    entries[f"binaries/{platform_folder(fmi)}/{model.identifier}.so"] = binary
    return entries


def write_fmu(model: FmuModel, tool_version: str, out: Path, fmi: FmiVersion = "2") -> Path:
    """Build ``model`` as an FMI ``fmi`` FMU and write it to ``out`` atomically (a temporary
    sibling, renamed)."""
    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="pneucascade-fmu-") as tmp:
        entries = fmu_entries(model, tool_version, Path(tmp), fmi)
        fd, part = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent)
        os.close(fd)
        try:
            with zipfile.ZipFile(part, "w", compression=zipfile.ZIP_DEFLATED) as zf:
                for name in sorted(entries):
                    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
                    info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
                    info.compress_type = zipfile.ZIP_DEFLATED
                    zf.writestr(info, entries[name])
            os.chmod(part, 0o644)
            os.replace(part, out)
        except BaseException:
            Path(part).unlink(missing_ok=True)
            raise
    return out
