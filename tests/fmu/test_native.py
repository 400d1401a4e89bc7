"""Native tests of fmu_src/: build it, run the C++ model tests and the harness (ctest: on the .so,
and with MinGW-w64 on the .dll under wine), then again under AddressSanitizer + UBSan, and check
the exported symbols of the .so.

The builds go to pytest temporary directories with ``-j2`` (``native_build.py``; the ``test_build``
fixture is shared with the win64 and archive tests).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
from fmi_harness import FMI2_CS_FUNCTIONS
from native_build import build, cmake, configure
from native_build import run as _run

pytestmark = pytest.mark.slow


def test_ctest_model_core_and_harness(test_build: Path) -> None:
    ctest = Path(cmake()).with_name("ctest")  # the ctest of the same CMake
    proc = _run([str(ctest) if ctest.is_file() else "ctest", "--output-on-failure"], cwd=test_build)
    assert "100% tests passed" in proc.stdout
    for name in ("model_core", "fmi2_harness", "variables_md_current", "fmi2_harness_win64"):
        assert name in proc.stdout


def test_so_exports_exactly_the_34_fmi2_functions(test_build: Path) -> None:
    so = test_build / "AUV6DOF.so"
    out = _run(["nm", "-D", "--defined-only", str(so)]).stdout
    symbols = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 3:
            symbols[parts[2].split("@")[0]] = parts[1]
    assert set(symbols) == FMI2_CS_FUNCTIONS, sorted(set(symbols) ^ FMI2_CS_FUNCTIONS)
    assert set(symbols.values()) == {"T"}, "only code symbols may be exported"
    # no dynamic dependency on libstdc++ / libgcc_s (linked statically)
    needed = _run(["readelf", "-d", str(so)]).stdout
    assert "libstdc++" not in needed and "libgcc_s" not in needed


def test_harness_under_asan_and_ubsan(tmp_path_factory: pytest.TempPathFactory) -> None:
    folder = tmp_path_factory.mktemp("fmu_build_sanitize")
    configure(folder, "-DAUV_WERROR=ON", "-DAUV_BUILD_TESTS=ON", "-DAUV_SANITIZE=ON")
    build(folder, "fmi2_harness")
    so = folder / "AUV6DOF.so"
    undefined = _run(["nm", "-D", "--undefined-only", str(so)]).stdout
    assert "__asan_" in undefined and "__ubsan_" in undefined, "the .so is not instrumented"
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = "detect_leaks=1:abort_on_error=0:exitcode=99"
    env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1:exitcode=98"
    proc = subprocess.run(
        [str(folder / "fmi2_harness"), str(so), str(folder / "modelDescription.xml")],
        capture_output=True, text=True, env=env, timeout=300,
    )
    report = proc.stdout + proc.stderr
    assert "AddressSanitizer" not in report and "LeakSanitizer" not in report, report[-6000:]
    assert "runtime error:" not in report, report[-6000:]
    assert proc.returncode == 0, report[-6000:]
    assert "0 failures" in proc.stdout
