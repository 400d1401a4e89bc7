"""A foreign plant FMU whose parameter names differ too (issue 18, item 1).

The bundled FMU with every port and every mass-matrix parameter renamed by fmutool
(``r_g.x`` -> ``r_g_x``, ``I_o[1,1]`` -> ``I_o_1_1``, ...). Fully mapped in
``[plant.variables]`` it runs bit for bit like the bundled FMU and its step size is checked
against the same stability bound; with the parameters unmapped it runs with a one-line
warning that the bound was not checked; a mapping to a name the FMU lacks is refused.
"""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim import ScenarioError
from cosim.channels import INPUT_NAMES, bundled_outputs
from cosim.plant_spec import MASS_PARAMETERS, stability_limit
from cosim.run import run_scenario
from cosim.scenario import scenario_from_dict, scenario_to_toml

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = {"name": "foreign", "duration": 5.0, "h": 0.01,
            "trajectory": {"kind": "triangle", "geometry": {"side": 600.0}},
            "controller": {"kind": "adaptive"}}


def _fmi(name: str) -> str:
    return name.replace(".", "_").replace("[", "_").replace("]", "").replace(",", "_")


@pytest.fixture(scope="module")
def foreign(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    from cosim import fmu_path

    d = tmp_path_factory.mktemp("foreign")
    exe = shutil.which("fmutool") or str(Path(sys.executable).with_name("fmutool"))
    names = {n: "port_" + _fmi(n) for n in INPUT_NAMES + bundled_outputs()}
    names |= {n: _fmi(n) for n in MASS_PARAMETERS if _fmi(n) != n}
    table = d / "names.csv"
    with table.open("w", newline="") as f:
        csv.writer(f, delimiter=";", lineterminator="\n").writerows(names.items())
    out = d / "AUV6DOF_foreign.fmu"
    r = subprocess.run([exe, "-input", str(fmu_path()), "-rename-from-csv", str(table),
                        "-output", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and out.is_file(), r.stdout + r.stderr
    return out, names


def test_fully_mapped_it_runs_bit_for_bit_and_the_bound_is_checked(
        foreign: tuple[Path, dict[str, str]]) -> None:
    fmu, names = foreign
    mapped = scenario_from_dict({**SCENARIO, "plant": {"fmu": str(fmu), "variables": names}})
    same = scenario_from_dict(SCENARIO)
    assert stability_limit(mapped.controller, mapped.plant) == stability_limit(
        same.controller, same.plant)
    a, b = run_scenario(same), run_scenario(mapped)
    assert b.status == a.status == "completed"
    for topic in a.data.signals:
        assert np.array_equal(a.data.signals[topic], b.data.signals[topic]), topic
    # a parameter set under the FMU's name reaches the bound as the toolchain's name would
    heavy_b = {**SCENARIO, "plant": {"fmu": str(fmu), "variables": names,
                                     "parameters": {"I_o_1_1": 1000.0, "M_A_4_4": 500.0}}}
    with pytest.raises(ScenarioError, match=r"^h: .* on this vehicle"):
        scenario_from_dict(heavy_b)
    with pytest.raises(ScenarioError, match=r"^h: .* on this vehicle"):
        scenario_from_dict({**SCENARIO, "plant": {"parameters": {"I_o[1,1]": 1000.0,
                                                                 "M_A[4,4]": 500.0}}})


def test_unmapped_parameters_run_with_a_warning(
        foreign: tuple[Path, dict[str, str]], tmp_path: Path) -> None:
    fmu, names = foreign
    ports = {k: v for k, v in names.items() if k not in MASS_PARAMETERS}
    scenario = scenario_from_dict({**SCENARIO, "duration": 1.0,
                                   "plant": {"fmu": str(fmu), "variables": ports}})
    path = tmp_path / "s.toml"
    path.write_text(scenario_to_toml(scenario))
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(path)],
                       capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert r.returncode == 0, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("auv-cosim: warning: h = 0.01 s was not "
                                                   "checked against the controller's stability")
    assert "r_g.x" in lines[0] or "m," in lines[0]


def test_a_mapping_to_a_missing_parameter_is_refused(
        foreign: tuple[Path, dict[str, str]]) -> None:
    fmu, names = foreign
    with pytest.raises(ScenarioError, match=r"^plant.variables.r_g.x: no variable 'r_gx'"):
        scenario_from_dict({**SCENARIO, "plant": {"fmu": str(fmu),
                                                  "variables": {**names, "r_g.x": "r_gx"}}})
