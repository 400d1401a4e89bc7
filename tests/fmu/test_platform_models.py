"""The controller's and the mission's binaries of the all-platform archives, run where they run.

What needs nothing of the plant is checked on every model's archives by the other platform tests
(fixture ``model_kind``): the platforms each archive holds, its files equal to the installed
archive's, its platforms.html, FMPy's validator and ``fmutool -check``, glibc 2.17 and NEEDED
(``test_platform_linux.py``), the DLLs' format, imports and exports (``test_platform_windows.py``)
and the Mach-O checks (``test_platform_darwin.py``). Here the two models' binaries run, both FMI
versions unless said otherwise:

- **x86_64-linux** (zig, glibc 2.17): FMPy runs each model's schedule
  (``model_harness.schedule_of``: the controller 1500 steps of random inputs while its rule base
  grows to at most 300 rules, the mission its whole path in 3200 steps) on the exported binary and
  on the installed (host-built) one: the outputs are equal bit for bit (the same source, no
  floating-point contraction, the same libm at run time). The handle harness
  (``fmu_src/tests/handles_harness.cpp``, from the session's ``test_build``) passes on it.
- **aarch64-linux** (FMI 3.0 only, FMI 2.0 has no folder for it): the handle harness,
  cross-compiled by Debian's aarch64 g++, runs under ``qemu-aarch64`` with Debian's arm64 glibc:
  instances initialized with their start values and stepped, freed, stale and foreign handles
  refused without a log line, four threads making, stepping and freeing instances; and the
  models' seeded fuzz (``tests/models/test_model_handles_and_fuzz.py``'s seed and size, hostile
  Integers and Strings included) through the ``fmi_wire`` driver: no failed check, every call's
  outcome the x86_64-linux binary's.
- **x86-windows / win32** (MinGW-w64 i686) under 32-bit wine: the handle harness, cross-compiled by
  MinGW-w64 i686; and ``model_runner.cpp`` (FMI 2.0) runs each schedule on the ``win32`` DLL:
  within 1e-12 of each output's range of the x86_64-linux run (msvcrt's 32-bit libm may differ from
  glibc's in the last bit of exp, sin, cos, atan2; the DLL computes in SSE2 like x86-64).
- **x86_64-windows / win64** is the installed DLL byte for byte (``test_platform_windows.py``),
  which ``tests/models/test_model_fmus_win64.py`` runs under wine.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from native_build import FMU_KINDS, MODELS, FmuKind, tool, wine, wine_env
from platform_tools import (
    MINGW_I686_HINT,
    cross_compile,
    qemu_aarch64,
    run_driver,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "models"))
from model_harness import (  # noqa: E402
    assert_agree,
    run_runner,
    run_schedule,
    schedule_of,
)
from test_model_handles_and_fuzz import N_CALLS, N_CASES  # noqa: E402
from test_model_handles_and_fuzz import SEED as FUZZ_SEED  # noqa: E402

pytestmark = pytest.mark.slow

NEW_MODELS = [m for m in MODELS if m != "AUV6DOF"]  # AUVController, AUVMission
PROBE = Path(__file__).with_name("fuzz_probe.py")
I686 = "i686-w64-mingw32-g++-posix"


def _kind(model: str, version: str) -> FmuKind:
    return FMU_KINDS[version].for_model(model)


def _library(folder: Path, kind: FmuKind, platform: str) -> Path:
    return folder / "binaries" / platform / kind.binary_name(platform)


def _assert_handles_passed(proc, what: str) -> None:
    print(what, proc.stdout[-600:])
    assert proc.returncode == 0, f"{what}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    assert re.search(r"^\d+ checks, 0 failures$", proc.stdout, re.M), proc.stdout[-3000:]
    assert "FAIL" not in proc.stdout


@pytest.fixture(scope="module")
def exported(exported_dir: Path, unzip_once: Callable[[Path], Path]) -> Callable[..., Path]:
    """exported(model, version): that model's all-platform archive, extracted."""
    return lambda model, version: unzip_once(exported_dir / _kind(model, version).file_name)


@pytest.fixture(scope="module")
def installed(unzip_once: Callable[[Path], Path]) -> Callable[..., Path]:
    """installed(model, version): the archive ``pip install .`` made, extracted."""
    from cosim import fmu_path

    return lambda model, version: unzip_once(
        fmu_path(version, model=_kind(model, version).cosim_model))


@pytest.fixture(scope="module")
def win32_tools(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("win32_model_tools")
    flags = ("-msse2", "-mfpmath=sse", "-static")
    return {"handles": cross_compile(I686, MINGW_I686_HINT, "handles_harness.cpp",
                                     folder / "handles_harness.exe", *flags),
            "runner": cross_compile(I686, MINGW_I686_HINT, "model_runner.cpp",
                                    folder / "model_runner.exe", *flags)}


@pytest.mark.parametrize("version", ["2.0", "3.0"], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("model", NEW_MODELS)
def test_exported_x86_64_equals_the_installed_build_bit_for_bit(model, version, exported,
                                                                installed) -> None:
    name = MODELS[model]
    schedule = schedule_of(name)
    ours = run_schedule(exported(model, version), version, schedule)
    theirs = run_schedule(installed(model, version), version, schedule)
    same = int(np.all(ours == theirs, axis=1).sum())
    print(f"{model} FMI {version}: exported x86_64-linux vs installed, {same} of {len(ours)} "
          "rows bit-identical")
    assert np.array_equal(ours, theirs)
    assert np.abs(ours).max() > 0.0, "the schedule should move the outputs"


@pytest.mark.parametrize("version", ["2.0", "3.0"], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("model", NEW_MODELS)
def test_handle_harness_on_the_exported_x86_64_binary(model, version, exported,
                                                      test_build: Path) -> None:
    kind = _kind(model, version)
    folder = exported(model, version)
    proc = run_driver([str(test_build / "handles_harness"), str(_library(folder, kind, kind.linux)),
                       str(folder / "modelDescription.xml")])
    _assert_handles_passed(proc, f"{model} {kind.linux}")


@pytest.mark.parametrize("model", NEW_MODELS)
def test_handle_harness_under_qemu_aarch64(model, exported, aarch64_driver) -> None:
    kind = _kind(model, "3.0")
    folder = exported(model, "3.0")
    proc = run_driver([*qemu_aarch64(), str(aarch64_driver("handles_harness.cpp")),
                       str(_library(folder, kind, "aarch64-linux")),
                       str(folder / "modelDescription.xml")])
    _assert_handles_passed(proc, f"{model} aarch64-linux")


@pytest.mark.parametrize("version", ["2.0", "3.0"], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("model", NEW_MODELS)
def test_handle_harness_under_32_bit_wine(model, version, exported, win32_tools,
                                          wine_prefix: Path) -> None:
    kind = _kind(model, version)
    folder = exported(model, version)
    platform = "win32" if version == "2.0" else "x86-windows"
    proc = wine(win32_tools["handles"], str(_library(folder, kind, platform)),
                str(folder / "modelDescription.xml"), prefix=wine_prefix)
    _assert_handles_passed(proc, f"{model} {platform}")


@pytest.mark.parametrize("model", NEW_MODELS)
def test_win32_dll_under_wine_agrees_with_linux(model, exported, win32_tools, wine_prefix: Path,
                                                tmp_path: Path) -> None:
    kind = _kind(model, "2.0")
    folder = exported(model, "2.0")
    schedule = schedule_of(MODELS[model])
    win = run_runner([tool("wine", "apt-get install wine32:i386"), str(win32_tools["runner"])],
                     _library(folder, kind, "win32"), folder, schedule, tmp_path,
                     env=wine_env(wine_prefix))
    assert_agree(win, run_schedule(folder, "2.0", schedule), schedule.outputs,
                 f"{model}.dll: wine/win32")


def _fuzz(folder: Path, seed: int, *driver: str) -> dict:
    proc = subprocess.run([sys.executable, str(PROBE), str(folder), "3.0", str(seed),
                           str(N_CASES), str(N_CALLS), *driver],
                          capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, f"fuzz probe died ({proc.returncode}):\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("model", NEW_MODELS)
def test_fuzz_under_qemu_holds_the_contract_like_x86_64(model, exported, aarch64_driver) -> None:
    """The seeded fuzz of the model's own FMU tests (``tests/models``: same seed and size, hostile
    Integers and Strings included) through ``fmi_wire`` on the aarch64-linux binary: no failed
    check, and every call's outcome the x86_64-linux binary's of the same archive (through fmpy)."""
    kind = _kind(model, "3.0")
    folder = exported(model, "3.0")
    seed = FUZZ_SEED[MODELS[model], "3.0"]
    arm = _fuzz(folder, seed, str(_library(folder, kind, "aarch64-linux")), *qemu_aarch64(),
                str(aarch64_driver("fmi_wire.cpp")))
    print(json.dumps(arm, indent=1))
    assert arm["n_failures"] == 0, arm["failures"]
    assert arm["cases"] == N_CASES and arm["calls"] > N_CASES * N_CALLS // 2
    assert arm["outcomes"].get("typed:OK", 0) > 0 and arm["outcomes"].get("typed:Error", 0) > 0
    assert arm["outcomes"].get("stale:Error", 0) > 20 and arm["outcomes"].get("step:OK", 0) >= 200
    x86 = _fuzz(folder, seed)
    assert x86["n_failures"] == 0, x86["failures"]
    assert arm["outcomes"] == x86["outcomes"] and arm["calls"] == x86["calls"]
