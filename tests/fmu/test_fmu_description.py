"""modelDescription.xml and the binary against plant.md section 3, and two independent checkers."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from fmi_harness import ETA, ETA0, FMI2_CS_FUNCTIONS, NU, NU0, NU_DOT, TAU, Slave
from fmpy.validation import validate_fmu
from native_build import PLATFORM_BINARIES
from reference_model import VehicleParameters


def expected_variables() -> dict[str, tuple[str, str, str | None]]:
    """name -> (causality, variability, unit) of plant.md section 3 (unit None for Booleans)."""
    lin, ang = ("m", "m", "m"), ("rad", "rad", "rad")
    out: dict[str, tuple[str, str, str | None]] = {}
    for name, unit in zip(TAU, ("N", "N", "N", "N.m", "N.m", "N.m"), strict=True):
        out[name] = ("input", "continuous", unit)
    out["current.speed"] = ("input", "continuous", "m/s")
    out["current.direction"] = ("input", "continuous", "rad")
    units = {
        "eta": lin + ang, "nu": ("m/s",) * 3 + ("rad/s",) * 3,
        "nu_dot": ("m/s2",) * 3 + ("rad/s2",) * 3,
    }
    for names, key in ((ETA, "eta"), (NU, "nu"), (NU_DOT, "nu_dot")):
        for name, unit in zip(names, units[key], strict=True):
            out[name] = ("output", "continuous", unit)
    for names, key in ((ETA0, "eta"), (NU0, "nu")):
        for name, unit in zip(names, units[key], strict=True):
            out[name] = ("parameter", "fixed", unit)
    out["m"] = ("parameter", "fixed", "kg")
    out["W"] = ("parameter", "fixed", "N")
    out["B"] = ("parameter", "fixed", "N")
    for point in ("r_g", "r_b"):
        for axis in "xyz":
            out[f"{point}.{axis}"] = ("parameter", "fixed", "m")
    for i in range(1, 4):
        for j in range(1, 4):
            out[f"I_o[{i},{j}]"] = ("parameter", "fixed", "kg.m2")
    for i in range(1, 7):
        for j in range(1, 7):
            unit = "kg" if i <= 3 and j <= 3 else "kg.m2" if i > 3 and j > 3 else "kg.m"
            out[f"M_A[{i},{j}]"] = ("parameter", "fixed", unit)
    for i in range(1, 7):
        out[f"D_0[{i}]"] = ("parameter", "fixed", "kg/s" if i <= 3 else "kg.m2/s")
        out[f"D_U[{i}]"] = ("parameter", "fixed", "kg/m" if i <= 3 else "kg.m")
        out[f"D_Q[{i}]"] = ("parameter", "fixed", "kg/m" if i <= 3 else "kg.m2")
    out["munk"] = ("parameter", "fixed", None)
    out["h_max"] = ("parameter", "fixed", "s")
    return out


@pytest.fixture(scope="module")
def xml_root(fmu_dir: Path) -> ET.Element:
    return ET.parse(fmu_dir / "modelDescription.xml").getroot()


def test_fmpy_validate_fmu_finds_no_problem(fmu_file):
    problems = validate_fmu(str(fmu_file))
    assert problems == []


def test_fmutool_check_is_clean(fmu_file):
    exe = shutil.which("fmutool") or str(Path(sys.executable).with_name("fmutool"))
    proc = subprocess.run([exe, "-input", str(fmu_file), "-check"], capture_output=True,
                          text=True, timeout=120)
    output = proc.stdout + proc.stderr
    print(output)
    assert proc.returncode == 0, output
    # Lines are "LEVEL    | message"; a clean check has only INFO lines.
    levels = [line.split("|", 1)[0].strip() for line in output.splitlines() if "|" in line]
    assert levels and set(levels) <= {"INFO", "DEBUG"}, output
    assert "No semantic error" in output
    assert "compliant with FMI-2.0" in output


def test_variables_match_the_contract(xml_root):
    assert xml_root.get("fmiVersion") == "2.0"
    assert xml_root.get("modelName")
    assert xml_root.get("variableNamingConvention") == "structured"
    units = {u.get("name") for u in xml_root.iter("Unit")}
    expected = expected_variables()
    found = {}
    for sv in xml_root.find("ModelVariables"):
        name = sv.get("name")
        assert sv.get("description"), f"{name} has no description"
        typed = sv[0]
        unit = typed.get("unit") if typed.tag == "Real" else None
        if typed.tag == "Real":
            assert unit in units, f"{name}: unit {unit!r} not in UnitDefinitions"
        else:
            assert name == "munk" and typed.tag == "Boolean", f"{name} is a {typed.tag}"
        found[name] = (sv.get("causality", "local"), sv.get("variability", "continuous"), unit)
        if sv.get("causality") == "input":
            assert float(typed.get("start")) == 0.0, f"input {name} must start at 0"
    assert "time" not in found
    assert set(found) == set(expected), (
        f"missing {sorted(set(expected) - set(found))}, extra {sorted(set(found) - set(expected))}")
    wrong = {n: (found[n], expected[n]) for n in expected if found[n] != expected[n]}
    assert wrong == {}
    direction = next(sv for sv in xml_root.find("ModelVariables")
                     if sv.get("name") == "current.direction")
    assert direction[0].get("displayUnit") == "deg"
    assert any(d.get("name") == "deg" for d in xml_root.iter("DisplayUnit"))
    refs = [int(sv.get("valueReference")) for sv in xml_root.find("ModelVariables")]
    assert len(refs) == len(set(refs)), "value references are not unique"


def test_parameter_start_values_are_the_default_vehicle(xml_root):
    start = {}
    for sv in xml_root.find("ModelVariables"):
        start[sv.get("name")] = sv[0].get("start")
    for name, value in VehicleParameters().fmi_values().items():
        assert start[name] is not None, f"{name} has no start value"
        if isinstance(value, bool):
            assert start[name] in (("true", "1") if value else ("false", "0")), name
        else:
            assert math.isclose(float(start[name]), value, rel_tol=1e-12, abs_tol=0.0), name
    for name in ETA0 + NU0:
        assert math.isfinite(float(start[name]))


def test_outputs_depend_on_no_input(xml_root):
    variables = list(xml_root.find("ModelVariables"))
    index_of = {sv.get("name"): k + 1 for k, sv in enumerate(variables)}  # 1-based indices
    outputs = xml_root.find("ModelStructure").find("Outputs")
    listed = {int(u.get("index")): u for u in outputs}
    wanted = {index_of[n] for n in ETA + NU + NU_DOT}
    assert set(listed) == wanted
    for index, unknown in listed.items():
        assert unknown.get("dependencies") == "", f"output #{index} dependencies"


def test_capabilities_and_default_experiment(xml_root, fmu_dir):
    cs = xml_root.find("CoSimulation")
    assert cs is not None and xml_root.find("ModelExchange") is None
    assert cs.get("modelIdentifier") == "AUV6DOF"
    for flag in ("canHandleVariableCommunicationStepSize", "canGetAndSetFMUstate",
                 "canSerializeFMUstate", "canNotUseMemoryManagementFunctions"):
        assert cs.get(flag) == "true", flag
    assert cs.get("canBeInstantiatedOnlyOncePerProcess") in (None, "false")
    assert cs.get("needsExecutionTool") in (None, "false")
    experiment = xml_root.find("DefaultExperiment")
    assert experiment is not None
    assert float(experiment.get("stopTime")) > float(experiment.get("startTime", "0"))
    for platform, binary in PLATFORM_BINARIES.items():
        assert (fmu_dir / "binaries" / platform / binary).is_file(), f"binaries/{platform}"


def test_linux64_binary_exports_exactly_the_34_fmi2_functions(fmu_dir):
    # the win64 DLL's exports and imports: test_fmu_win64.py
    nm = shutil.which("nm")
    assert nm, "binutils nm is needed for this check"
    lib = fmu_dir / "binaries" / "linux64" / PLATFORM_BINARIES["linux64"]
    out = subprocess.run([nm, "-D", "--defined-only", str(lib)], capture_output=True, text=True,
                         check=True).stdout
    symbols = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3:
            symbols[parts[2].split("@")[0]] = parts[1]
    assert set(symbols) == FMI2_CS_FUNCTIONS, (
        f"extra {sorted(set(symbols) - FMI2_CS_FUNCTIONS)}, "
        f"missing {sorted(FMI2_CS_FUNCTIONS - set(symbols))}")
    assert all(kind == "T" for kind in symbols.values()), symbols


def test_guid_of_the_xml_is_accepted(fmu_dir):
    # The refusal of a wrong GUID is one of the bad calls (test_fmu_bad_calls.py).
    with Slave(fmu_dir, "guid_ok") as slave:
        assert slave.instantiate()
        assert slave.fmu.fmi2GetVersion() == b"2.0"
        assert slave.fmu.fmi2GetTypesPlatform() == b"default"
