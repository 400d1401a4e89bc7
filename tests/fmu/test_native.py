"""Native tests of fmu_src/: build it, run the C++ model tests and the harnesses of the FMI 2.0
and the FMI 3.0 binary (ctest: on the .so files, and with MinGW-w64 on the .dll files under wine),
then both harnesses again under AddressSanitizer + UBSan, and check the exported symbols of the .so
files. The Python probes of calls after a free (``bad_call_probe.py``) and the seeded fuzz with its
free / stale-handle sequences (``fuzz_probe.py``) also run on the sanitized binaries, in a Python
whose allocator is ASan's (the compiler's ASan and UBSan runtimes preloaded), so a read of freed
memory is a failure even where it would go unnoticed.

The builds go to pytest temporary directories with ``-j2`` (``native_build.py``; the ``test_build``
fixture is shared with the win64 and archive tests).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmi3_harness import FMI3_CS_FUNCTIONS
from fmi_harness import FMI2_CS_FUNCTIONS
from native_build import build, cmake, configure
from native_build import run as _run

pytestmark = pytest.mark.slow


def test_ctest_model_core_and_harness(test_build: Path) -> None:
    ctest = Path(cmake()).with_name("ctest")  # the ctest of the same CMake
    proc = _run([str(ctest) if ctest.is_file() else "ctest", "--output-on-failure"], cwd=test_build)
    assert "100% tests passed" in proc.stdout
    for name in ("model_core", "fmicore_format", "fmi2_harness", "fmi3_harness",
                 "fmi2_harness_win64", "fmi3_harness_win64", "controller_core", "mission_core",
                 *(f"{check}_{model}{version}"
                   for check, version in (("model_descriptions_current", ""),
                                          ("variables_md_current", ""),
                                          ("handles", "_fmi2"), ("handles", "_fmi3"))
                   for model in ("AUV6DOF", "AUVController", "AUVMission"))):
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


def test_fmi3_so_exports_only_fmi3_functions(test_build: Path) -> None:
    so = test_build / "fmi3" / "AUV6DOF.so"
    out = _run(["nm", "-D", "--defined-only", str(so)]).stdout
    symbols = {line.split()[2].split("@")[0]: line.split()[1] for line in out.splitlines()
               if len(line.split()) >= 3}
    assert set(symbols) == FMI3_CS_FUNCTIONS, sorted(set(symbols) ^ FMI3_CS_FUNCTIONS)
    assert set(symbols.values()) == {"T"}
    needed = _run(["readelf", "-d", str(so)]).stdout
    assert "libstdc++" not in needed and "libgcc_s" not in needed


#: the archive targets whose libraries and modelDescription.xml the sanitized probes load
MODEL_TARGETS = ("fmu_auvcontroller", "fmu3_auvcontroller", "fmu_auvmission", "fmu3_auvmission")


@pytest.fixture(scope="module")
def sanitized_build(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("fmu_build_sanitize")
    configure(folder, "-DAUV_WERROR=ON", "-DAUV_BUILD_TESTS=ON", "-DAUV_SANITIZE=ON")
    build(folder, "fmi2_harness", "fmi3_harness", "handles_harness", "test_controller",
          "test_mission", *MODEL_TARGETS)
    return folder


@pytest.mark.parametrize(("harness", "so", "xml"), [
    ("fmi2_harness", "AUV6DOF.so", "modelDescription.xml"),
    ("fmi3_harness", "fmi3/AUV6DOF.so", "modelDescription-fmi3.xml"),
])
def test_harness_under_asan_and_ubsan(sanitized_build: Path, harness: str, so: str,
                                      xml: str) -> None:
    folder = sanitized_build
    undefined = _run(["nm", "-D", "--undefined-only", str(folder / so)]).stdout
    assert "__asan_" in undefined and "__ubsan_" in undefined, "the .so is not instrumented"
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = "detect_leaks=1:abort_on_error=0:exitcode=99"
    env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1:exitcode=98"
    proc = subprocess.run(
        [str(folder / harness), str(folder / so), str(folder / xml)],
        capture_output=True, text=True, env=env, timeout=300,
    )
    report = proc.stdout + proc.stderr
    assert "AddressSanitizer" not in report and "LeakSanitizer" not in report, report[-6000:]
    assert "runtime error:" not in report, report[-6000:]
    assert proc.returncode == 0, report[-6000:]
    assert "0 failures" in proc.stdout


@pytest.mark.parametrize("model", ["AUVController", "AUVMission"])
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_handles_harness_under_asan_and_ubsan(sanitized_build: Path, model: str,
                                              version: str) -> None:
    fmi3 = "" if version == "2.0" else "-fmi3"
    so = sanitized_build / model / ("fmi3" if fmi3 else "") / f"{model}.so"
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = "detect_leaks=1:abort_on_error=0:exitcode=99"
    env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1:exitcode=98"
    proc = subprocess.run([str(sanitized_build / "handles_harness"), str(so),
                           str(sanitized_build / f"modelDescription-{model}{fmi3}.xml")],
                          capture_output=True, text=True, env=env, timeout=300)
    report = proc.stdout + proc.stderr
    assert "AddressSanitizer" not in report and "LeakSanitizer" not in report, report[-6000:]
    assert "runtime error:" not in report, report[-6000:]
    assert proc.returncode == 0 and "0 failures" in proc.stdout, report[-6000:]
    assert "ok   threads" in proc.stdout and "ok   freed_and_foreign_handles" in proc.stdout


@pytest.mark.parametrize("test", ["test_controller", "test_mission"])
def test_controller_and_mission_cores_under_asan_and_ubsan(sanitized_build: Path,
                                                           test: str) -> None:
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = "detect_leaks=1:abort_on_error=0:exitcode=99"
    env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1:exitcode=98"
    proc = subprocess.run([str(sanitized_build / test)], capture_output=True, text=True, env=env,
                          timeout=300)
    report = proc.stdout + proc.stderr
    assert "AddressSanitizer" not in report and "LeakSanitizer" not in report, report[-6000:]
    assert "runtime error:" not in report, report[-6000:]
    assert proc.returncode == 0 and "all checks passed" in proc.stdout, report[-6000:]


HERE = Path(__file__).resolve().parent


#: per model: its build-folder XML suffix and library folder (cmake/fmu_model.cmake)
SANITIZED_MODELS = {"AUV6DOF": ("", ""), "AUVController": ("-AUVController", "AUVController/"),
                    "AUVMission": ("-AUVMission", "AUVMission/")}


@pytest.fixture(scope="module")
def sanitized_fmu_dirs(sanitized_build: Path, tmp_path_factory: pytest.TempPathFactory
                       ) -> dict[tuple[str, str], Path]:
    """The sanitized binaries as unzipped FMUs (XML and binaries/<platform>/), per model and
    version."""
    out = {}
    for model, (suffix, folder_of) in SANITIZED_MODELS.items():
        for version, fmi3, platform in (("2.0", "", "linux64"), ("3.0", "-fmi3", "x86_64-linux")):
            so = sanitized_build / f"{folder_of}{'fmi3/' if fmi3 else ''}{model}.so"
            folder = tmp_path_factory.mktemp(f"asan_{model}{version[0]}")
            (folder / "binaries" / platform).mkdir(parents=True)
            shutil.copyfile(sanitized_build / f"modelDescription{suffix}{fmi3}.xml",
                            folder / "modelDescription.xml")
            shutil.copyfile(so, folder / "binaries" / platform / f"{model}.so")
            out[model, version] = folder
    return out


@pytest.fixture(scope="module")
def asan_python_env(sanitized_build: Path) -> dict[str, str]:
    """Environment of a Python that runs the sanitized library: the runtimes of the compiler
    that built it preloaded, leak checks off (Python itself keeps memory until exit)."""
    cache = (sanitized_build / "CMakeCache.txt").read_text()
    cxx = next(line.split("=", 1)[1] for line in cache.splitlines()
               if line.startswith("CMAKE_CXX_COMPILER:"))
    runtimes = []
    for name in ("libasan.so", "libubsan.so"):
        path = _run([cxx, f"-print-file-name={name}"]).stdout.strip()
        if not Path(path).is_absolute() or not Path(path).exists():
            pytest.fail(f"{cxx} does not know its {name} ({path!r}): "
                        "the ASan probes need the runtimes of GCC")
        runtimes.append(path)
    env = dict(os.environ)
    env["LD_PRELOAD"] = ":".join(runtimes)
    env["ASAN_OPTIONS"] = "detect_leaks=0:abort_on_error=0:exitcode=99"
    env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1:exitcode=98"
    return env


def _asan_probe(env: dict[str, str], *args: str, timeout: float = 600) -> dict:
    proc = subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env,
                          timeout=timeout, cwd=str(HERE))
    report = proc.stdout[-3000:] + proc.stderr[-6000:]
    assert "AddressSanitizer" not in proc.stderr and "runtime error:" not in proc.stderr, report
    assert proc.returncode == 0, report
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("model", list(SANITIZED_MODELS))
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_calls_after_free_under_asan(sanitized_fmu_dirs: dict[tuple[str, str], Path],
                                     asan_python_env: dict[str, str], version: str,
                                     model: str) -> None:
    folder = str(sanitized_fmu_dirs[model, version])
    probe = str(HERE / "bad_call_probe.py")
    freed = _asan_probe(asan_python_env, probe, folder, "use_after_free")
    assert set(freed["statuses"].values()) == {3} and freed["log_after_free"] == [], freed
    foreign = _asan_probe(asan_python_env, probe, folder, "foreign_handles")
    assert set(foreign["statuses"].values()) == {3} and foreign["log_after_free"] == [], foreign
    assert foreign["live_unchanged"] and foreign["live_steps"], foreign
    stale = _asan_probe(asan_python_env, probe, folder, "stale_handle_with_new_instance")
    assert set(stale["statuses"].values()) == {3} and stale["same_handle"] is False, stale
    assert stale["new_instance_ok"] and stale["new_instance_equal"], stale


@pytest.mark.parametrize("model", list(SANITIZED_MODELS))
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_fuzz_with_frees_under_asan(sanitized_fmu_dirs: dict[tuple[str, str], Path],
                                    asan_python_env: dict[str, str], version: str,
                                    model: str) -> None:
    seed = (40260 if version == "2.0" else 50260) + 1000 * list(SANITIZED_MODELS).index(model)
    result = _asan_probe(asan_python_env, str(HERE / "fuzz_probe.py"),
                         str(sanitized_fmu_dirs[model, version]), version, str(seed), "12", "60")
    assert result["n_failures"] == 0, result["failures"]
    outcomes = result["outcomes"]
    assert outcomes.get("free:OK", 0) > 0 and outcomes.get("stale:Error", 0) > 0, outcomes
