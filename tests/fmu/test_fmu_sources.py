"""sources/ of each FMU: an importer compiles the FMU from it alone.

Every test runs once per archive (fixture ``kind``). The FMU minus binaries/ goes through ``fmpy
compile`` (fmpy's own CMake project: for FMI 2.0 the files of ``<CoSimulation><SourceFiles>``, for
FMI 3.0 those of ``sources/buildDescription.xml`` with its language and definitions, which fmpy
0.3 reads; sources/ as the include folder, the host's C++ compiler with its default options,
Release), and the binary it builds must give the same outputs as the shipped Linux binary on a
60 s schedule. Both are compiled by the same GCC from the same files with
IEEE-754 semantics (fmpy's -O3 against the project's -O2; neither allows reassociation or FMA
contraction on x86-64), so the outputs are required to be bit-identical.
"""

from __future__ import annotations

import os
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmi_harness import run_open_loop
from fmpy import extract
from native_build import FmuKind, cmake, run, schedule_60s

pytestmark = pytest.mark.slow


def test_source_files_are_listed_and_present(kind: FmuKind, kind_fmu_dir: Path) -> None:
    sources = kind_fmu_dir / "sources"
    build = ET.parse(sources / "buildDescription.xml").getroot()
    assert build.get("fmiVersion") == "3.0"
    config = build.find("BuildConfiguration")
    assert config.get("modelIdentifier") == "AUV6DOF"
    file_set = config.find("SourceFileSet")
    assert file_set.get("language") == "C++17"
    listed = [f.get("name") for f in file_set.findall("SourceFile")]
    assert listed and all(name.endswith(".cpp") for name in listed), listed
    assert kind.api_source in listed and "fmicore/instance.cpp" in listed, listed
    for name in listed:
        assert (sources / name).is_file(), name
    assert [d.get("name") for d in file_set.findall("IncludeDirectory")] == ["."]
    root = ET.parse(kind_fmu_dir / "modelDescription.xml").getroot()
    if kind.version == "2.0":  # FMI 2.0 lists them in modelDescription.xml too
        files = root.find("CoSimulation").find("SourceFiles")
        assert [f.get("name") for f in files] == listed
    else:
        assert root.find("CoSimulation").find("SourceFiles") is None
    for header in (*kind.fmi_headers, "Eigen/Dense", "Eigen/Core", "Eigen/COPYING.MPL2"):
        assert (sources / header).is_file(), header
    assert "Mozilla Public License" in (sources / "Eigen/COPYING.MPL2").read_text()
    licence = (kind_fmu_dir / "documentation/licenses/license.txt").read_text()
    assert "sources/Eigen/COPYING.MPL2" in licence and "MIT" in licence
    assert f"FMI {kind.version} headers" in licence


def test_fmpy_compile_from_sources_matches_the_shipped_binary(kind: FmuKind, kind_fmu_file: Path,
                                                              make_kind_slave,
                                                              tmp_path: Path) -> None:
    source_fmu = tmp_path / "AUV6DOF_sources.fmu"
    with zipfile.ZipFile(kind_fmu_file) as full, zipfile.ZipFile(source_fmu, "w",
                                                            zipfile.ZIP_DEFLATED) as out:
        for info in full.infolist():
            if not info.filename.startswith("binaries/"):
                out.writestr(info, full.read(info.filename))
    env = dict(os.environ)  # fmpy runs `cmake` from PATH
    env["PATH"] = os.pathsep.join([str(Path(cmake()).parent), env.get("PATH", "")])
    proc = run([sys.executable, "-m", "fmpy.cli", "compile", str(source_fmu)], env=env)
    assert "AUV6DOF" in proc.stdout + proc.stderr
    with zipfile.ZipFile(source_fmu) as z:
        built = [n for n in z.namelist() if n.startswith("binaries/") and not n.endswith("/")]
    assert built == [f"binaries/{kind.linux}/AUV6DOF.so"], built
    compiled_dir = tmp_path / "compiled"
    extract(str(source_fmu), unzipdir=str(compiled_dir))

    steps = schedule_60s()
    shipped = make_kind_slave("shipped")
    shipped.initialize()
    y_shipped = run_open_loop(shipped, steps)
    compiled = make_kind_slave("compiled", compiled_dir)
    compiled.initialize()
    y_compiled = run_open_loop(compiled, steps)
    for key in ("eta", "nu", "nu_dot"):
        diff = np.abs(y_compiled[key] - y_shipped[key]).max()
        print(f"FMI {kind.version} {key}: max |compiled from sources - shipped| = {diff:.3g}")
        assert np.array_equal(y_compiled[key], y_shipped[key]), key
    assert abs(y_shipped["eta"][-1, 0]) > 10.0
