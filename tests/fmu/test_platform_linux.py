"""The Linux binaries of the all-platform archives: they load on glibc 2.17 and run like the host's.

Read the way auditwheel judges a manylinux2014 wheel (pyelftools, ``platform_tools.elf_info``):
the symbol versions every ``DT_NEEDED`` library must provide are at most ``GLIBC_2.17`` (CentOS 7,
Ubuntu 14.04 and newer), the needed libraries are glibc's own (no ``libstdc++``/``libgcc_s``:
zig links libc++ statically), and the dynamic symbol table exports exactly the FMI functions of
the version, as code: for every model's archives (plant, controller, mission). The plant's
x86_64 binary also runs here: FMPy simulates the exported FMU, the native C++ harness of the
version (built by ``test_build`` with the host's g++) passes every check on it, and on the 60 s
schedule it gives the host build's outputs bit for bit (same C++ source, no floating-point
contraction, the same glibc libm at run time). The aarch64 binary runs under qemu in
``test_platform_aarch64.py``; the controller's and the mission's run in
``test_platform_models.py``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from fmi3_harness import FMI3_CS_FUNCTIONS
from fmi_harness import FMI2_CS_FUNCTIONS
from fmpy import simulate_fmu
from native_build import (
    FmuKind,
    assert_harness_passed,
    read_outputs,
    schedule_60s,
    write_schedule,
)
from platform_tools import GLIBC_LIBRARIES, GLIBC_MAX, elf_info, run_driver

pytestmark = pytest.mark.slow

LINUX = {"2.0": ("linux64",), "3.0": ("x86_64-linux", "aarch64-linux")}
MACHINE = {"linux64": "EM_X86_64", "x86_64-linux": "EM_X86_64", "aarch64-linux": "EM_AARCH64"}


def _linux_binaries(kind: FmuKind, unzipped: Path) -> list[tuple[str, Path]]:
    return [(folder, unzipped / "binaries" / folder / kind.binary_name(folder))
            for folder in LINUX[kind.version]]


def _version_text(v: tuple[int, ...]) -> str:
    return "GLIBC_" + ".".join(map(str, v))


def test_linux_binaries_need_at_most_glibc_2_17_and_no_cxx_runtime(
        model_kind: FmuKind, model_exported_unzipped: Path, model_installed_unzipped: Path) -> None:
    kind = model_kind
    host = elf_info(model_installed_unzipped / "binaries" / kind.linux
                    / kind.binary_name(kind.linux))
    print(f"installed (host) {kind.model} {kind.linux}: newest "
          f"{_version_text(host.glibc_versions()[-1])}")
    for folder, so in _linux_binaries(kind, model_exported_unzipped):
        info = elf_info(so)
        versions = info.glibc_versions()
        print(f"exported {folder}: newest {_version_text(versions[-1])}, needs {list(info.needed)}")
        assert info.machine == MACHINE[folder]
        assert versions and versions[-1] <= GLIBC_MAX, (
            folder, [_version_text(v) for v in versions if v > GLIBC_MAX])
        # every version requirement is glibc's (GLIBC_*), on glibc's own libraries
        assert set(info.versions) <= GLIBC_LIBRARIES, info.versions
        assert all(re.fullmatch(r"GLIBC_[\d.]+", n) for names in info.versions.values()
                   for n in names), info.versions
        assert set(info.needed) <= GLIBC_LIBRARIES, info.needed
        assert not any(n.startswith(("libstdc++", "libgcc_s", "libc++")) for n in info.needed)


def test_linux_binaries_export_exactly_the_fmi_functions(model_kind: FmuKind,
                                                         model_exported_unzipped: Path) -> None:
    expected = FMI2_CS_FUNCTIONS if model_kind.version == "2.0" else FMI3_CS_FUNCTIONS
    for folder, so in _linux_binaries(model_kind, model_exported_unzipped):
        exported = elf_info(so).exported
        assert set(exported) == expected, (folder, sorted(set(exported) ^ expected))
        assert set(exported.values()) == {"STT_FUNC"}, folder


def test_fmpy_simulates_the_exported_fmu(exported_fmu: Path, kind_fmu_file: Path) -> None:
    ours = simulate_fmu(str(exported_fmu), stop_time=5.0, output_interval=0.01,
                        start_values={"tau.X": 400.0, "tau.N": 300.0})
    theirs = simulate_fmu(str(kind_fmu_file), stop_time=5.0, output_interval=0.01,
                          start_values={"tau.X": 400.0, "tau.N": 300.0})
    assert len(ours) == 501
    for name in ("eta.x", "eta.psi", "nu.u", "nu.r"):
        assert np.array_equal(ours[name], theirs[name]), name
    assert ours["eta.x"][-1] > 0.1 and ours["eta.psi"][-1] > 1e-3


def test_native_harness_passes_every_check_on_the_exported_binary(
        kind: FmuKind, exported_unzipped: Path, test_build: Path) -> None:
    harness = test_build / kind.harness
    so = exported_unzipped / "binaries" / kind.linux / "AUV6DOF.so"
    assert_harness_passed(
        run_driver([str(harness), str(so), str(exported_unzipped / "modelDescription.xml")]), kind)


def test_exported_x86_64_equals_the_host_build_bit_for_bit(
        kind: FmuKind, exported_unzipped: Path, kind_fmu_dir: Path, test_build: Path,
        tmp_path: Path) -> None:
    write_schedule(tmp_path / "in.txt", schedule_60s())
    outputs = {}
    for label, folder in (("exported", exported_unzipped), ("installed", kind_fmu_dir)):
        proc = run_driver([str(test_build / kind.harness),
                           str(folder / "binaries" / kind.linux / "AUV6DOF.so"),
                           str(folder / "modelDescription.xml"), "--schedule",
                           str(tmp_path / "in.txt"), str(tmp_path / f"{label}.txt")])
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        outputs[label] = read_outputs(tmp_path / f"{label}.txt")
    assert outputs["exported"].shape == (6001, 18)
    assert np.array_equal(outputs["exported"], outputs["installed"])
    assert abs(outputs["exported"][-1, 0]) > 10.0, "the run should have moved the vehicle"
