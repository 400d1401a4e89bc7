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

from fmi3_harness import Slave3  # noqa: E402
from fmi_harness import Slave  # noqa: E402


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
def fmu3_file() -> Path:
    """Path of the FMI 3.0 twin AUV6DOF-fmi3.fmu (installed copy, or $AUV6DOF_FMU3)."""
    from cosim import fmu_path

    return fmu_path("3.0")


@pytest.fixture(scope="session")
def fmu3_dir(fmu3_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The FMI 3.0 FMU under test, extracted once per session."""
    target = tmp_path_factory.mktemp("auv6dof_fmu3")
    extract(str(fmu3_file), unzipdir=str(target))
    return target


@pytest.fixture(params=["2.0", "3.0"])
def make_any_slave(request: pytest.FixtureRequest, fmu_dir: Path,
                   fmu3_dir: Path) -> Iterator[Callable[..., Slave | Slave3]]:
    """Factory of FMI 2.0 or FMI 3.0 harness instances (the test runs once per version)."""
    made: list[Slave | Slave3] = []

    def factory(name: str = "auv") -> Slave | Slave3:
        slave: Slave | Slave3 = Slave(fmu_dir, instance_name=name) if request.param == "2.0" \
            else Slave3(fmu3_dir, instance_name=name)
        made.append(slave)
        return slave

    yield factory
    for slave in reversed(made):
        slave.free()
