"""The Windows binaries of the all-platform archives: 64-bit as installed, 32-bit under wine.

Every model's archives (plant, controller, mission) for what needs nothing of the plant: the
64-bit DLLs equal to the installed ones, the 32-bit DLLs' format, imports and exports. The
controller's and the mission's 32-bit DLLs run under wine in ``test_platform_models.py``.

- ``win64`` / ``x86_64-windows``: the same MinGW-w64 build as the FMU ``pip install .`` makes, so
  the DLL must be the installed one byte for byte (the DLLs carry no link time); everything
  ``test_fmu_win64.py`` checks of that one (imports, exports, the harness and a 60 s run under
  wine) then holds for it.
- ``win32`` / ``x86-windows`` (MinGW-w64 i686): statically, a PE32 i386 DLL (``pei-i386``) that
  imports only Windows system DLLs and exports exactly the FMI functions with undecorated names
  (cdecl: no ``_name`` or ``name@N`` forms, which 32-bit importers would not find). Dynamically,
  under 32-bit wine (Debian's ``wine32``, run through wine's WoW64 in a 64-bit prefix): the C++
  harness of the version, cross-compiled by MinGW-w64 i686, passes every check, and its 60 s
  ``--schedule`` run agrees with x86_64-linux. The DLL keeps its doubles in SSE2 registers (as
  x86-64 does) and so rounds the same operations; msvcrt's 32-bit libm differs from glibc's in
  the last bit of some sin/cos/atan2, as the 64-bit one does (``test_fmu_win64.py``), hence the
  same bound: 1e-14 of each output's range, most rows bit-identical.
"""

from __future__ import annotations

import zipfile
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
from platform_tools import MINGW_I686_HINT, cross_compile, pe_exports, pe_format, pe_imports

pytestmark = pytest.mark.slow

WIN32 = {"2.0": "win32", "3.0": "x86-windows"}
WIN64 = {"2.0": "win64", "3.0": "x86_64-windows"}


@pytest.fixture(scope="session")
def win32_dll(kind: FmuKind, exported_unzipped: Path) -> Path:
    return exported_unzipped / "binaries" / WIN32[kind.version] / "AUV6DOF.dll"


@pytest.fixture(scope="session")
def model_win32_dll(model_kind: FmuKind, model_exported_unzipped: Path) -> Path:
    folder = WIN32[model_kind.version]
    return model_exported_unzipped / "binaries" / folder / model_kind.binary_name(folder)


@pytest.fixture(scope="session")
def win32_harness(kind: FmuKind, tmp_path_factory: pytest.TempPathFactory) -> Path:
    source = "harness.cpp" if kind.version == "2.0" else "harness_fmi3.cpp"
    folder = tmp_path_factory.mktemp(f"win32_harness_{kind.version[0]}")
    return cross_compile("i686-w64-mingw32-g++-posix", MINGW_I686_HINT, source,
                         folder / f"{kind.harness}.exe", "-msse2", "-mfpmath=sse", "-static")


def _objdump32() -> str:
    return tool("i686-w64-mingw32-objdump", MINGW_I686_HINT)


def test_win64_dll_is_the_installed_one(model_kind: FmuKind, model_exported_fmu: Path,
                                        model_installed_fmu: Path) -> None:
    folder = WIN64[model_kind.version]
    name = f"binaries/{folder}/{model_kind.binary_name(folder)}"
    with zipfile.ZipFile(model_exported_fmu) as a, zipfile.ZipFile(model_installed_fmu) as b:
        assert a.read(name) == b.read(name)


def test_win32_dll_is_pe32_i386_importing_only_system_dlls(model_win32_dll: Path) -> None:
    assert pe_format(_objdump32(), model_win32_dll) == "pei-i386"
    imports = pe_imports(_objdump32(), model_win32_dll)
    print("imports:", imports)
    assert imports
    assert [n for n in imports if not n.lower().startswith(WINDOWS_SYSTEM_DLLS)] == []


def test_win32_dll_exports_exactly_the_fmi_functions_undecorated(model_kind: FmuKind,
                                                                 model_win32_dll: Path) -> None:
    names = pe_exports(_objdump32(), model_win32_dll)
    expected = FMI2_CS_FUNCTIONS if model_kind.version == "2.0" else FMI3_CS_FUNCTIONS
    assert len(names) == len(set(names)) == len(expected), names
    assert set(names) == expected, sorted(set(names) ^ expected)
    assert not any(n.startswith("_") or "@" in n for n in names)


def test_win32_harness_under_wine_passes_every_check(kind: FmuKind, win32_harness: Path,
                                                     win32_dll: Path, exported_unzipped: Path,
                                                     wine_prefix: Path) -> None:
    proc = wine(win32_harness, str(win32_dll), str(exported_unzipped / "modelDescription.xml"),
                prefix=wine_prefix)
    if proc.returncode != 0 and "wine32" not in proc.stderr:
        print("32-bit wine: dpkg --add-architecture i386 && apt-get install wine32:i386")
    assert_harness_passed(proc, kind)


def test_win32_dll_under_wine_agrees_with_linux(kind: FmuKind, win32_harness: Path, win32_dll: Path,
                                                exported_unzipped: Path, make_kind_slave,
                                                wine_prefix: Path, tmp_path: Path) -> None:
    assert_wine_run_agrees_with_linux(kind, win32_harness, win32_dll, exported_unzipped,
                                      make_kind_slave("linux"), wine_prefix, tmp_path)
