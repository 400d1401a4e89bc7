"""The Windows DLL of each FMU: what it links and exports, and that it runs.

Every test runs once per archive (fixture ``kind``): ``binaries/win64/AUV6DOF.dll`` of the FMI 2.0
FMU and ``binaries/x86_64-windows/AUV6DOF.dll`` of the FMI 3.0 one. Each DLL is cross-compiled with
MinGW-w64 and linked statically, so it may import only Windows system DLLs (no
libstdc++/libgcc/libwinpthread beside it) and must export exactly the functions of its version
(the 34 FMI 2.0 CS functions, the 75 of fmi3Functions.h; ``x86_64-w64-mingw32-objdump -p``). It
runs under wine: the C++ harness of its version (``fmu_src/tests/harness.cpp``,
``harness_fmi3.cpp``), cross-compiled by the same build (``LoadLibrary`` instead of ``dlopen``),
drives the whole API with every bad call, and in ``--schedule`` mode a 60 s run whose outputs are
compared with the Linux binary driven by fmpy on the same inputs.

How close and why: the DLL's arithmetic is the same IEEE-754 double code (x86-64 SSE2, no FMA,
no -ffast-math on either side), but its libm is MinGW-w64's and msvcrt's, not glibc's. sin/cos of
the current direction and atan2/asin behind the reported angles can differ in the last bit, so a
few percent of the rows differ by an ulp or two (measured: 322 of 6000 rows, at most 2.2e-16
relative to each output's range); the vehicle is damped, so the difference does not grow. The test
bounds it at 1e-14 relative (about 45 ulp) and requires most rows to be bit-identical, so a
code-generation or ABI difference (which would show at 1e-8 or worse, or in every row) fails.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from fmi3_harness import FMI3_CS_FUNCTIONS
from fmi_harness import FMI2_CS_FUNCTIONS
from native_build import (
    WINDOWS_SYSTEM_DLLS,
    FmuKind,
    assert_harness_passed,
    assert_wine_run_agrees_with_linux,
    tool,
    wine,
)
from platform_tools import pe_exports, pe_imports

pytestmark = pytest.mark.slow

MINGW_HINT = "apt-get install g++-mingw-w64-x86-64-posix (binutils-mingw-w64-x86-64)"


@pytest.fixture(scope="session")
def dll(kind: FmuKind, kind_fmu_dir: Path) -> Path:
    path = kind_fmu_dir / "binaries" / kind.windows / "AUV6DOF.dll"
    assert path.is_file(), (
        f"the FMU has no binaries/{kind.windows}/AUV6DOF.dll (platforms: "
        f"{sorted(p.name for p in (kind_fmu_dir / 'binaries').iterdir())}); {MINGW_HINT} "
        "and rebuild")
    return path


@pytest.fixture(scope="session")
def harness_exe(kind: FmuKind, test_build: Path) -> Path:
    exe = test_build / "platforms" / "x86_64-windows" / f"{kind.harness}.exe"
    assert exe.is_file(), f"the build made no {exe} ({MINGW_HINT})"
    return exe


def test_dll_imports_only_windows_system_dlls(dll: Path) -> None:
    imports = pe_imports(tool("x86_64-w64-mingw32-objdump", MINGW_HINT), dll)
    print("imports:", imports)
    assert imports, "no import table found"
    foreign = [name for name in imports if not name.lower().startswith(WINDOWS_SYSTEM_DLLS)]
    assert foreign == [], f"imports beyond Windows system DLLs: {foreign}"
    assert not any(re.match(r"(libstdc\+\+|libgcc|libwinpthread)", n, re.I) for n in imports)


def test_dll_exports_exactly_the_fmi_functions(kind: FmuKind, dll: Path) -> None:
    names = pe_exports(tool("x86_64-w64-mingw32-objdump", MINGW_HINT), dll)
    expected = FMI2_CS_FUNCTIONS if kind.version == "2.0" else FMI3_CS_FUNCTIONS
    assert len(names) == len(set(names)) == len(expected), names
    assert set(names) == expected, sorted(set(names) ^ expected)


def test_harness_under_wine_passes_every_check(kind: FmuKind, harness_exe: Path, dll: Path,
                                               kind_fmu_dir: Path, wine_prefix: Path) -> None:
    assert_harness_passed(wine(harness_exe, str(dll), str(kind_fmu_dir / "modelDescription.xml"),
                               prefix=wine_prefix), kind)


def test_dll_under_wine_agrees_with_linux_under_fmpy(kind: FmuKind, harness_exe: Path, dll: Path,
                                                     kind_fmu_dir: Path, make_kind_slave,
                                                     wine_prefix: Path, tmp_path: Path) -> None:
    assert_wine_run_agrees_with_linux(kind, harness_exe, dll, kind_fmu_dir,
                                      make_kind_slave("linux"), wine_prefix, tmp_path)
