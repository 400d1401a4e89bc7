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
import re
import shutil
import struct
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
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
    harness: str                  #: the native harness (also ``platforms/x86_64-windows/<h>.exe``)
    suffix: str                   #: of the build folder's modelDescription/index/buildDescription
    fmi_headers: tuple[str, ...]  #: the FMI headers sources/ holds
    api_source: str               #: the FMI entry points, relative to sources/
    harness_tests: tuple[str, ...]  #: the harness's named checks ("ok   <name>")
    all_platforms: tuple[str, ...]  #: the binaries/ folders ``export-fmu --all-platforms`` writes
    model: str = "AUV6DOF"        #: the modelIdentifier (every binary's file name)

    def for_model(self, model: str) -> FmuKind:
        """The same FMI version's archive of another model of the project (``MODELS``)."""
        suffix = "" if self.version == "2.0" else "-fmi3"
        return replace(self, model=model, file_name=f"{model}{suffix}.fmu")

    @property
    def cosim_model(self) -> str:
        """The name ``cosim.fmu_path(model=...)`` knows the model by."""
        return MODELS[self.model]

    @property
    def binaries(self) -> dict[str, str]:
        """Platform folder -> the binary a complete archive holds there."""
        return {self.linux: f"{self.model}.so", self.windows: f"{self.model}.dll"}

    @property
    def library_subdir(self) -> str:
        """Where a build puts this version's library, relative to a (platform's) build folder."""
        return "" if self.version == "2.0" else "fmi3/"

    def binary_name(self, folder: str) -> str:
        """The file a binaries/<folder> holds: AUV6DOF.so, .dll or .dylib (of its model)."""
        if folder.startswith("win") or folder.endswith("windows"):
            return f"{self.model}.dll"
        if "darwin" in folder:
            return f"{self.model}.dylib"
        return f"{self.model}.so"


#: Every model the project builds as FMUs (modelIdentifier -> its name for ``cosim.fmu_path``).
MODELS = {"AUV6DOF": "plant", "AUVController": "controller", "AUVMission": "mission"}


FMU_KINDS = {
    "2.0": FmuKind("2.0", "AUV6DOF.fmu", "linux64", "win64", "fmi2_harness", "",
                   ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
                   "fmi2cs/fmi2_api.cpp",
                   ("normal_run", "state_machine", "set_real_checks", "do_step_checks",
                    "divergence_rollback", "parameter_validation", "instantiate_checks",
                    "unsupported", "states", "instantiate_free_1000"),
                   ("linux64", "win64", "win32", "darwin64")),
    "3.0": FmuKind("3.0", "AUV6DOF-fmi3.fmu", "x86_64-linux", "x86_64-windows", "fmi3_harness",
                   "-fmi3", ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
                   "fmi3cs/fmi3_api.cpp",
                   ("normal_run", "state_machine", "set_checks", "step_checks_and_limits",
                    "instantiate_checks", "unsupported", "states", "variable_step_size",
                    "instantiate_free_1000"),
                   ("x86_64-linux", "aarch64-linux", "x86_64-windows", "x86-windows",
                    "x86_64-darwin", "aarch64-darwin")),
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


def wine(exe: Path, *args: str, prefix: Path) -> subprocess.CompletedProcess[str]:
    """Run a Windows program under wine in ``prefix`` (created on first use: the timeout leaves
    room for that); 32-bit programs run through wine's WoW64 (Debian ``wine32:i386``)."""
    exe_wine = tool("wine", "apt-get install wine wine64 wine32:i386")
    return subprocess.run([exe_wine, str(exe), *args], capture_output=True, text=True,
                          env=wine_env(prefix), timeout=900)


def assert_harness_passed(proc: subprocess.CompletedProcess[str], kind: FmuKind) -> None:
    """A C++ harness run (``fmu_src/tests/harness*.cpp``) that passed every one of its checks."""
    print(proc.stdout[-1500:])
    assert proc.returncode == 0, proc.stdout[-6000:] + proc.stderr[-3000:]
    assert re.search(r"^\d+ checks, 0 failures$", proc.stdout, re.M), proc.stdout[-3000:]
    assert "FAIL" not in proc.stdout
    for name in kind.harness_tests:
        assert f"ok   {name}" in proc.stdout, name


def assert_wine_run_agrees_with_linux(kind: FmuKind, harness: Path, dll: Path, unzipped: Path,
                                      linux_slave, prefix: Path, work: Path) -> None:
    """The harness's 60 s ``--schedule`` run of a DLL under wine against the Linux binary under
    fmpy (``linux_slave``, a fresh instance): within 1e-14 of each output's range, at least half
    the rows bit-identical (msvcrt's libm differs from glibc's in the last bit of some
    sin/cos/atan2; a code-generation or ABI difference would show at 1e-8 or in every row)."""
    from fmi_harness import OUTPUTS, run_open_loop

    steps = schedule_60s()
    write_schedule(work / "in.txt", steps)
    proc = wine(harness, str(dll), str(unzipped / "modelDescription.xml"), "--schedule",
                str(work / "in.txt"), str(work / "out.txt"), prefix=prefix)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    y_win = read_outputs(work / "out.txt")
    linux_slave.initialize()
    run = run_open_loop(linux_slave, steps)
    y_lin = np.hstack([run["eta"][1:], run["nu"][1:], run["nu_dot"]])
    assert y_win.shape == (len(steps) + 1, 18)
    y_win = y_win[1:]  # after every step (t0 has no nu_dot from run_open_loop)
    scale = np.maximum(np.abs(y_lin).max(axis=0), 1e-300)
    rel = np.abs(y_win - y_lin).max(axis=0) / scale
    same_rows = int(np.all(y_win == y_lin, axis=1).sum())
    print(f"FMI {kind.version}: wine/{dll.parent.name} vs fmpy/{kind.linux} over {len(steps)} "
          f"steps: {same_rows} rows bit-identical, max relative difference {rel.max():.3g} "
          f"({OUTPUTS[int(rel.argmax())]})")
    assert np.isfinite(y_win).all()
    assert rel.max() <= 1e-14, dict(zip(OUTPUTS, rel, strict=True))
    assert same_rows >= 0.5 * len(steps), f"only {same_rows} of {len(steps)} rows bit-identical"
    assert abs(y_lin[-1, 0]) > 10.0, "the run should have moved the vehicle"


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
