"""The FMU archives: what each holds per platform, and that building it twice gives the same bytes.

Every test runs once per archive (fixture ``kind``). The FMU under test (installed by ``pip install
.``, or ``$AUV6DOF_FMU`` / ``$AUV6DOF_FMU3``) must be the complete exchange artifact: binaries for
Linux and Windows in its version's platform folders (linux64 and win64; x86_64-linux and
x86_64-windows), sources/, documentation/. ``test_build`` builds the same tree again in another
folder with another CMake invocation; the two archives must be byte-identical (entries in name
order, one timestamp, fixed permissions, no PE link time). fmpy's validator and ``fmutool -check``
take the complete archives in ``test_fmu_validation.py`` and ``test_fmu3.py``.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest
from native_build import FmuKind

pytestmark = pytest.mark.slow


def test_fmu_holds_every_platform_sources_and_documentation(kind: FmuKind,
                                                            kind_fmu_file: Path) -> None:
    fmu_file = kind_fmu_file
    with zipfile.ZipFile(fmu_file) as z:
        names = z.namelist()
    binaries = sorted(n for n in names if n.startswith("binaries/"))
    assert binaries == sorted(f"binaries/{p}/{b}" for p, b in kind.binaries.items()), (
        f"{binaries}: a complete FMU needs MinGW-w64 at build time "
        "(apt-get install g++-mingw-w64-x86-64-posix, then pip install . again)")
    for needed in ("modelDescription.xml", "documentation/index.html",
                   "documentation/licenses/license.txt", "sources/buildDescription.xml",
                   f"sources/{kind.api_source}", "sources/Eigen/Dense"):
        assert needed in names, needed
    tops = {n.split("/", 1)[0] for n in names}
    assert tops == {"modelDescription.xml", "binaries", "sources", "documentation"}
    size = fmu_file.stat().st_size
    print(f"{fmu_file.name}: {len(names)} entries, {size / 1e6:.2f} MB")


def test_archive_is_reproducible(kind: FmuKind, kind_fmu_file: Path, test_build: Path) -> None:
    fmu_file = kind_fmu_file
    rebuilt = test_build / kind.file_name
    with zipfile.ZipFile(rebuilt) as z:
        infos = z.infolist()
    names = [i.filename for i in infos]
    assert names == sorted(names), "entries not in name order"
    assert {i.date_time for i in infos} == {(1980, 1, 1, 0, 0, 0)}
    assert all(i.compress_type == zipfile.ZIP_DEFLATED and not i.is_dir() for i in infos)
    with zipfile.ZipFile(fmu_file) as a, zipfile.ZipFile(rebuilt) as b:
        assert a.namelist() == b.namelist()
        differ = [n for n in a.namelist() if a.read(n) != b.read(n)]
    assert differ == [], f"the FMU under test and a rebuild of the tree differ in {differ}"
    assert fmu_file.read_bytes() == rebuilt.read_bytes()
