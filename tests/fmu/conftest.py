"""Fixtures of the FMU-level tests: the extracted FMU and a factory of fmpy-driven instances."""

from __future__ import annotations

import os
import subprocess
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
from native_build import FMU_KINDS, MODELS, FmuKind, build, configure  # noqa: E402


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

    The FMU, ctest's tests, the harness, and (with MinGW-w64) the nested Windows build's
    platforms/x86_64-windows/AUV6DOF.dll and fmi2_harness.exe.
    """
    folder = tmp_path_factory.mktemp("fmu_build")
    configure(folder, "-DAUV_WERROR=ON", "-DAUV_BUILD_TESTS=ON")
    build(folder)
    return folder


@pytest.fixture(scope="session")
def wine_prefix(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A private wine prefix for the session (wine creates it on first use)."""
    return tmp_path_factory.mktemp("wineprefix")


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


@pytest.fixture(scope="session", params=sorted(FMU_KINDS), ids=lambda v: f"fmi{v[0]}")
def kind(request: pytest.FixtureRequest) -> FmuKind:
    """Each of the two archives in turn (tests of what both hold the same way)."""
    return FMU_KINDS[request.param]


@pytest.fixture(scope="session")
def kind_fmu_file(kind: FmuKind, request: pytest.FixtureRequest) -> Path:
    """The FMU under test of that version (``fmu_file`` or ``fmu3_file``)."""
    return request.getfixturevalue("fmu_file" if kind.version == "2.0" else "fmu3_file")


@pytest.fixture(scope="session")
def kind_fmu_dir(kind: FmuKind, request: pytest.FixtureRequest) -> Path:
    """That FMU extracted (``fmu_dir`` or ``fmu3_dir``)."""
    return request.getfixturevalue("fmu_dir" if kind.version == "2.0" else "fmu3_dir")


@pytest.fixture
def make_kind_slave(kind: FmuKind,
                    kind_fmu_dir: Path) -> Iterator[Callable[[str, Path | None], Slave | Slave3]]:
    """Factory of harness instances of that version (of the FMU under test, or of ``unzip_dir``)."""
    made: list[Slave | Slave3] = []

    def factory(name: str = "auv", unzip_dir: Path | None = None) -> Slave | Slave3:
        folder = unzip_dir if unzip_dir is not None else kind_fmu_dir
        slave: Slave | Slave3 = (Slave(folder, instance_name=name) if kind.version == "2.0"
                                 else Slave3(folder, instance_name=name))
        made.append(slave)
        return slave

    yield factory
    for slave in reversed(made):
        slave.free()


@pytest.fixture(scope="session")
def exported_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The archives of ``auv-cosim export-fmu --all-platforms`` (the platform tests' subject).

    ``$AUV_EXPORTED_FMUS`` names a folder that command wrote (``.ci/run`` runs it once); else the
    command runs now (minutes: six platforms, the first time with zig's runtime builds).
    """
    given = os.environ.get("AUV_EXPORTED_FMUS")
    if given:
        folder = Path(given)
        assert (folder / "AUV6DOF.fmu").is_file() and (folder / "AUV6DOF-fmi3.fmu").is_file(), (
            f"AUV_EXPORTED_FMUS={given}: no AUV6DOF.fmu and AUV6DOF-fmi3.fmu there")
        return folder
    folder = tmp_path_factory.mktemp("exported")
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "export-fmu", "--all-platforms",
                           "--out", str(folder), "-D", "AUV_WERROR=ON"],
                          capture_output=True, text=True, timeout=3600)
    assert proc.returncode == 0, f"export-fmu failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}"
    return folder


@pytest.fixture(scope="session")
def exported_fmu(kind: FmuKind, exported_dir: Path) -> Path:
    """That version's all-platform archive (of the plant)."""
    return exported_dir / kind.file_name


@pytest.fixture(scope="session")
def unzip_once(tmp_path_factory: pytest.TempPathFactory) -> Callable[[Path], Path]:
    """unzip_once(archive): the archive extracted, once per session."""
    cache: dict[Path, Path] = {}

    def get(archive: Path) -> Path:
        if archive not in cache:
            target = tmp_path_factory.mktemp(archive.stem)
            extract(str(archive), unzipdir=str(target))
            cache[archive] = target
        return cache[archive]

    return get


@pytest.fixture(scope="session")
def exported_unzipped(exported_fmu: Path, unzip_once: Callable[[Path], Path]) -> Path:
    """That archive extracted."""
    return unzip_once(exported_fmu)


# The checks that need nothing of the plant (what an archive holds, ELF/PE/Mach-O properties)
# run on every model's archives: the plant's, the controller's and the mission's, both versions.
@pytest.fixture(scope="session", params=list(MODELS))
def model_kind(kind: FmuKind, request: pytest.FixtureRequest) -> FmuKind:
    """Each model's archive of that version in turn."""
    return kind.for_model(request.param)


@pytest.fixture(scope="session")
def model_exported_fmu(model_kind: FmuKind, exported_dir: Path) -> Path:
    """That model's all-platform archive of that version."""
    path = exported_dir / model_kind.file_name
    assert path.is_file(), f"export-fmu wrote no {model_kind.file_name} into {exported_dir}"
    return path


@pytest.fixture(scope="session")
def model_exported_unzipped(model_exported_fmu: Path, unzip_once: Callable[[Path], Path]) -> Path:
    return unzip_once(model_exported_fmu)


@pytest.fixture(scope="session")
def model_installed_fmu(model_kind: FmuKind) -> Path:
    """The archive ``pip install .`` made of that model and version."""
    from cosim import fmu_path

    return fmu_path(model_kind.version, model=model_kind.cosim_model)


@pytest.fixture(scope="session")
def model_installed_unzipped(model_installed_fmu: Path,
                             unzip_once: Callable[[Path], Path]) -> Path:
    return unzip_once(model_installed_fmu)


@pytest.fixture(scope="session")
def aarch64_driver(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """aarch64_driver(source): ``fmu_src/tests/<source>`` compiled once per session by Debian's
    aarch64 g++ (for qemu-aarch64; the harnesses, ``fmi_wire.cpp``, ``handles_harness.cpp``)."""
    from platform_tools import AARCH64_HINT, cross_compile

    folder = tmp_path_factory.mktemp("aarch64_drivers")
    cache: dict[str, Path] = {}

    def get(source: str) -> Path:
        if source not in cache:
            cache[source] = cross_compile("aarch64-linux-gnu-g++", AARCH64_HINT, source,
                                          folder / Path(source).stem, "-pthread", "-ldl")
        return cache[source]

    return get
