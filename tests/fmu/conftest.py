"""Fixtures of the FMU-level tests: the extracted FMU and a factory of fmpy-driven instances."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fmpy import extract, read_model_description

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:  # the helper modules next to the tests, whatever the import mode
    sys.path.insert(0, str(HERE))

from fmi_harness import Slave  # noqa: E402
from native_build import build, configure  # noqa: E402


@pytest.fixture(scope="session")
def fmu_dir(fmu_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The FMU under test, extracted once per session."""
    target = tmp_path_factory.mktemp("auv6dof_fmu")
    extract(str(fmu_file), unzipdir=str(target))
    return target


@pytest.fixture(scope="session")
def model_description(fmu_dir: Path):
    return read_model_description(str(fmu_dir))


@pytest.fixture
def make_slave(fmu_dir: Path) -> Iterator[Callable[..., Slave]]:
    """Factory of :class:`fmi_harness.Slave` instances, all freed at teardown."""
    made: list[Slave] = []

    def factory(name: str = "auv", memory_callbacks: bool = True) -> Slave:
        slave = Slave(fmu_dir, instance_name=name, memory_callbacks=memory_callbacks)
        made.append(slave)
        return slave

    yield factory
    for slave in reversed(made):
        slave.free()


@pytest.fixture(scope="session")
def test_build(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """fmu_src/ built with warnings as errors and the native tests, once per session.

    The FMU, ctest's tests, the harness, and (with MinGW-w64) win64/AUV6DOF.dll and
    win64/fmi2_harness.exe.
    """
    folder = tmp_path_factory.mktemp("fmu_build")
    configure(folder, "-DAUV_WERROR=ON", "-DAUV_BUILD_TESTS=ON")
    build(folder)
    return folder


@pytest.fixture(scope="session")
def wine_prefix(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A private wine prefix for the session (wine creates it on first use)."""
    return tmp_path_factory.mktemp("wineprefix")
