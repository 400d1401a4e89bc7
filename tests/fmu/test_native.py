"""Native tests of fmu_src/: build it, run the C++ model tests and the dlopen harnesses of the FMI
2.0 and the FMI 3.0 binary (ctest), then both harnesses again under AddressSanitizer + UBSan,
and check the exported symbols of the .so files.

The builds go to a pytest temporary directory with ``-j2``; Eigen comes from the cmeel-eigen
prefix of this interpreter when it is installed (else CMake's own search, e.g. Debian's
libeigen3-dev), the FMI headers from this interpreter's fmpy.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmi_harness import FMI2_CS_FUNCTIONS

pytestmark = pytest.mark.slow

SOURCE = Path(__file__).resolve().parents[2] / "fmu_src"


def _run(cmd: list[str], cwd: Path | None = None, env: dict[str, str] | None = None,
         timeout: float = 300) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, (
        f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stdout[-6000:]}\n{proc.stderr[-6000:]}"
    )
    return proc


def _cmake() -> str:
    cmake = shutil.which("cmake")
    if cmake is None:
        pytest.fail("cmake not found on PATH (pip install cmake, or apt-get install cmake)")
    return cmake


def _configure(build: Path, *options: str) -> None:
    args = [_cmake(), "-S", str(SOURCE), "-B", str(build), f"-DPython3_EXECUTABLE={sys.executable}"]
    cmeel = subprocess.run([sys.executable, "-m", "cmeel", "cmake"], capture_output=True, text=True)
    if cmeel.returncode == 0 and cmeel.stdout.strip():
        args.append(f"-DCMAKE_PREFIX_PATH={cmeel.stdout.strip()}")
    _run(args + list(options))


@pytest.fixture(scope="module")
def test_build(tmp_path_factory: pytest.TempPathFactory) -> Path:
    build = tmp_path_factory.mktemp("fmu_build")
    _configure(build, "-DAUV_WERROR=ON", "-DAUV_BUILD_TESTS=ON")
    _run([_cmake(), "--build", str(build), "-j2"])
    return build


def test_ctest_model_core_and_harness(test_build: Path) -> None:
    ctest = Path(_cmake()).with_name("ctest")  # the ctest of the same CMake
    proc = _run([str(ctest) if ctest.is_file() else "ctest", "--output-on-failure"], cwd=test_build)
    assert "100% tests passed" in proc.stdout
    for name in ("model_core", "fmi2_harness", "fmi3_harness", "model_descriptions_current",
                 "variables_md_current"):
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


def test_fmu_archive_layout(test_build: Path) -> None:
    with zipfile.ZipFile(test_build / "AUV6DOF.fmu") as z:
        names = set(z.namelist())
        assert {"modelDescription.xml", "binaries/linux64/AUV6DOF.so"} <= names
        assert z.read("modelDescription.xml") == (test_build / "modelDescription.xml").read_bytes()


def test_fmi3_so_exports_only_fmi3_functions(test_build: Path) -> None:
    so = test_build / "fmi3" / "AUV6DOF.so"
    out = _run(["nm", "-D", "--defined-only", str(so)]).stdout
    symbols = {line.split()[2].split("@")[0]: line.split()[1] for line in out.splitlines()
               if len(line.split()) >= 3}
    assert len(symbols) == 75 and all(s.startswith("fmi3") for s in symbols), sorted(symbols)
    assert set(symbols.values()) == {"T"}
    needed = _run(["readelf", "-d", str(so)]).stdout
    assert "libstdc++" not in needed and "libgcc_s" not in needed


def test_fmi3_fmu_archive_layout(test_build: Path) -> None:
    with zipfile.ZipFile(test_build / "AUV6DOF-fmi3.fmu") as z:
        assert {"modelDescription.xml", "binaries/x86_64-linux/AUV6DOF.so"} <= set(z.namelist())
        xml = (test_build / "modelDescription-fmi3.xml").read_bytes()
        assert z.read("modelDescription.xml") == xml


def test_fmi3_build_description_builds_a_working_binary(test_build: Path, tmp_path: Path) -> None:
    """The generated buildDescription.xml is valid (fmpy checks the schema) and complete: its
    source files and definitions alone, compiled as an importer would, give a binary that passes
    the FMI 3.0 harness."""
    import fmpy
    from fmpy.model_description import read_build_description

    unzipped = tmp_path / "fmu"
    (unzipped / "sources").mkdir(parents=True)
    shutil.copy(test_build / "buildDescription-fmi3.xml",
                unzipped / "sources" / "buildDescription.xml")
    (config,) = read_build_description(str(unzipped))
    assert config.modelIdentifier == "AUV6DOF"
    (files,) = config.sourceFileSets
    assert files.language == "C++17"
    includes = [f"-I{Path(fmpy.__file__).parent / 'c-code'}"]
    cmeel = subprocess.run([sys.executable, "-m", "cmeel", "cmake"], capture_output=True, text=True)
    if cmeel.returncode == 0 and cmeel.stdout.strip():
        includes.append(f"-I{Path(cmeel.stdout.strip()) / 'include' / 'eigen3'}")
    includes.append("-I/usr/include/eigen3")  # Debian's libeigen3-dev, if that is CMake's Eigen
    defines = [f"-D{d.name}={d.value}" for d in files.preprocessorDefinitions]
    so = tmp_path / "AUV6DOF.so"
    _run(["c++", "-std=c++17", "-O1", "-shared", "-fPIC", "-fvisibility=hidden", *includes,
          *defines, *[str(SOURCE / f) for f in files.sourceFiles], "-o", str(so)])
    xml = test_build / "modelDescription-fmi3.xml"
    proc = _run([str(test_build / "fmi3_harness"), str(so), str(xml)])
    assert "0 failures" in proc.stdout


@pytest.fixture(scope="module")
def sanitized_build(tmp_path_factory: pytest.TempPathFactory) -> Path:
    build = tmp_path_factory.mktemp("fmu_build_sanitize")
    _configure(build, "-DAUV_WERROR=ON", "-DAUV_BUILD_TESTS=ON", "-DAUV_SANITIZE=ON")
    _run([_cmake(), "--build", str(build), "-j2", "--target", "fmi2_harness", "fmi3_harness"])
    return build


@pytest.mark.parametrize(("harness", "so", "xml"), [
    ("fmi2_harness", "AUV6DOF.so", "modelDescription.xml"),
    ("fmi3_harness", "fmi3/AUV6DOF.so", "modelDescription-fmi3.xml"),
])
def test_harness_under_asan_and_ubsan(sanitized_build: Path, harness: str, so: str,
                                      xml: str) -> None:
    build = sanitized_build
    undefined = _run(["nm", "-D", "--undefined-only", str(build / so)]).stdout
    assert "__asan_" in undefined and "__ubsan_" in undefined, "the .so is not instrumented"
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = "detect_leaks=1:abort_on_error=0:exitcode=99"
    env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1:exitcode=98"
    proc = subprocess.run(
        [str(build / harness), str(build / so), str(build / xml)],
        capture_output=True, text=True, env=env, timeout=300,
    )
    report = proc.stdout + proc.stderr
    assert "AddressSanitizer" not in report and "LeakSanitizer" not in report, report[-6000:]
    assert "runtime error:" not in report, report[-6000:]
    assert proc.returncode == 0, report[-6000:]
    assert "0 failures" in proc.stdout
