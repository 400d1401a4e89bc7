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
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmi3_harness import FMI3_CS_FUNCTIONS
from fmi_harness import FMI2_CS_FUNCTIONS, OUTPUTS, run_open_loop
from native_build import (
    WINDOWS_SYSTEM_DLLS,
    FmuKind,
    read_outputs,
    schedule_60s,
    tool,
    wine_env,
    write_schedule,
)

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


def wine(exe: Path, *args: str, prefix: Path) -> subprocess.CompletedProcess[str]:
    # the first call creates the prefix (a few seconds); the timeout leaves room for that
    return subprocess.run([tool("wine", "apt-get install wine64"), str(exe), *args],
                          capture_output=True, text=True, env=wine_env(prefix), timeout=600)


def test_dll_imports_only_windows_system_dlls(dll: Path) -> None:
    objdump = tool("x86_64-w64-mingw32-objdump", MINGW_HINT)
    dump = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True,
                          check=True).stdout
    imports = re.findall(r"DLL Name: (\S+)", dump)
    print("imports:", imports)
    assert imports, "no import table found"
    foreign = [name for name in imports if not name.lower().startswith(WINDOWS_SYSTEM_DLLS)]
    assert foreign == [], f"imports beyond Windows system DLLs: {foreign}"
    assert not any(re.match(r"(libstdc\+\+|libgcc|libwinpthread)", n, re.I) for n in imports)


def test_dll_exports_exactly_the_fmi_functions(kind: FmuKind, dll: Path) -> None:
    objdump = tool("x86_64-w64-mingw32-objdump", MINGW_HINT)
    dump = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True,
                          check=True).stdout
    table = dump.split("[Ordinal/Name Pointer] Table", 1)
    assert len(table) == 2, "no export name table found"
    names = re.findall(r"^\s*\[\s*\d+\]\s+(\S+)\s*$", table[1].split("\n\n", 1)[0], re.M)
    expected = FMI2_CS_FUNCTIONS if kind.version == "2.0" else FMI3_CS_FUNCTIONS
    assert len(names) == len(set(names)) == len(expected), names
    assert set(names) == expected, sorted(set(names) ^ expected)


def test_harness_under_wine_passes_every_check(kind: FmuKind, harness_exe: Path, dll: Path,
                                               kind_fmu_dir: Path, wine_prefix: Path) -> None:
    proc = wine(harness_exe, str(dll), str(kind_fmu_dir / "modelDescription.xml"),
                prefix=wine_prefix)
    print(proc.stdout[-3000:])
    assert proc.returncode == 0, proc.stdout[-6000:] + proc.stderr[-3000:]
    assert re.search(r"^\d+ checks, 0 failures$", proc.stdout, re.M), proc.stdout[-3000:]
    assert "FAIL" not in proc.stdout
    for name in kind.harness_tests:
        assert f"ok   {name}" in proc.stdout, name


def test_dll_under_wine_agrees_with_linux_under_fmpy(kind: FmuKind, harness_exe: Path, dll: Path,
                                                     kind_fmu_dir: Path, make_kind_slave,
                                                     wine_prefix: Path, tmp_path: Path) -> None:
    steps = schedule_60s()
    write_schedule(tmp_path / "in.txt", steps)
    proc = wine(harness_exe, str(dll), str(kind_fmu_dir / "modelDescription.xml"), "--schedule",
                str(tmp_path / "in.txt"), str(tmp_path / "out.txt"), prefix=wine_prefix)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    y_win = read_outputs(tmp_path / "out.txt")

    slave = make_kind_slave("linux")
    slave.initialize()
    run = run_open_loop(slave, steps)
    y_lin = np.hstack([run["eta"][1:], run["nu"][1:], run["nu_dot"]])
    assert y_win.shape == (len(steps) + 1, 18)
    y_win = y_win[1:]  # after every step (t0 has no nu_dot from run_open_loop)

    scale = np.maximum(np.abs(y_lin).max(axis=0), 1e-300)
    rel = np.abs(y_win - y_lin).max(axis=0) / scale
    same_rows = int(np.all(y_win == y_lin, axis=1).sum())
    print(f"FMI {kind.version}: wine/{kind.windows} vs fmpy/{kind.linux} over {len(steps)} steps: "
          f"{same_rows} rows bit-identical, "
          f"max relative difference {rel.max():.3g} "
          f"({OUTPUTS[int(rel.argmax())]})")
    assert np.isfinite(y_win).all()
    assert rel.max() <= 1e-14, dict(zip(OUTPUTS, rel, strict=True))
    assert same_rows >= 0.5 * len(steps), f"only {same_rows} of {len(steps)} rows bit-identical"
    assert abs(y_lin[-1, 0]) > 10.0, "the run should have moved the vehicle"
