"""Helpers of the tests that build fmu_src/ themselves or run what it builds.

``configure``/``build`` make a CMake build of fmu_src/ in a given folder (Eigen from this
interpreter's cmeel-eigen prefix when installed, else CMake's own search; the FMI headers from this
interpreter's fmpy). ``wine_env`` gives the environment wine runs in: a private prefix (created on
first use, which takes a few seconds) and no wine debug output. ``write_schedule``/``read_outputs``
exchange a run with the harness's ``--schedule`` mode bit-exactly (IEEE-754 bits as hex).
"""

from __future__ import annotations

import math
import os
import shutil
import struct
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

SOURCE = Path(__file__).resolve().parents[2] / "fmu_src"
#: FMI 2.0 platform folder -> the binary a complete AUV6DOF.fmu holds there.
PLATFORM_BINARIES = {"linux64": "AUV6DOF.so", "win64": "AUV6DOF.dll"}


@dataclass(frozen=True)
class FmuKind:
    """What differs between the two archives the build makes (tests parametrized over both)."""

    version: str                  #: "2.0" or "3.0"
    file_name: str                #: the archive in the build folder
    linux: str                    #: platform folder of the Linux binary
    windows: str                  #: platform folder of the Windows binary
    harness: str                  #: the native harness (``<harness>``, ``win64/<harness>.exe``)
    suffix: str                   #: of the build folder's modelDescription/index/buildDescription
    fmi_headers: tuple[str, ...]  #: the FMI headers sources/ holds
    api_source: str               #: the FMI entry points, relative to sources/
    harness_tests: tuple[str, ...]  #: the harness's named checks ("ok   <name>")

    @property
    def binaries(self) -> dict[str, str]:
        """Platform folder -> the binary a complete archive holds there."""
        return {self.linux: "AUV6DOF.so", self.windows: "AUV6DOF.dll"}

    @property
    def windows_library(self) -> str:
        """The nested MinGW-w64 build's DLL, relative to the build folder."""
        return "win64/AUV6DOF.dll" if self.version == "2.0" else "win64/fmi3/AUV6DOF.dll"


FMU_KINDS = {
    "2.0": FmuKind("2.0", "AUV6DOF.fmu", "linux64", "win64", "fmi2_harness", "",
                   ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
                   "fmi2cs/fmi2_api.cpp",
                   ("normal_run", "state_machine", "set_real_checks", "do_step_checks",
                    "divergence_rollback", "parameter_validation", "instantiate_checks",
                    "unsupported", "states", "instantiate_free_1000")),
    "3.0": FmuKind("3.0", "AUV6DOF-fmi3.fmu", "x86_64-linux", "x86_64-windows", "fmi3_harness",
                   "-fmi3", ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
                   "fmi3cs/fmi3_api.cpp",
                   ("normal_run", "state_machine", "set_checks", "step_checks_and_limits",
                    "instantiate_checks", "unsupported", "states", "variable_step_size",
                    "instantiate_free_1000")),
}
#: DLLs a Windows FMU binary may import: the system's own (C runtime included), nothing of MinGW.
WINDOWS_SYSTEM_DLLS = ("kernel32.dll", "msvcrt.dll", "ucrtbase.dll", "api-ms-win-", "user32.dll",
                       "advapi32.dll", "ntdll.dll")


def run(cmd: Sequence[str], cwd: Path | None = None, env: dict[str, str] | None = None,
        timeout: float = 600) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(list(cmd), cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, (
        f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n{proc.stdout[-6000:]}\n"
        f"{proc.stderr[-6000:]}")
    return proc


def cmake() -> str:
    exe = shutil.which("cmake")
    if exe is None:
        pytest.fail("cmake not found on PATH (pip install cmake, or apt-get install cmake)")
    return exe


def configure(build: Path, *options: str, source: Path = SOURCE) -> None:
    args = [cmake(), "-S", str(source), "-B", str(build), f"-DPython3_EXECUTABLE={sys.executable}"]
    cmeel = subprocess.run([sys.executable, "-m", "cmeel", "cmake"], capture_output=True, text=True)
    if cmeel.returncode == 0 and cmeel.stdout.strip():
        args.append(f"-DCMAKE_PREFIX_PATH={cmeel.stdout.strip()}")
    run(args + list(options))


def build(build_dir: Path, *targets: str) -> None:
    args = [cmake(), "--build", str(build_dir), "-j2"]
    for target in targets:
        args += ["--target", target]
    run(args)


def tool(name: str, hint: str) -> str:
    exe = shutil.which(name)
    if exe is None:
        pytest.fail(f"{name} not found on PATH ({hint})")
    return exe


def wine_env(prefix: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["WINEPREFIX"] = str(prefix)
    env["WINEDEBUG"] = "-all"
    env["WINEARCH"] = "win64"  # a 64-bit prefix is all the DLL needs
    env["WINEDLLOVERRIDES"] = "mscoree,mshtml="  # no Mono/Gecko installer dialogs on first run
    return env


def _hex(x: float) -> str:
    return struct.pack(">d", x).hex()


Step = tuple[float, Sequence[float], float, float]


def write_schedule(path: Path, steps: Sequence[Step]) -> None:
    """One line per step: h, tau (6), current speed, direction, each as its 16 hex digits."""
    with path.open("w") as f:
        for h, tau, speed, direction in steps:
            f.write(" ".join(_hex(float(x)) for x in (h, *tau, speed, direction)) + "\n")


def read_outputs(path: Path) -> np.ndarray:
    """The harness's outputs: (N+1, 18), t0 first, bit-exact."""
    rows = [[struct.unpack(">d", bytes.fromhex(w))[0] for w in line.split()]
            for line in path.read_text().splitlines() if line.strip()]
    return np.array(rows)


def schedule_60s(h: float = 0.01, seed: int = 7):
    """60 s of random tau held for 1 s and a turning current, as [(h, tau, speed, direction)]."""
    rng = np.random.default_rng(seed)
    mean = np.array([300.0, 0, 0, 0, 0, 0])
    std = np.array([150.0, 300, 300, 60, 400, 900])
    steps, tau = [], mean
    for k in range(round(60.0 / h)):
        if k % round(1.0 / h) == 0:
            tau = mean + std * rng.standard_normal(6)
        t = k * h
        steps.append((h, tau.copy(), 0.26 + 0.05 * math.sin(0.05 * t),
                      math.radians(50.0 + 10.0 * math.sin(0.05 * t))))
    return steps
