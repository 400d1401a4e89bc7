"""The macOS binaries of the all-platform archives, checked statically: no macOS runs here.

Every model's archives (plant, controller, mission; both versions: fixture ``model_kind``).

What a Mac's loader (dyld) reads, through LLVM's tools (Debian ``llvm``):

- the architectures: ``llvm-lipo -info`` gives ``x86_64 arm64`` for the FMI 2.0 ``darwin64``
  (one universal file, what FMPy and other FMI 2.0 importers load on either kind of Mac) and one
  architecture for each FMI 3.0 folder;
- per architecture slice: a 64-bit Mach-O dylib (MH_DYLIB) built for macOS with the stated minimum
  version (LC_BUILD_VERSION, minos 11.0), linking only ``/usr/lib/libSystem.B.dylib`` (zig links
  libc++ statically); the arm64 slices carry a code signature (LC_CODE_SIGNATURE: Apple silicon
  runs only signed code; zig signs ad hoc, as Apple's linker does, and like it not x86_64);
- its export trie (what ``dlsym`` finds) holds exactly the FMI functions of the version, and
  besides them only ``__mh_dylib_header`` and ``___dso_handle``, the image's own header address,
  which zig's Mach-O linker always exports (it defines both without the private-extern bit and
  refuses a definition of them from an object; Apple's ld64 keeps them private). They are data
  symbols of the image itself, never code, and a two-level namespace (every macOS binary since
  10.1) binds no other image to them. ``llvm-nm`` gives the same global defined set.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from fmi3_harness import FMI3_CS_FUNCTIONS
from fmi_harness import FMI2_CS_FUNCTIONS
from native_build import FmuKind, run
from platform_tools import lipo_archs, llvm_tool, macho_info

pytestmark = pytest.mark.slow

#: folder -> its architectures, per FMI version
DARWIN = {"2.0": {"darwin64": ("x86_64", "arm64")},
          "3.0": {"x86_64-darwin": ("x86_64",), "aarch64-darwin": ("arm64",)}}
#: exported by zig's Mach-O linker into every dylib (see the module docstring)
LINKER_HEADER_SYMBOLS = frozenset({"__mh_dylib_header", "___dso_handle"})
MINIMUM_MACOS = "11.0"


def _dylibs(kind: FmuKind, unzipped: Path) -> list[tuple[str, Path, tuple[str, ...]]]:
    return [(folder, unzipped / "binaries" / folder / kind.binary_name(folder), archs)
            for folder, archs in DARWIN[kind.version].items()]


def test_architectures(model_kind: FmuKind, model_exported_unzipped: Path) -> None:
    for folder, dylib, archs in _dylibs(model_kind, model_exported_unzipped):
        found = lipo_archs(dylib)
        print(f"{folder}: {found}")
        assert sorted(found) == sorted(archs), folder
        if len(archs) > 1:
            fat = dylib.read_bytes()[:4]
            assert fat == bytes.fromhex("cafebabe"), f"{folder} is not a universal (fat) file"


def test_each_slice_is_a_signed_dylib_for_macos_11_linking_only_libsystem(
        model_kind: FmuKind, model_exported_unzipped: Path) -> None:
    for folder, dylib, archs in _dylibs(model_kind, model_exported_unzipped):
        for arch in archs:
            info = macho_info(dylib, arch)
            print(folder, info)
            assert info.file_type == "DYLIB", (folder, arch)
            assert info.platform == "macos" and info.minos == MINIMUM_MACOS, (folder, arch)
            assert info.dylibs == ("/usr/lib/libSystem.B.dylib",), (folder, arch, info.dylibs)
            # Apple silicon runs only signed code (zig signs ad hoc, as Apple's linker does);
            # Intel Macs need no signature and zig, like ld64, writes none for x86_64
            assert info.code_signature == (arch == "arm64"), (folder, arch)


def test_exports_exactly_the_fmi_functions(model_kind: FmuKind,
                                           model_exported_unzipped: Path) -> None:
    functions = FMI2_CS_FUNCTIONS if model_kind.version == "2.0" else FMI3_CS_FUNCTIONS
    expected = {f"_{n}" for n in functions}
    nm = llvm_tool("llvm-nm")
    for folder, dylib, archs in _dylibs(model_kind, model_exported_unzipped):
        for arch in archs:
            info = macho_info(dylib, arch)
            assert info.exported - LINKER_HEADER_SYMBOLS == expected, (
                folder, arch, sorted((info.exported - LINKER_HEADER_SYMBOLS) ^ expected))
            out = run([nm, "-g", "--defined-only", f"--arch={arch}", str(dylib)]).stdout
            symbols = {line.split()[-1]: line.split()[-2] for line in out.splitlines()
                       if len(line.split()) >= 3}
            assert set(symbols) == info.exported, (folder, arch)
            assert {symbols[n] for n in expected} == {"T"}, "the FMI functions are code"
            assert {symbols[n] for n in set(symbols) - expected} <= {"D", "S", "s", "d"}, (
                "only the header symbols, which are data, besides the FMI functions")
