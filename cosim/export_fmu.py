"""``auv-cosim export-fmu``: the FMUs to hand to other tools, with binaries for every platform.

The command runs the project's CMake build (``fmu_src/``) with ``AUV_FMU_PLATFORMS``, so the
archives are made exactly as ``pip install .`` makes its own (the same ``modelDescription.xml``,
``sources/`` and ``documentation/``), with binaries cross-compiled for the platforms of
``fmu_src/cmake/platforms.cmake``, and copies every archive the build lists
(``fmu_archives.txt``: ``AUV6DOF.fmu``, ``AUV6DOF-fmi3.fmu`` and any further FMU of the project)
into ``--out``.

- ``--all-platforms``: every platform of the table, or exit status 2 with one line naming what
  is missing and the package that adds it (no partial archive is written).
- without it: what this machine can build; the missing platforms are listed, each with its
  package.

The toolchains: zig (PyPI ``ziglang``, ``pip install '.[export]'``) for Linux x86_64/aarch64
(glibc 2.17) and macOS x86_64/arm64, Debian's MinGW-w64 for Windows 64/32-bit, ``llvm-lipo``
(Debian ``llvm``) for the universal ``darwin64``; and CMake (PyPI ``cmake``), Eigen (PyPI
``cmeel-eigen``) and a C++17 compiler for this machine's build-time tools. The zig cache
(``~/.cache/zig``) keeps what zig compiled for each target, so a second export is quicker.

Exit status: 0 written; 1 the build failed (the last lines of the build log are shown and the
log is kept); 2 bad input or a missing toolchain under ``--all-platforms``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import CosimError

__all__ = ["ExportError", "ExportInputError", "PlatformStatus", "add_parser", "export_fmus"]

PROG = "auv-cosim export-fmu"


class ExportError(CosimError, RuntimeError):
    """The build of the archives failed (exit status 1)."""


class ExportInputError(CosimError, ValueError):
    """A bad argument or a missing toolchain the user asked for (exit status 2)."""


@dataclass(frozen=True)
class PlatformStatus:
    """One line of the build's ``fmu_platforms.txt``.

    ``status`` is ``native`` (this machine's own compiler builds it), ``built`` (cross-compiled)
    or ``missing``; ``detail`` names the compiler, or what is missing and its package.
    """

    platform: str
    status: str
    detail: str


def source_dir() -> Path:
    """Find the ``fmu_src/`` tree of the imported :mod:`cosim` (a checkout's, else the installed).

    ``pip install .`` installs the tree as ``cosim/fmu_src`` (so an installed package exports
    from the sources it was built from); a source checkout has it beside ``cosim/``.
    """
    package = Path(__file__).resolve().parent
    for candidate in (package.parent / "fmu_src", package / "fmu_src"):
        if (candidate / "CMakeLists.txt").is_file() and \
                (candidate / "cmake" / "platforms.cmake").is_file():
            return candidate
    raise ExportInputError(
        f"no fmu_src/ beside {package} nor installed in it: run from a checkout of the project "
        "or reinstall it (pip install .), or pass --source DIR")


def _cmake() -> str:
    exe = shutil.which("cmake")
    if exe is None:
        try:  # the PyPI cmake package (part of the [export] extra)
            bin_dir = importlib.import_module("cmake").CMAKE_BIN_DIR
        except (ImportError, AttributeError):
            bin_dir = None
        if bin_dir and (Path(bin_dir) / "cmake").is_file():
            exe = str(Path(bin_dir) / "cmake")
    if exe is None:
        raise ExportInputError("cmake not found: pip install cmake (or pip install '.[export]')")
    return exe


def _eigen_prefix() -> str | None:
    """Return this interpreter's cmeel-eigen prefix, if installed (else CMake searches itself)."""
    try:
        proc = subprocess.run([sys.executable, "-m", "cmeel", "cmake"], capture_output=True,
                              text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return None
    prefix = proc.stdout.strip()
    return prefix if proc.returncode == 0 and prefix else None


def read_platforms(build: Path) -> list[PlatformStatus]:
    """Read the platforms a configured build makes or misses (``<build>/fmu_platforms.txt``)."""
    rows = []
    for line in (build / "fmu_platforms.txt").read_text().splitlines():
        if line.strip():
            platform, status, detail = line.split("|", 2)
            rows.append(PlatformStatus(platform, status, detail))
    return rows


def _tail(log: Path, n: int = 12) -> str:
    lines = log.read_text(errors="replace").splitlines()
    errors = [line for line in lines if "error" in line.lower()]
    return "\n".join((errors or lines)[-n:])


def _run_logged(cmd: list[str], log: Path, what: str) -> None:
    with log.open("a") as f:
        f.write("$ " + " ".join(cmd) + "\n")
        f.flush()
        proc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT)
    if proc.returncode != 0:
        raise ExportError(f"{what} failed (exit {proc.returncode}); the log is {log}:\n"
                          f"{_tail(log)}")


def export_fmus(out: Path, all_platforms: bool = False, build_dir: Path | None = None,
                source: Path | None = None, jobs: int | None = None,
                defines: tuple[str, ...] = (), report=print) -> list[Path]:
    """Build the FMU archives for every platform this machine can (or must) build, into ``out``.

    Parameters
    ----------
    out : Path
        Folder to write the archives to (created if missing).
    all_platforms : bool
        Require every platform of ``fmu_src/cmake/platforms.cmake``; a missing toolchain raises
        :class:`ExportInputError` before anything is built.
    build_dir : Path, optional
        CMake build folder, kept for a quicker next export; default a temporary folder that is
        removed afterwards (kept when the build fails, for its log).
    source : Path, optional
        The ``fmu_src/`` tree (default :func:`source_dir`).
    jobs : int, optional
        Parallel build jobs (default: the CPU count).
    defines : tuple of str
        Further ``NAME=VALUE`` CMake definitions (e.g. ``AUV_WERROR=ON``).
    report : callable
        Receives the progress lines (default :func:`print`).

    Returns
    -------
    list of Path
        The archives written, in the build's order.
    """
    if out.exists() and not out.is_dir():
        raise ExportInputError(f"--out {out}: exists and is not a folder")
    for define in defines:
        if "=" not in define or not define.split("=", 1)[0]:
            raise ExportInputError(f"-D {define}: expected NAME=VALUE")
    src = (source or source_dir()).resolve()
    if not (src / "CMakeLists.txt").is_file():
        raise ExportInputError(f"--source {src}: no CMakeLists.txt there")
    cmake = _cmake()
    temporary = build_dir is None
    build = Path(tempfile.mkdtemp(prefix="auv-export-")) if build_dir is None else build_dir
    build.mkdir(parents=True, exist_ok=True)
    log = build / "export.log"
    log.write_text("")
    keep = not temporary  # a failed build keeps its folder, for the log
    try:
        args = [cmake, "-S", str(src), "-B", str(build), f"-DPython3_EXECUTABLE={sys.executable}",
                "-DCMAKE_BUILD_TYPE=Release", "-DAUV_FMU_PLATFORMS=available"]
        prefix = _eigen_prefix()
        if prefix:
            args.append(f"-DCMAKE_PREFIX_PATH={prefix}")
        args += [f"-D{d}" for d in defines]
        _run_logged(args, log, "configuring the build (cmake)")
        platforms = read_platforms(build)
        missing = [p for p in platforms if p.status == "missing"]
        if missing and all_platforms:
            raise ExportInputError("--all-platforms: " + "; ".join(
                f"{p.platform} needs {p.detail}" for p in missing))
        built = [p.platform for p in platforms if p.status != "missing"]
        report(f"{PROG}: building {', '.join(built)} (the first time, zig compiles each "
               "target's C++ runtime into its cache: minutes)")
        for p in missing:
            report(f"{PROG}: without {p.platform}: no {p.detail}")
        native = [p for p in platforms if p.status == "native"]
        for p in native:
            report(f"{PROG}: {p.platform} is this machine's own build ({p.detail}): it needs "
                   f"this machine's C library or a newer one (zig builds it for glibc 2.17)")
        _run_logged([cmake, "--build", str(build), "-j", str(jobs or os.cpu_count() or 2)], log,
                    "building the FMUs")
        archives = [Path(line) for line in (build / "fmu_archives.txt").read_text().splitlines()
                    if line.strip()]
        out.mkdir(parents=True, exist_ok=True)
        written = []
        for archive in archives:
            target = out / archive.name
            shutil.copyfile(archive, target)
            with zipfile.ZipFile(target) as z:
                folders = sorted({n.split("/")[1] for n in z.namelist()
                                  if n.startswith("binaries/") and n.count("/") >= 2})
            report(f"{PROG}: wrote {target} ({target.stat().st_size / 1e6:.1f} MB): "
                   f"{' '.join(folders)}")
            written.append(target)
        return written
    except ExportError:
        keep = True
        raise
    finally:
        if not keep:
            shutil.rmtree(build, ignore_errors=True)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the ``export-fmu`` command to the ``auv-cosim`` parser."""
    p = sub.add_parser(
        "export-fmu",
        help="write the FMUs with binaries for other platforms (Linux, Windows, macOS)",
        description="Build AUV6DOF.fmu and AUV6DOF-fmi3.fmu (and every further FMU of the "
        "project) with binaries cross-compiled for the platforms of fmu_src/cmake/platforms.cmake.",
        epilog="examples:\n  auv-cosim export-fmu --all-platforms --out dist\n"
        "  auv-cosim export-fmu --out dist      # what this machine can build\n\n"
        "toolchains: pip install '.[export]' (zig, cmake, Eigen); apt-get install "
        "g++-mingw-w64-x86-64-posix g++-mingw-w64-i686-posix llvm\n"
        "exit status: 0 written, 1 build failed, 2 bad input or (with --all-platforms) a "
        "missing toolchain",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", metavar="DIR", required=True, help="folder to write the FMUs to")
    p.add_argument("--all-platforms", action="store_true",
                   help="every platform, or fail naming the missing toolchain")
    p.add_argument("--build-dir", metavar="DIR", type=Path,
                   help="CMake build folder to keep (default: a temporary one)")
    p.add_argument("--source", metavar="DIR", type=Path,
                   help="the fmu_src/ tree (default: the checkout's, else the installed copy)")
    p.add_argument("--jobs", metavar="N", type=int, help="parallel build jobs (default: CPU count)")
    p.add_argument("-D", dest="defines", metavar="NAME=VALUE", action="append", default=[],
                   help="a further CMake definition, e.g. -D AUV_WERROR=ON")
    p.set_defaults(func=_cmd)


def _cmd(args: argparse.Namespace) -> int:
    if args.jobs is not None and args.jobs < 1:
        print(f"auv-cosim: error: --jobs {args.jobs}: must be >= 1", file=sys.stderr)
        return 2
    try:
        export_fmus(Path(args.out), all_platforms=args.all_platforms, build_dir=args.build_dir,
                    source=args.source, jobs=args.jobs, defines=tuple(args.defines))
    except ExportInputError as exc:
        print(f"auv-cosim: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except ExportError as exc:
        first, _, rest = str(exc).partition("\n")
        print(f"auv-cosim: error: {first}", file=sys.stderr)
        if rest:
            print(rest, file=sys.stderr)
        return 1
    return 0
