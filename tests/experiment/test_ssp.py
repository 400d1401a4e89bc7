"""``auv-cosim export-ssp``: the SSP 1.0 package, checked by the standard's schema and run by
two SSP importers that were not written here.

- ``SystemStructure.ssd`` is valid against the SSP 1.0 XSDs of the Modelica Association's SSP
  project (the copy inside the fmpy wheel, ``fmpy/ssp/schema``), for FMI 2.0 and 3.0 packages;
  it holds the three FMUs, connects every input of the loop by name, and binds the scenario's
  values as exact doubles.
- OSP libcosim (libcosimpy, in a subprocess: it crashes on some load errors) loads the package
  with ``CosimExecution.from_ssp_file`` both with a step size passed and without one (then it
  reads the package's ``osp:FixedStepAlgorithm`` annotation), runs it to the stop time, and
  agrees with our master's ``coupling = "jacobi"`` run of the three FMUs to 1e-9 over the run.
- Ecos (ecospy) runs the same package with its parameter set and agrees as well.
- Bad input exits 2 in one line.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
import xmlschema

from cosim.export_ssp import PARAMETER_SET, connections, export_ssp
from cosim.run import run_scenario
from cosim.scenario import ModelsSpec, load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "results" / "scenarios"
HERE = Path(__file__).resolve().parent
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
ETA = ("x", "y", "z", "phi", "theta", "psi")
SECONDS = 20.0  # 2000 steps: a corner's first rule is grown in them


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIOS / "triangle_adaptive.toml", duration=SECONDS)


@pytest.fixture(scope="module")
def package(scenario, tmp_path_factory) -> Path:
    return export_ssp(scenario, tmp_path_factory.mktemp("ssp") / "triangle.ssp")


@pytest.fixture(scope="module")
def jacobi_run(scenario):
    res = run_scenario(scenario.replace(coupling="jacobi",
                                        models=ModelsSpec(controller="fmu", mission="fmu")))
    assert res.status == "completed"
    return res


def ssd_schema() -> xmlschema.XMLSchema:
    return xmlschema.XMLSchema(str(Path(fmpy.__file__).parent / "ssp" / "schema"
                                   / "SystemStructureDescription.xsd"))


@pytest.mark.parametrize("fmi", ["2.0", "3.0"])
def test_the_package_is_valid_ssp_1_0(scenario, tmp_path, fmi):
    import xml.etree.ElementTree as ET

    from cosim import fmu_path

    path = export_ssp(scenario, tmp_path / "x.ssp", fmi)
    with zipfile.ZipFile(path) as z:
        names = sorted(z.namelist())
        xml = z.read("SystemStructure.ssd")
        plant_bytes = z.read(names[1])
    suffix = "" if fmi == "2.0" else "-fmi3"
    assert names == ["SystemStructure.ssd", f"resources/AUV6DOF{suffix}.fmu",
                     f"resources/AUVController{suffix}.fmu", f"resources/AUVMission{suffix}.fmu"]
    assert plant_bytes == fmu_path(fmi).read_bytes()
    schema = ssd_schema()
    errors = list(schema.iter_errors(xml.decode()))
    assert errors == [], errors[:3]
    root = ET.fromstring(xml)
    comps = {c.get("name"): c for c in root.iter(f"{SSD}Component")}
    assert set(comps) == {"plant", "controller", "mission"}
    wires = [(w.get("startElement"), w.get("startConnector"), w.get("endElement"),
              w.get("endConnector")) for w in root.iter(f"{SSD}Connection")]
    assert wires == connections() and len(wires) == 12 + 18 + 6 + 2
    # every controller and plant input is driven by exactly one connection
    ends = [(e, c) for _, _, e, c in wires]
    assert len(set(ends)) == len(ends)
    # the bound values read back as the scenario's doubles
    values = {}
    for comp, element in comps.items():
        for pset in element.iter(f"{SSV}ParameterSet"):
            assert pset.get("name") == PARAMETER_SET
            for p in pset.iter(f"{SSV}Parameter"):
                (typed,) = list(p)
                values[(comp, p.get("name"))] = (typed.tag.removeprefix(SSV), typed.get("value"))
    eta0, nu0 = scenario.trajectory.build().start_state()
    assert [float(values[("plant", f"eta0.{n}")][1]) for n in ETA] == eta0.tolist()
    assert float(values[("plant", "nu0.u")][1]) == nu0[0]
    assert values[("controller", "kind")] == ("String", "adaptive")
    assert values[("mission", "trajectory.kind")] == ("String", "triangle")
    assert float(values[("mission", "trajectory.speed")][1]) == scenario.trajectory.speed
    experiment = root.find(f"{SSD}DefaultExperiment")
    assert float(experiment.get("stopTime")) == SECONDS
    step = experiment.find(".//{http://opensimulationplatform.com/SSP/OSPAnnotations}"
                           "FixedStepAlgorithm")
    assert float(step.get("baseStepSize")) == scenario.h


def libcosim(package: Path, step_ns: int, n_steps: int, cwd: Path) -> dict:
    proc = subprocess.run([sys.executable, str(HERE / "ssp_libcosim_probe.py"), str(package),
                           str(step_ns), str(n_steps)], capture_output=True, text=True,
                          timeout=300, cwd=str(cwd))
    assert proc.returncode == 0, f"libcosim died ({proc.returncode}):\n{proc.stderr[-3000:]}"
    assert "error" not in proc.stderr.lower(), proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def assert_agrees(eta: np.ndarray, res) -> float:
    """The importer's eta after each step against our samples 1..n (1e-9 relative)."""
    ours = np.column_stack([res.data.column("/auv/state", n) for n in ETA])[1:]
    assert eta.shape == ours.shape
    worst = float(np.max(np.abs(eta - ours) / np.maximum(1.0, np.abs(ours))))
    print(f"largest |delta eta| {np.max(np.abs(eta - ours)):.3g}, relative {worst:.3g}")
    assert worst < 1e-9
    return worst


@pytest.mark.parametrize("how", ["step_size", "annotation"])
def test_libcosim_runs_the_package_as_our_jacobi_master(package, scenario, jacobi_run, tmp_path,
                                                        how):
    n = scenario.n_steps
    step_ns = round(scenario.h * 1e9) if how == "step_size" else 0
    out = libcosim(package, step_ns, n, tmp_path)
    assert out["error_code"] == 0
    assert out["time_ns"] == round(SECONDS * 1e9)  # to the end
    assert out["components"] == ["controller", "mission", "plant"]
    assert out["n_rules"] == jacobi_run.metrics.final_rules >= 1
    assert_agrees(np.array(out["eta"]), jacobi_run)
    # and it is not our default (Gauss-Seidel) order: that one differs by far more
    gauss = run_scenario(scenario)
    ours = np.column_stack([gauss.data.column("/auv/state", n) for n in ETA])[1:]
    assert np.max(np.abs(np.array(out["eta"]) - ours)) > 1e-6


ECOS = """
import json, sys
from ecospy import EcosLib, EcosSimulation
EcosLib.set_log_level("warn")
rows = []
with EcosSimulation(ssp_path=sys.argv[1], step_size=float(sys.argv[2])) as sim:
    sim.init(parameter_set=sys.argv[4])
    for _ in range(int(sys.argv[3])):
        sim.step()
        rows.append([sim.get_real(f"plant::eta.{n}")
                     for n in ("x", "y", "z", "phi", "theta", "psi")])
    print(json.dumps({"eta": rows, "n_rules": sim.get_integer("controller::n_rules"),
                      "t": sim.get_time()}))
"""


def test_ecos_runs_the_package_too(package, scenario, jacobi_run, tmp_path):
    proc = subprocess.run([sys.executable, "-c", ECOS, str(package), repr(scenario.h),
                           str(scenario.n_steps), PARAMETER_SET], capture_output=True, text=True,
                          timeout=300, cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["t"] == pytest.approx(SECONDS, abs=1e-9)
    assert out["n_rules"] == jacobi_run.metrics.final_rules
    assert_agrees(np.array(out["eta"]), jacobi_run)


def test_cli_export_ssp(tmp_path):
    out = tmp_path / "rect.ssp"
    ok = subprocess.run([sys.executable, "-m", "cosim.cli", "export-ssp",
                         str(SCENARIOS / "rectangle_pd.toml"), "--out", str(out)],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert zipfile.ZipFile(out).testzip() is None
    xml = zipfile.ZipFile(out).read("SystemStructure.ssd").decode()
    assert list(ssd_schema().iter_errors(xml)) == []
    for args, needle in ((["--out", str(tmp_path / "x.zip")], "--out"),
                         (["--out", str(tmp_path / "y.ssp"), "--duration", "-1"], "duration")):
        bad = subprocess.run([sys.executable, "-m", "cosim.cli", "export-ssp",
                              str(SCENARIOS / "rectangle_pd.toml"), *args],
                             capture_output=True, text=True, timeout=120)
        assert bad.returncode == 2 and needle in bad.stderr
        assert len(bad.stderr.strip().splitlines()) == 1 and "Traceback" not in bad.stderr
    missing = subprocess.run([sys.executable, "-m", "cosim.cli", "export-ssp",
                              str(tmp_path / "none.toml"), "--out", str(tmp_path / "z.ssp")],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and "not found" in missing.stderr


def test_the_readme_libcosim_example_runs(tmp_path):
    import re

    readme = (SCENARIOS.parents[1] / "README.md").read_text(encoding="utf-8")
    (code,) = [b for b in re.findall(r"```python\n(.*?)```", readme, flags=re.S)
               if "from_ssp_file" in b]
    ok = subprocess.run([sys.executable, "-m", "cosim.cli", "export-ssp",
                         str(SCENARIOS / "triangle_adaptive.toml"), "--out",
                         str(tmp_path / "triangle.ssp"), "--duration", "20"],
                        capture_output=True, text=True, timeout=120, cwd=SCENARIOS.parents[1])
    assert ok.returncode == 0, ok.stderr
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (line,) = [ln for ln in proc.stdout.splitlines() if re.match(r"\[-?\d", ln)]
    x, y = json.loads(line)
    assert math.isfinite(x) and math.isfinite(y) and x > 80.0  # on the triangle's first leg
