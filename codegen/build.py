"""The one compiler wrapper: every C compiler, binutils and emulator run of the package is here.

It builds generated controllers (host shared libraries for ctypes, strict-warning objects,
Cortex-M4F objects with their sizes, bare-metal images for qemu mps2-an386) and the
co-simulation's compiled testbed (:func:`cached_library`).

* Discovery: :func:`tool` (a named executable), :func:`host_cc` (gcc, else cc); a missing tool
  raises :class:`~pneucascade.errors.ToolMissingError`.
* Flags: :data:`STRICT_FLAGS`, :data:`M4_FLAGS`, :data:`M4_SIZE_FLAGS`, :data:`LIBRARY_FLAGS`.
* Errors: every run is ``subprocess.run([...], cwd=..., check=True)``; a failing one raises
  :class:`ToolError`, a ``CalledProcessError`` (stderr kept) whose ``str()`` is one line.
* Caching: :func:`cached_library` and :func:`cached_shared_library` build into the one cache
  (:mod:`codegen.cache`), keyed by a hash of the sources, the compiler and the flags.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from pneucascade.errors import ToolMissingError, UserError

from .cache import cache_dir, content_key
from .render import PIL, Precision

STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wshadow", "-Wdouble-promotion",
                "-Wconversion", "-Werror")
M4_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-Os")
# The one Cortex-M4F size measurement (generate's manifest.json, make bench and the docs quote it):
# the float build of NAME.c and NAME_fl.c, each function and object in its own section.
M4_SIZE_FLAGS = (*M4_FLAGS, "-ffunction-sections", "-fdata-sections")
ARM_GCC = "arm-none-eabi-gcc"
# Host shared libraries of the co-simulation (the compiled testbed and loop, cosim/plant.py).
# -fno-math-errno lets gcc inline sqrt (no errno to set), -fno-semantic-interposition lets it
# inline CasADi's small helpers (casadi_sq, casadi_fmax) that -fPIC would call through the PLT:
# the same IEEE operations, about 25 % fewer instructions per RK4 step (callgrind, docs/campaigns.md)
LIBRARY_FLAGS = ("-O2", "-fno-math-errno", "-fno-semantic-interposition", "-std=c99", "-fPIC", "-shared")


class ToolError(UserError, subprocess.CalledProcessError):
    """A compiler, binutils or emulator run failed. ``str(err)`` is one line, ``tool: detail``,
    with the first line of its stderr that mentions an error (else its exit code); ``stderr``
    keeps the whole text."""

    def __init__(self, err: subprocess.CalledProcessError) -> None:
        subprocess.CalledProcessError.__init__(self, err.returncode, err.cmd, err.output, err.stderr)
        self.detail = next((ln.strip() for ln in (err.stderr or "").splitlines() if "error" in ln), "") or \
            f"exit code {err.returncode}"

    def __str__(self) -> str:
        return f"{Path(str(self.cmd[0])).name}: {self.detail[:200]}"

    def __reduce__(self):  # picklable across process pools
        return ToolError, (subprocess.CalledProcessError(self.returncode, self.cmd, self.output, self.stderr),)


def tool(name: str) -> str:
    """The path of executable ``name``; raises ToolMissingError when it is not installed."""
    path = shutil.which(name)
    if path is None:
        raise ToolMissingError(f"{name} is not installed (Debian: see the Makefile's DEBS)")
    return path


def host_cc() -> str:
    """The host C compiler: gcc, else cc; raises ToolMissingError when neither is installed."""
    path = shutil.which("gcc") or shutil.which("cc")
    if path is None:
        raise ToolMissingError("no C compiler found (install gcc; Debian: see the Makefile's DEBS)")
    return path


def controller_name(gen_dir: Path) -> str:
    """NAME of the controller generated in ``gen_dir`` (the folder holding NAME.h and NAME_fl.h)."""
    names = sorted(p.name[: -len("_fl.h")] for p in Path(gen_dir).glob("*_fl.h"))
    if len(names) != 1 or not (Path(gen_dir) / f"{names[0]}.c").is_file():
        raise ToolMissingError(f"{gen_dir}: no generated controller (expected NAME.h, NAME.c, NAME_fl.c)")
    return names[0]


def sources(gen_dir: Path) -> list[Path]:
    """The C sources of the controller in ``gen_dir``, absolute."""
    name = controller_name(gen_dir)
    gen = Path(gen_dir).resolve()
    return [gen / f"{name}.c", gen / f"{name}_fl.c"]


def precision_define(gen_dir: Path, precision: Precision) -> str:
    return f"-D{controller_name(gen_dir).upper()}_USE_DOUBLE={1 if precision == 'double' else 0}"


def _run(cmd: list[str], cwd: Path, timeout_s: float | None = None) -> subprocess.CompletedProcess:
    """Run ``cmd`` in ``cwd``, output captured; a failure raises :class:`ToolError`."""
    try:
        return subprocess.run(cmd, cwd=cwd, check=True, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.CalledProcessError as err:
        raise ToolError(err) from None


def _atomic_build(out: Path, build) -> Path:
    """Build ``out`` through ``build(tmp_path)`` in a temporary sibling, then rename it into place."""
    if out.exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".build-", dir=out.parent) as tmp:
        tmp_out = Path(tmp) / out.name
        build(tmp_out)
        os.replace(tmp_out, out)
    return out


def cached_library(sources: dict[str, str], defines: dict[str, str], stem: str) -> Path:
    """Compile the C ``sources`` (file name -> text; the .c ones are compiled, the others are
    headers beside them) with :data:`LIBRARY_FLAGS` and ``defines`` into ``lib<stem>.so`` in
    the cache; return its path (built once per key)."""
    cc = host_cc()
    flags = [*LIBRARY_FLAGS, *(f"-D{k}={v}" for k, v in sorted(defines.items()))]
    key = content_key(((f, s.encode()) for f, s in sources.items()), cc, *flags)
    out = cache_dir() / f"lib-{key}" / f"lib{stem}.so"

    def build(target: Path) -> None:
        with tempfile.TemporaryDirectory(prefix="pneucascade-cc-") as tmp:
            for fname, text in sources.items():
                (Path(tmp) / fname).write_text(text)
            c_files = [f for f in sorted(sources) if f.endswith(".c")]
            _run([cc, *flags, "-o", str(target), *c_files, "-lm"], cwd=Path(tmp))

    return _atomic_build(out, build)


def cached_shared_library(gen_dir: Path, precision: Precision) -> Path:
    """:func:`build_shared_library` of ``gen_dir`` into the cache, keyed by its .c/.h files'
    names and bytes, the precision and the compiler."""
    gen_dir = Path(gen_dir)
    sources(gen_dir)  # raises on an incomplete folder
    parts = [(p.name, p.read_bytes()) for p in sorted(gen_dir.glob("*")) if p.suffix in (".c", ".h")]
    key = content_key(parts, precision, tool("gcc"), *STRICT_FLAGS)
    name = controller_name(gen_dir)
    out = cache_dir() / f"lib-{key}" / f"lib{name}_{precision}.so"
    return _atomic_build(out, lambda target: build_shared_library(gen_dir, precision, target.parent))


def compile_objects(gen_dir: Path, out_dir: Path, *, cc: str = "gcc", precision: Precision = "float",
                    flags: tuple[str, ...] = ("-O2",), strict: bool = True) -> list[Path]:
    """Compile each source of ``gen_dir`` to ``out_dir/<stem>.o``; strict flags add -Werror.

    Raises :class:`ToolError` (a ``CalledProcessError`` with the compiler's stderr) on any warning.
    """
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    exe = tool(cc)
    objs = []
    for src in sources(gen_dir):
        obj = out_dir / (src.stem + ".o")
        cmd = [exe, *(STRICT_FLAGS if strict else ("-std=c99",)), *flags, precision_define(gen_dir, precision),
               "-I", str(src.parent), "-c", str(src), "-o", str(obj)]
        _run(cmd, cwd=out_dir)
        objs.append(obj)
    return objs


def build_shared_library(gen_dir: Path, precision: Precision, out_dir: Path) -> Path:
    """Build ``out_dir/libNAME_<precision>.so`` from the sources in ``gen_dir`` (host gcc, -O2,
    strict warnings) for :class:`codegen.ctypes_binding.Controller`."""
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    name = controller_name(gen_dir)
    lib = out_dir / f"lib{name}_{precision}.so"
    cmd = [tool("gcc"), *STRICT_FLAGS, "-O2", "-fPIC", "-shared", precision_define(gen_dir, precision),
           "-I", str(Path(gen_dir).resolve()), *map(str, sources(gen_dir)), "-o", str(lib)]
    _run(cmd, cwd=out_dir)
    return lib


def build_m4_objects(gen_dir: Path, out_dir: Path) -> list[Path]:
    """Cross-compile the float build for the Cortex-M4F (strict warnings, -Os)."""
    return compile_objects(gen_dir, out_dir, cc=ARM_GCC, precision="float", flags=M4_SIZE_FLAGS)


def m4_size_method(name: str) -> str:
    """The exact command line of :func:`build_m4_objects` and how :func:`object_sizes` sums, for
    the manifest (so that anyone can repeat the measurement)."""
    return (f"{ARM_GCC} {' '.join((*STRICT_FLAGS, *M4_SIZE_FLAGS))} -D{name.upper()}_USE_DOUBLE=0 -c, "
            f"for {name}.c and {name}_fl.c; text, data and bss summed over both objects by arm-none-eabi-size")


def object_sizes(objs: list[Path], size_tool: str = "arm-none-eabi-size") -> dict[str, int]:
    """Summed ``text``, ``data`` and ``bss`` [bytes] of ``objs`` (Berkeley format of size(1))."""
    res = _run([tool(size_tool), *map(str, objs)], cwd=Path(objs[0]).parent)
    total = {"text": 0, "data": 0, "bss": 0}
    for line in res.stdout.splitlines()[1:]:
        parts = line.split()
        total["text"] += int(parts[0])
        total["data"] += int(parts[1])
        total["bss"] += int(parts[2])
    return total


def defined_symbols(objs: list[Path], nm: str = "nm") -> list[str]:
    """Sorted external symbols defined by ``objs``."""
    res = _run([tool(nm), "-g", "--defined-only", *map(str, objs)], cwd=Path(objs[0]).parent)
    syms = {line.split()[-1] for line in res.stdout.splitlines() if re.match(r"^[0-9a-fA-F]+ [A-Z] ", line)}
    return sorted(syms)


def undefined_symbols(objs: list[Path], nm: str = "arm-none-eabi-nm") -> list[str]:
    """Sorted symbols ``objs`` together need from elsewhere (libgcc helpers, libm, libc)."""
    res = _run([tool(nm), "-u", *map(str, objs)], cwd=Path(objs[0]).parent)
    wanted = {line.split()[-1] for line in res.stdout.splitlines() if line.strip() and ":" not in line}
    return sorted(wanted - set(defined_symbols(objs, nm=nm)))


def build_qemu_image(gen_dir: Path, main_c: Path, out_dir: Path) -> Path:
    """Link the float controller, ``main_c`` and the start-up of ``codegen/pil`` into a
    bare-metal ELF for qemu-system-arm -M mps2-an386 (no libc: semihosting by hand)."""
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    elf = out_dir / "qemu_test.elf"
    cmd = [tool(ARM_GCC), *STRICT_FLAGS, *M4_FLAGS, "-ffp-contract=off", "-ffreestanding", "-nostdlib",
           precision_define(gen_dir, "float"), "-I", str(Path(gen_dir).resolve()), "-I", str(PIL),
           "-T", str(PIL / "mps2_an386.ld"), str(PIL / "startup_m4.c"), str(PIL / "semihost.c"),
           str(Path(main_c).resolve()), *map(str, sources(gen_dir)), "-lgcc", "-o", str(elf)]
    _run(cmd, cwd=out_dir)
    return elf


def cached_qemu_image(gen_dir: Path, main_text: str, stem: str) -> Path:
    """The bare-metal ELF of :func:`build_qemu_image` for the controller in ``gen_dir`` and the
    C text ``main_text``, built once per key (the sources, the start-up files and the flags) into
    ``<stem>-<key>/qemu_test.elf`` in the cache."""
    parts = [("main.c", main_text.encode())]
    parts += [(f"gen/{p.name}", p.read_bytes()) for p in sorted(Path(gen_dir).glob("*.[ch]"))]
    parts += [(f"pil/{p.name}", p.read_bytes()) for p in sorted(PIL.glob("*"))]
    key = content_key(parts, *STRICT_FLAGS, *M4_FLAGS)
    out = cache_dir() / f"{stem}-{key}" / "qemu_test.elf"

    def build(target: Path) -> None:
        work = target.parent / "work"
        work.mkdir()
        (work / "main.c").write_text(main_text)
        os.replace(build_qemu_image(gen_dir, work / "main.c", work), target)

    return _atomic_build(out, build)


def compile_in(cmd: list[str], cwd: Path) -> None:
    """Run a compiler command line ``cmd`` in ``cwd``; a failure raises :class:`ToolError`."""
    _run(cmd, cwd=Path(cwd))


ProcessTimeout = subprocess.TimeoutExpired   # raised by ``spawn(...).wait(timeout=...)``


def spawn(cmd: list[str]) -> subprocess.Popen:
    """Start ``cmd`` (an emulator, for the processor-in-the-loop) with pipes on stdin, stdout and
    stderr, unbuffered; the caller talks to it and stops it."""
    return subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=0)


def run_qemu(elf: Path, timeout_s: float = 60.0) -> str:
    """Run ``elf`` on qemu-system-arm -M mps2-an386 with semihosting; return its output
    (stdout and stderr: filter the lines you expect).

    Raises :class:`ToolError` (a ``CalledProcessError``) when the program exits with a failure.
    """
    cmd = [tool("qemu-system-arm"), "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none",
           "-serial", "none", "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)]
    res = _run(cmd, cwd=Path(elf).parent, timeout_s=timeout_s)
    return res.stdout + res.stderr  # qemu 7.2 writes semihosting output on stderr


def build_host_replay(gen_dir: Path, main_c: Path, out_dir: Path, cc: str = "gcc",
                      controller_flags: tuple[str, ...] = ()) -> Path:
    """The same replay main as :func:`build_qemu_image`, float build, for the host (-O2,
    -ffp-contract=off like the M4 image, so that both round every operation the same way).
    ``controller_flags`` are added for the controller's own sources only, not for the main and
    its stdio (e.g. ``-U__GNUC__`` for the portable code path)."""
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    exe = out_dir / "host_replay"
    flags = ("-O2", "-ffp-contract=off")
    ctl = compile_objects(gen_dir, out_dir / "obj", cc=cc, flags=(*flags, *controller_flags))
    cmd = [tool(cc), *STRICT_FLAGS, *flags, precision_define(gen_dir, "float"),
           "-I", str(Path(gen_dir).resolve()), "-I", str(PIL), str(PIL / "semihost_host.c"),
           str(Path(main_c).resolve()), *map(str, ctl), "-o", str(exe)]
    _run(cmd, cwd=out_dir)
    return exe


def run_host(exe: Path, timeout_s: float = 60.0) -> str:
    """Run a host executable; return its stdout (raises CalledProcessError on failure)."""
    return _run([str(exe)], cwd=Path(exe).parent, timeout_s=timeout_s).stdout
