"""The Windows DLLs of the controller and mission FMUs (FMI 2.0) run under wine and agree with the
Linux binaries driven by fmpy on the same schedule.

``fmu_src/tests/model_runner.cpp``, compiled here with MinGW-w64 (``LoadLibrary``), runs the DLL of
the installed archive on a schedule and writes every output's bits. How close and why: the same
IEEE-754 double code (x86-64 SSE2, no FMA, no -ffast-math), but the DLL's libm is MinGW-w64's and
msvcrt's, not glibc's, so ``exp`` (the firing strengths), ``sin``/``cos`` (the kinematics, the
arcs, the current) and ``atan2`` can differ in the last bit; the test prints how many rows are
bit-identical and bounds the difference at 1e-12 relative to each output's range, so a
code-generation or ABI difference (1e-8 or worse) fails.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import fmpy
import pytest
from model_harness import RUNNER_SOURCE, assert_agree, run_runner, run_schedule, schedule_of
from native_build import tool, wine_env

pytestmark = pytest.mark.slow

MINGW_HINT = "apt-get install g++-mingw-w64-x86-64-posix"
IDENTIFIERS = {"controller": "AUVController", "mission": "AUVMission"}


@pytest.fixture(scope="session")
def runner(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cxx = (shutil.which("x86_64-w64-mingw32-g++-posix") or shutil.which("x86_64-w64-mingw32-g++")
           or tool("x86_64-w64-mingw32-g++-posix", MINGW_HINT))
    exe = tmp_path_factory.mktemp("runner") / "model_runner.exe"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([cxx, "-std=c++17", "-O2", "-static", f"-I{include}", str(RUNNER_SOURCE), "-o",
                    str(exe)], check=True, capture_output=True, text=True)
    return exe


@pytest.fixture(scope="session")
def prefix(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("wineprefix_models")


@pytest.mark.parametrize("model", ["controller", "mission"])
def test_dll_under_wine_agrees_with_linux(model, runner, prefix, extracted, tmp_path):
    folder = extracted(model, "2.0")
    schedule = schedule_of(model)
    ident = IDENTIFIERS[model]
    win = run_runner([tool("wine", "apt-get install wine64"), str(runner)],
                     folder / "binaries" / "win64" / f"{ident}.dll", folder, schedule, tmp_path,
                     env=wine_env(prefix))
    assert_agree(win, run_schedule(folder, "2.0", schedule), schedule.outputs,
                 f"{ident}.dll: wine/win64")
