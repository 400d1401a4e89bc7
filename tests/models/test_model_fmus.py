"""The four archives of the controller and mission FMUs as an importer meets them.

- `pip install .` put them next to the plant's (``cosim.fmu_path(version, model=)``); fmpy's
  validator and ``fmutool -check`` accept each;
- each holds its Linux and Windows binaries, sources/ (listed in buildDescription.xml, no Eigen:
  the cores need none), documentation/index.html (checked by test_model_documentation.py) and the
  licence text;
- the three models connect by name: the plant's outputs and the mission's are the controller's
  inputs, the controller's tau and the mission's current the plant's inputs;
- the DLLs import only Windows system DLLs and export exactly the FMI functions of their version;
- compiled from sources/ alone by ``fmpy compile``, each gives the shipped binary's outputs bit
  for bit.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmi3_harness import FMI3_CS_FUNCTIONS
from fmi_harness import FMI2_CS_FUNCTIONS, OK
from fmpy import extract, read_model_description
from fmpy.validation import validate_fmu
from model_harness import (
    CONTROLLER_INPUTS,
    CONTROLLER_REALS,
    MISSION_OUTPUTS,
    MODELS,
    VERSIONS,
    model_fmu,
    open_model,
    start,
)
from native_build import WINDOWS_SYSTEM_DLLS, cmake, run, tool

from cosim import fmu_path

IDENTIFIER = {"controller": "AUVController", "mission": "AUVMission"}
PLATFORMS = {"2.0": ("linux64", "win64"), "3.0": ("x86_64-linux", "x86_64-windows")}
CASES = [(m, v) for m in MODELS for v in VERSIONS]
IDS = [f"{m}-fmi{v[0]}" for m, v in CASES]
MINGW_HINT = "apt-get install g++-mingw-w64-x86-64-posix (binutils-mingw-w64-x86-64)"


@pytest.mark.parametrize("model, version", CASES, ids=IDS)
def test_installed_next_to_the_plant(model, version):
    path = fmu_path(version, model=model)
    suffix = "" if version == "2.0" else "-fmi3"
    assert path.name == f"{IDENTIFIER[model]}{suffix}.fmu"
    assert path.parent == fmu_path(version).parent


@pytest.mark.parametrize("model, version", CASES, ids=IDS)
def test_fmpy_validate_and_fmutool_check_accept_it(model, version):
    fmu = model_fmu(model, version)
    assert validate_fmu(str(fmu)) == []
    exe = shutil.which("fmutool") or str(Path(sys.executable).with_name("fmutool"))
    proc = subprocess.run([exe, "-input", str(fmu), "-check"], capture_output=True, text=True,
                          timeout=120)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, output
    levels = [line.split("|", 1)[0].strip() for line in output.splitlines() if "|" in line]
    assert levels and set(levels) <= {"INFO", "DEBUG"}, output
    assert f"compliant with FMI-{version}" in output
    assert "No semantic error" in output


@pytest.mark.parametrize("model, version", CASES, ids=IDS)
def test_archive_contents(model, version, extracted):
    folder = extracted(model, version)
    ident = IDENTIFIER[model]
    linux, windows = PLATFORMS[version]
    assert (folder / "binaries" / linux / f"{ident}.so").is_file()
    assert (folder / "binaries" / windows / f"{ident}.dll").is_file(), MINGW_HINT
    build = ET.parse(folder / "sources" / "buildDescription.xml").getroot()
    config = build.find("BuildConfiguration")
    assert config.get("modelIdentifier") == ident
    listed = [f.get("name") for f in config.find("SourceFileSet").findall("SourceFile")]
    core = "controller/fnn_controller.cpp" if model == "controller" else "mission/mission.cpp"
    assert core in listed and "fmicore/table_slave.cpp" in listed
    for name in listed:
        assert (folder / "sources" / name).is_file(), name
    assert not (folder / "sources" / "Eigen").exists()
    root = ET.parse(folder / "modelDescription.xml").getroot()
    if version == "2.0":
        assert [f.get("name") for f in root.find("CoSimulation").find("SourceFiles")] == listed
    licence = (folder / "documentation" / "licenses" / "license.txt").read_text()
    assert ident in licence and "MIT" in licence and "Eigen" not in licence
    assert (folder / "documentation" / "index.html").is_file()  # test_model_documentation.py


def variables(model: str) -> dict[str, str]:
    """name -> causality of the installed FMI 2.0 FMU of a model."""
    md = read_model_description(str(fmu_path("2.0", model=model)))
    return {v.name: v.causality for v in md.modelVariables}


def test_the_three_models_connect_by_name():
    plant, controller, mission = variables("plant"), variables("controller"), variables("mission")
    feedback = [n for n in CONTROLLER_INPUTS if n.startswith(("eta.", "nu."))]
    reference = [n for n in CONTROLLER_INPUTS if n.startswith("eta_d")]
    assert all(plant[n] == "output" and controller[n] == "input" for n in feedback)
    assert all(mission[n] == "output" and controller[n] == "input" for n in reference)
    tau = [f"tau.{n}" for n in ("X", "Y", "Z", "K", "M", "N")]
    assert all(controller[n] == "output" and plant[n] == "input" for n in tau)
    for n in ("current.speed", "current.direction"):
        assert mission[n] == "output" and plant[n] == "input"
    assert set(MISSION_OUTPUTS) == {n for n, c in mission.items() if c == "output"}


def objdump(dll: Path) -> str:
    exe = tool("x86_64-w64-mingw32-objdump", MINGW_HINT)
    return subprocess.run([exe, "-p", str(dll)], capture_output=True, text=True,
                          check=True).stdout


@pytest.mark.parametrize("model, version", CASES, ids=IDS)
def test_dll_links_statically_and_exports_the_fmi_functions(model, version, extracted):
    binaries = extracted(model, version) / "binaries"
    dump = objdump(binaries / PLATFORMS[version][1] / f"{IDENTIFIER[model]}.dll")
    imports = re.findall(r"DLL Name: (\S+)", dump)
    assert imports and all(n.lower().startswith(WINDOWS_SYSTEM_DLLS) for n in imports), imports
    table = dump.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
    names = re.findall(r"^\s*\[\s*\d+\]\s+(\S+)\s*$", table, re.M)
    expected = FMI2_CS_FUNCTIONS if version == "2.0" else FMI3_CS_FUNCTIONS
    assert sorted(names) == sorted(expected)


def linux_exports(so: Path) -> set[str]:
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True,
                         check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip()}


@pytest.mark.parametrize("model, version", CASES, ids=IDS)
def test_so_exports_exactly_the_fmi_functions(model, version, extracted):
    so = extracted(model, version) / "binaries" / PLATFORMS[version][0] / f"{IDENTIFIER[model]}.so"
    expected = FMI2_CS_FUNCTIONS if version == "2.0" else FMI3_CS_FUNCTIONS
    assert linux_exports(so) == expected


def outputs_of_a_run(folder: Path, model: str, version: str) -> np.ndarray:
    """A 2000-step run: the controller on random inputs (growing rules), the mission's triangle."""
    m = open_model(folder, version)
    try:
        assert start(m) == OK, m.messages_since(0)
        rng = np.random.default_rng(11)
        rows = []
        if model == "controller":
            block = m.block(CONTROLLER_INPUTS, CONTROLLER_REALS)
            for k in range(2000):
                block.set(rng.uniform(-1.0, 1.0, 30) * np.tile([2, 2, 2, 0.3, 0.3, 0.3], 5))
                assert m.do_step(k * 0.01, 0.01) == OK
                rows.append(block.get())
        else:
            block = m.block([], MISSION_OUTPUTS)
            for k in range(2000):
                assert m.do_step(k * 0.5, 0.5) == OK
                rows.append(block.get())
        return np.array(rows)
    finally:
        m.free()


@pytest.mark.slow
@pytest.mark.parametrize("model, version", [("controller", "2.0"), ("mission", "3.0")],
                         ids=["controller-fmi2", "mission-fmi3"])
def test_fmpy_compile_from_sources_gives_the_same_bits(model, version, extracted, tmp_path):
    source_fmu = tmp_path / f"{IDENTIFIER[model]}_sources.fmu"
    with zipfile.ZipFile(model_fmu(model, version)) as full, \
            zipfile.ZipFile(source_fmu, "w", zipfile.ZIP_DEFLATED) as out:
        for info in full.infolist():
            if not info.filename.startswith("binaries/"):
                out.writestr(info, full.read(info.filename))
    env = dict(os.environ)  # fmpy runs `cmake` from PATH
    env["PATH"] = os.pathsep.join([str(Path(cmake()).parent), env.get("PATH", "")])
    run([sys.executable, "-m", "fmpy.cli", "compile", str(source_fmu)], env=env)
    compiled = tmp_path / "compiled"
    extract(str(source_fmu), unzipdir=str(compiled))
    assert (compiled / "binaries" / PLATFORMS[version][0] / f"{IDENTIFIER[model]}.so").is_file()
    shipped = outputs_of_a_run(extracted(model, version), model, version)
    assert np.array_equal(outputs_of_a_run(compiled, model, version), shipped)


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_fmpy_simulate_fmu_runs_the_mission_and_the_controller(version):
    from fmpy import simulate_fmu

    from cosim.current import PaperCurrent
    from cosim.trajectories import make_trajectory

    result = simulate_fmu(str(model_fmu("mission", version)), output_interval=0.5,
                          start_values={"trajectory.kind": "rectangle", "trajectory.laps": 1},
                          output=MISSION_OUTPUTS)
    t = result["time"]
    assert t[-1] == pytest.approx(60.0) and len(t) == 121
    ref = make_trajectory("rectangle", laps=1).evaluate_many(t).reshape(len(t), 18)
    speed, direction = PaperCurrent().evaluate_many(t)
    want = np.column_stack([ref, speed, direction])
    got = np.column_stack([result[n] for n in MISSION_OUTPUTS])
    assert np.allclose(got, want, rtol=0, atol=1e-12)
    # the controller with String and Integer start values: PD on an idle input holds tau = 0
    out = simulate_fmu(str(model_fmu("controller", version)), stop_time=1.0,
                       start_values={"kind": "pd", "lam[1]": 0.2}, output=["tau.X", "n_rules"])
    assert np.all(out["tau.X"] == 0.0) and np.all(out["n_rules"] == 0)
