"""The aarch64-linux binary of the FMI 3.0 archive, run under qemu-aarch64 on Debian's arm64 glibc.

FMI 2.0 names no aarch64 platform folder, so only ``AUV6DOF-fmi3.fmu`` carries an aarch64 binary
(``binaries/aarch64-linux``); its ELF properties are checked in ``test_platform_linux.py``.

The drivers are compiled by Debian's ``aarch64-linux-gnu-g++`` against Debian's arm64 glibc 2.36,
an independent toolchain from the zig that built the FMU, and run by ``qemu-aarch64 -L
/usr/aarch64-linux-gnu``:

- the C++ harness ``harness_fmi3.cpp``: every function, every bad call, FMU states, 1000
  instantiate/free cycles; every check must pass;
- its ``--schedule`` run: 60 s of random inputs, the 18 outputs after every step bit for bit equal
  to the x86_64-linux binary's (the build turns off floating-point contraction and Eigen's own
  FMA on ARM, fmu_src/CMakeLists.txt: the same operations, rounded the same way);
- the seeded fuzz of ``fuzz_probe.py`` (the same seed as ``test_fmu_fuzz.py``, its first half of
  the cases: 60 of 120, which still reach every kind of call accepted and refused, at a minute
  under qemu instead of two) through the ``fmi_wire`` driver: no failed check, and the same
  outcome of every call as the x86_64-linux binary under the same fuzz.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from native_build import (
    FMU_KINDS,
    assert_harness_passed,
    read_outputs,
    schedule_60s,
    write_schedule,
)
from platform_tools import qemu_aarch64, run_driver
from test_fmu_fuzz import N_CALLS, N_CASES, SEED, assert_contract_held

pytestmark = pytest.mark.slow

KIND = FMU_KINDS["3.0"]
PROBE = Path(__file__).with_name("fuzz_probe.py")
#: cases of the fuzz under qemu (the first of test_fmu_fuzz.py's; each call costs a round trip
#: to the emulated driver)
N_QEMU_CASES = N_CASES // 2


@pytest.fixture(scope="module")
def aarch64_dir(exported_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from fmpy import extract

    target = tmp_path_factory.mktemp("aarch64_fmu3")
    extract(str(exported_dir / KIND.file_name), unzipdir=str(target))
    return target


@pytest.fixture(scope="module")
def drivers(aarch64_driver) -> dict[str, Path]:
    return {"harness": aarch64_driver("harness_fmi3.cpp"), "wire": aarch64_driver("fmi_wire.cpp")}


def _library(unzipped: Path, platform: str) -> Path:
    return unzipped / "binaries" / platform / "AUV6DOF.so"


def test_drivers_are_aarch64_programs(drivers: dict[str, Path]) -> None:
    for exe in drivers.values():
        assert exe.read_bytes()[18:20] == (183).to_bytes(2, "little"), f"{exe} is not EM_AARCH64"


def test_harness_under_qemu_passes_every_check(aarch64_dir: Path,
                                               drivers: dict[str, Path]) -> None:
    proc = run_driver([*qemu_aarch64(), str(drivers["harness"]),
                       str(_library(aarch64_dir, "aarch64-linux")),
                       str(aarch64_dir / "modelDescription.xml")])
    assert_harness_passed(proc, KIND)


def test_aarch64_equals_x86_64_bit_for_bit(aarch64_dir: Path, drivers: dict[str, Path],
                                           test_build: Path, tmp_path: Path) -> None:
    write_schedule(tmp_path / "in.txt", schedule_60s())
    md = str(aarch64_dir / "modelDescription.xml")
    arm = run_driver([*qemu_aarch64(), str(drivers["harness"]),
                      str(_library(aarch64_dir, "aarch64-linux")), md, "--schedule",
                      str(tmp_path / "in.txt"), str(tmp_path / "arm.txt")])
    assert arm.returncode == 0, arm.stdout[-2000:] + arm.stderr[-2000:]
    x86 = run_driver([str(test_build / KIND.harness), str(_library(aarch64_dir, "x86_64-linux")),
                      md, "--schedule", str(tmp_path / "in.txt"), str(tmp_path / "x86.txt")])
    assert x86.returncode == 0, x86.stdout[-2000:] + x86.stderr[-2000:]
    y_arm, y_x86 = read_outputs(tmp_path / "arm.txt"), read_outputs(tmp_path / "x86.txt")
    same = int(np.all(y_arm == y_x86, axis=1).sum())
    print(f"aarch64-linux vs x86_64-linux over 6000 steps: {same} of {len(y_x86)} rows "
          "bit-identical")
    assert y_arm.shape == (6001, 18)
    assert np.array_equal(y_arm, y_x86)
    assert abs(y_x86[-1, 0]) > 10.0


def _fuzz(unzipped: Path, *driver: str) -> dict:
    proc = subprocess.run([sys.executable, str(PROBE), str(unzipped), KIND.version,
                           str(SEED[KIND.version]), str(N_QEMU_CASES), str(N_CALLS), *driver],
                          capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, f"fuzz probe died ({proc.returncode}):\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_fuzz_under_qemu_holds_the_contract_like_x86_64(aarch64_dir: Path,
                                                         drivers: dict[str, Path]) -> None:
    arm = _fuzz(aarch64_dir, str(_library(aarch64_dir, "aarch64-linux")), *qemu_aarch64(),
                str(drivers["wire"]))
    print(json.dumps(arm, indent=1))
    assert_contract_held(arm, N_QEMU_CASES)
    # the x86_64-linux binary of the same archive under the same fuzz (through fmpy)
    x86 = _fuzz(aarch64_dir)
    assert x86["n_failures"] == 0, x86["failures"]
    assert arm["outcomes"] == x86["outcomes"] and arm["calls"] == x86["calls"]
