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
import struct
import subprocess
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmi_harness import OK
from fmpy import read_model_description
from model_harness import CONTROLLER_INPUTS, CONTROLLER_REALS, MISSION_OUTPUTS, open_model, start
from native_build import tool, wine_env

pytestmark = pytest.mark.slow

RUNNER = Path(__file__).resolve().parents[2] / "fmu_src" / "tests" / "model_runner.cpp"
MINGW_HINT = "apt-get install g++-mingw-w64-x86-64-posix"


@pytest.fixture(scope="session")
def runner(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cxx = (shutil.which("x86_64-w64-mingw32-g++-posix") or shutil.which("x86_64-w64-mingw32-g++")
           or tool("x86_64-w64-mingw32-g++-posix", MINGW_HINT))
    exe = tmp_path_factory.mktemp("runner") / "model_runner.exe"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([cxx, "-std=c++17", "-O2", "-static", f"-I{include}", str(RUNNER), "-o",
                    str(exe)], check=True, capture_output=True, text=True)
    return exe


@pytest.fixture(scope="session")
def prefix(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("wineprefix_models")


def hexbits(x: float) -> str:
    return struct.pack(">d", x).hex()


def run_dll(runner: Path, prefix: Path, folder: Path, ident: str, integers: dict[int, int],
            inputs: list[int], outputs: list[int], steps: list[tuple[float, float, np.ndarray]],
            tmp_path: Path) -> np.ndarray:
    lines = [f"integers {len(integers)} " + " ".join(f"{k} {v}" for k, v in integers.items()),
             f"inputs {len(inputs)} " + " ".join(map(str, inputs)),
             f"outputs {len(outputs)} " + " ".join(map(str, outputs)), f"steps {len(steps)}"]
    lines += [" ".join([hexbits(t), hexbits(h), *map(hexbits, x)]) for t, h, x in steps]
    schedule, result = tmp_path / "in.txt", tmp_path / "out.txt"
    schedule.write_text("\n".join(lines) + "\n")
    guid = read_model_description(str(folder)).guid
    proc = subprocess.run([tool("wine", "apt-get install wine64"), str(runner),
                           str(folder / "binaries" / "win64" / f"{ident}.dll"), guid, str(schedule),
                           str(result)], capture_output=True, text=True, env=wine_env(prefix),
                          timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    rows = [[struct.unpack(">d", bytes.fromhex(w))[0] for w in line.split()]
            for line in result.read_text().splitlines()]
    return np.array(rows)


def agreement(win: np.ndarray, lin: np.ndarray, names: list[str], what: str) -> None:
    assert win.shape == lin.shape and np.isfinite(win).all()
    scale = np.maximum(np.abs(lin).max(axis=0), 1e-300)
    rel = np.abs(win - lin).max(axis=0) / scale
    same = int(np.all(win == lin, axis=1).sum())
    print(f"{what}: wine/win64 vs fmpy/linux64 over {len(lin)} steps: {same} rows bit-identical, "
          f"max relative difference {rel.max():.3g} ({names[int(rel.argmax())]})")
    assert rel.max() <= 1e-12, dict(zip(names, rel, strict=True))


def test_controller_dll_under_wine_agrees_with_linux(runner, prefix, extracted, tmp_path):
    folder = extracted("controller", "2.0")
    md = read_model_description(str(folder))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    rng = np.random.default_rng(4)
    scale = np.tile([2.0, 2.0, 2.0, 0.3, 0.3, 0.3], 5)
    steps = [(k * 0.01, 0.01, rng.uniform(-1.0, 1.0, 30) * scale) for k in range(1500)]
    win = run_dll(runner, prefix, folder, "AUVController", {vr["max_rules"]: 300},
                  [vr[n] for n in CONTROLLER_INPUTS], [vr[n] for n in CONTROLLER_REALS], steps,
                  tmp_path)
    model = open_model(folder, "2.0")
    try:
        assert start(model, {"max_rules": 300}) == OK
        block = model.block(CONTROLLER_INPUTS, CONTROLLER_REALS)
        rows = []
        for t, h, x in steps:
            block.set(x)
            assert model.do_step(t, h) == OK
            rows.append(block.get())
    finally:
        model.free()
    agreement(win, np.array(rows), CONTROLLER_REALS, "AUVController.dll")


def test_mission_dll_under_wine_agrees_with_linux(runner, prefix, extracted, tmp_path):
    folder = extracted("mission", "2.0")
    md = read_model_description(str(folder))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    steps = [(k * 0.5, 0.5, np.zeros(0)) for k in range(3200)]  # the whole triangle and past it
    win = run_dll(runner, prefix, folder, "AUVMission", {}, [], [vr[n] for n in MISSION_OUTPUTS],
                  steps, tmp_path)
    model = open_model(folder, "2.0")
    try:
        assert start(model) == OK
        rows = []
        for t, h, _ in steps:
            assert model.do_step(t, h) == OK
            rows.append(model.get_real(MISSION_OUTPUTS))
    finally:
        model.free()
    agreement(win, np.array(rows), MISSION_OUTPUTS, "AUVMission.dll")
