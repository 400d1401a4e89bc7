"""The FMI 3.0 twin AUV6DOF-fmi3.fmu: checked by independent tools and against the FMI 2.0 FMU.

- fmpy's validator and fmutool (FMU Manipulation Toolbox) accept it (the complete archive; what it
  holds is checked with the FMI 2.0 one's in ``test_fmu_archive.py`` and the files it names);
- its modelDescription.xml has the FMI 2.0 one's variables (names, value references, units,
  start values, causalities, variabilities, descriptions) as Float64/Boolean scalars plus the
  independent variable ``time``, the capabilities of the issue and the same DefaultExperiment;
- its binary exports exactly the 75 functions of fmi3Functions.h;
- fmpy's ``simulate_fmu`` runs it, Ecos (ecospy) co-simulates it, and both versions give
  bit-identical outputs on the same 60 s input schedule with changed parameters.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
from fmi3_harness import FMI3_CS_FUNCTIONS, Slave3
from fmi_harness import ETA0, INPUTS, NU0, OUTPUTS, Slave, run_open_loop
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu
from fmu_scenarios import N_STEPS, STEP_NS, scenario
from reference_model import VehicleParameters

ECOS_PROBE = Path(__file__).with_name("ecos_probe.py")


def _root(fmu: Path) -> ET.Element:
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def test_fmpy_validate_fmu_finds_no_problem(fmu3_file):
    assert validate_fmu(str(fmu3_file)) == []


def test_fmutool_check_is_clean(fmu3_file):
    exe = shutil.which("fmutool") or str(Path(sys.executable).with_name("fmutool"))
    proc = subprocess.run([exe, "-input", str(fmu3_file), "-check"], capture_output=True,
                          text=True, timeout=120)
    output = proc.stdout + proc.stderr
    print(output)
    assert proc.returncode == 0, output
    levels = [line.split("|", 1)[0].strip() for line in output.splitlines() if "|" in line]
    assert levels and set(levels) <= {"INFO", "DEBUG"}, output
    assert "compliant with FMI-3.0" in output
    assert "No semantic error against the FMI-3 standard" in output


def test_same_variables_as_the_fmi2_fmu(fmu_file, fmu3_file):
    v2 = {sv.get("name"): sv for sv in _root(fmu_file).iter("ScalarVariable")}
    root3 = _root(fmu3_file)
    v3 = {el.get("name"): el for el in root3.find("ModelVariables")}
    assert v3.pop("time").attrib == {
        "name": "time", "valueReference": "112", "description": "simulation time",
        "causality": "independent", "variability": "continuous", "unit": "s"}
    assert list(v3) == list(v2)
    for name, sv in v2.items():
        el, typed = v3[name], sv[0]
        assert el.tag == {"Real": "Float64", "Boolean": "Boolean"}[typed.tag], name
        for key in ("valueReference", "description", "causality", "variability", "initial"):
            assert el.get(key) == sv.get(key), (name, key)
        for key in ("unit", "displayUnit", "start"):
            assert el.get(key) == typed.get(key), (name, key)
    assert len([v for v in v2.values() if v.get("causality") == "parameter"]) == 86


def test_model_structure_capabilities_and_experiment(fmu_file, fmu3_file):
    root2, root3 = _root(fmu_file), _root(fmu3_file)
    assert root3.get("fmiVersion") == "3.0"
    token = root3.get("instantiationToken")
    uuid8 = r"\{[0-9a-f]{8}-[0-9a-f]{4}-8[0-9a-f]{3}-[89ab][0-9a-f]{3}-[0-9a-f]{12}\}"
    assert re.fullmatch(uuid8, token)
    assert token != root2.get("guid")
    cs = root3.find("CoSimulation").attrib
    for key, value in {"modelIdentifier": "AUV6DOF",
                       "canHandleVariableCommunicationStepSize": "true",
                       "canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
                       "hasEventMode": "false", "mightReturnEarlyFromDoStep": "false",
                       "providesIntermediateUpdate": "false",
                       "canReturnEarlyAfterIntermediateUpdate": "false"}.items():
        assert cs[key] == value, key
    assert root3.find("DefaultExperiment").attrib == root2.find("DefaultExperiment").attrib
    structure = root3.find("ModelStructure")
    outputs = [e.get("valueReference") for e in structure.findall("Output")]
    assert outputs == [str(vr) for vr in range(8, 26)]
    assert all(e.get("dependencies") == "" for e in structure.findall("Output"))
    initial = {e.get("valueReference"): e.get("dependencies")
               for e in structure.findall("InitialUnknown")}
    assert initial["8"] == "26" and initial["19"] == "37" and initial["20"] is None


def test_binary_exports_exactly_the_fmi3_functions(fmu3_dir):
    expected = FMI3_CS_FUNCTIONS
    so = Path(fmu3_dir, "binaries", "x86_64-linux", "AUV6DOF.so")
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True,
                         check=True).stdout
    symbols = {line.split()[2].split("@")[0]: line.split()[1] for line in out.splitlines()
               if len(line.split()) >= 3}
    assert set(symbols) == expected, sorted(set(symbols) ^ expected)
    assert set(symbols.values()) == {"T"}


def test_a_wrong_instantiation_token_is_refused(fmu3_dir):
    with Slave3(fmu3_dir) as slave:
        assert not slave.instantiate(guid="{00000000-0000-8000-8000-000000000000}")
        assert "instantiationToken" in slave.log[-1].message
        assert "different builds" in slave.log[-1].message


def test_fmpy_simulate_fmu_runs_it_like_the_fmi2_fmu(fmu_file, fmu3_file):
    start = {"tau.X": 800.0, "tau.N": 1500.0, "current.speed": 0.3, "munk": True, "m": 5600.0}
    r3 = simulate_fmu(str(fmu3_file), start_values=start, output=OUTPUTS, output_interval=0.05)
    r2 = simulate_fmu(str(fmu_file), start_values=start, output=OUTPUTS, output_interval=0.05)
    assert len(r3) == len(r2) == 1201 and r3["time"][-1] == 60.0
    for name in OUTPUTS:
        assert np.array_equal(r3[name], r2[name]), name
    assert r3["nu.u"][-1] > 0.1  # it moved


def _schedule(seed: int) -> list[tuple[float, list[float], float, float]]:
    """60 s of piecewise-constant tau, a turning current and varying step sizes."""
    rng = np.random.default_rng(seed)
    steps, t, tau = [], 0.0, np.zeros(6)
    while t < 60.0 - 1e-9:
        h = min(float(rng.choice([0.01, 0.02, 0.05, 0.07, 0.1])), 60.0 - t)
        if rng.random() < 0.05:
            tau = np.array([400, 0, 0, 0, 0, 1000.0]) + np.array([300, 300, 300, 100, 300, 800.0]) \
                * rng.standard_normal(6)
        steps.append((h, list(tau), 0.2 + 0.1 * np.sin(0.1 * t), 0.5 + 0.02 * t))
        t += h
    return steps


def test_both_versions_give_bit_identical_outputs_on_60_s(fmu_dir, fmu3_dir):
    params = VehicleParameters().with_(munk=True, W=53700.0, r_g=[0.03, -0.02, 0.061], h_max=0.02)
    values = dict(params.fmi_values())
    values.update(zip(ETA0, [5.0, -3.0, 4.0, 0.1, 0.05, 3.0], strict=True))
    values.update(zip(NU0, [1.2, 0.1, 0.0, 0.0, 0.0, 0.05], strict=True))
    steps = _schedule(8)
    with Slave(fmu_dir, "v2") as s2, Slave3(fmu3_dir, "v3") as s3:
        s2.initialize(values)
        s3.initialize(values)
        y2, y3 = run_open_loop(s2, steps), run_open_loop(s3, steps)
        assert abs(y3["t"][-1] - 60.0) < 1e-9 and len(steps) > 600
        for key in ("eta", "nu", "nu_dot"):
            assert np.array_equal(y2[key], y3[key]), key
        # the whole state too (the blobs differ only in their header: magic and token)
        assert s2.snapshot()[80:] == s3.snapshot()[80:]
    assert np.abs(y3["eta"][-1, :3] - y3["eta"][0, :3]).max() > 10.0


def test_ecos_co_simulates_it_like_fmpy(fmu3_file, fmu3_dir, tmp_path):
    values, steps = scenario()
    h = STEP_NS / 1e9
    spec = {"fmu": str(fmu3_file), "step": h, "initial": values, "outputs": OUTPUTS,
            "steps": [dict(zip(INPUTS, row, strict=True)) for row in steps]}
    spec_file = tmp_path / "ecos_spec.json"
    spec_file.write_text(json.dumps(spec))
    proc = subprocess.run([sys.executable, str(ECOS_PROBE), str(spec_file)], capture_output=True,
                          text=True, timeout=120, cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.strip().splitlines()
    result = json.loads(lines[-1])
    log = lines[:-1] + proc.stderr.splitlines()
    print("\n".join(log))
    assert [line for line in log if "error" in line.lower() or "warn" in line.lower()] == []
    with Slave3(fmu3_dir, "fmpy_for_ecos") as slave:
        slave.initialize(values)
        ours = run_open_loop(slave, [(h, row[:6], row[6], row[7]) for row in steps])
    rows = np.array(result["rows"])
    assert len(rows) == N_STEPS
    assert np.array_equal(rows, np.hstack([ours["eta"][1:], ours["nu"][1:], ours["nu_dot"]]))
