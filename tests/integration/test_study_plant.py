"""The [plant] table: parameters, a foreign-named FMU (renamed with fmutool), verify; the
parameters and the variable mapping on the FMI 2.0 and on the FMI 3.0 FMU."""

from __future__ import annotations

import csv
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim import ScenarioError
from cosim.channels import INPUT_NAMES, bundled_outputs
from cosim.recording import read_run
from cosim.run import run_scenario
from cosim.scenario import load_scenario, scenario_from_dict, scenario_to_toml
from cosim.verify import verify_run

SCENARIO = {
    "name": "plant",
    "duration": 20.0,
    "trajectory": {"kind": "rectangle", "radius": 10.0,
                   "geometry": {"length": 200.0, "width": 100.0}},
    "controller": {"kind": "adaptive"},
}


def with_plant(**plant) -> dict:
    return {**SCENARIO, "plant": plant}


@pytest.fixture(scope="module", params=["2.0", "3.0"], ids=["fmi2", "fmi3"])
def renamed_fmu(request, tmp_path_factory, fmu_file: Path) -> tuple[Path, dict[str, str]]:
    """The FMU of either FMI version with every input and output port renamed by fmutool."""
    from cosim import fmu_path

    fmu_file = fmu_path(request.param)
    d = tmp_path_factory.mktemp("renamed")
    exe = shutil.which("fmutool") or str(Path(sys.executable).with_name("fmutool"))
    names = {n: "port_" + n.replace(".", "_") for n in INPUT_NAMES + bundled_outputs()}
    table = d / "names.csv"
    with table.open("w", newline="") as f:
        w = csv.writer(f, delimiter=";", lineterminator="\n")
        for old, new in names.items():
            w.writerow([old, new])
    out = d / "AUV6DOF_renamed.fmu"
    r = subprocess.run([exe, "-input", str(fmu_file), "-rename-from-csv", str(table),
                        "-output", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and out.is_file(), r.stdout + r.stderr
    return out, names


def test_parameters_reach_the_fmu_and_verify_redrives_them(fmu_file: Path,
                                                           tmp_path: Path) -> None:
    default = run_scenario(scenario_from_dict(SCENARIO))
    heavy = scenario_from_dict(with_plant(parameters={"m": 7000.0, "I_o[3,3]": 14000.0,
                                                      "r_g.x": 0.05}))
    res = run_scenario(heavy, out=tmp_path / "heavy.mcap")
    assert res.status == "completed"
    assert not np.array_equal(res.data.signals["/auv/state"], default.data.signals["/auv/state"])
    back = read_run(tmp_path / "heavy.mcap")
    assert '"m": 7000.0' in back.metadata["plant"]["parameters"]
    assert "[plant.parameters]" in back.metadata["scenario"]["toml"]
    v = verify_run(back)
    assert v.max_deviation == 0.0 and v.same_fmu is True
    # without the recorded parameters the re-driven motion would not match
    back.metadata["plant"]["parameters"] = "{}"
    assert verify_run(back).max_deviation > 1e-6


def test_parameters_reach_the_fmi3_fmu_by_their_fmi_type(tmp_path: Path) -> None:
    """Float64 (fmi3SetFloat64) and Boolean (fmi3SetBoolean) parameters of the FMI 3.0 FMU act as
    the FMI 2.0 FMU's Real and Boolean ones: the same run bit for bit, and verify re-drives it."""
    from cosim import fmu_path

    parameters = {"m": 7000.0, "I_o[3,3]": 14000.0, "munk": True}
    runs = {}
    for version in ("2.0", "3.0"):
        scenario = scenario_from_dict(with_plant(fmu=str(fmu_path(version)),
                                                 parameters=parameters))
        runs[version] = run_scenario(scenario, out=tmp_path / f"heavy_{version}.mcap")
    default = run_scenario(scenario_from_dict(SCENARIO), fmu="3.0")
    munk = run_scenario(scenario_from_dict(with_plant(fmu=str(fmu_path("3.0")),
                                                      parameters={"munk": True})))
    state = "/auv/state"
    for topic in runs["2.0"].data.signals:
        assert np.array_equal(runs["2.0"].data.signals[topic], runs["3.0"].data.signals[topic])
    assert not np.array_equal(runs["3.0"].data.signals[state], default.data.signals[state])
    assert not np.array_equal(munk.data.signals[state], default.data.signals[state])
    back = read_run(tmp_path / "heavy_3.0.mcap")
    assert back.metadata["fmu"]["fmi_version"] == "3.0"
    v = verify_run(back)
    assert v.max_deviation == 0.0 and v.same_fmu is True


def test_the_stability_check_uses_the_scenarios_vehicle(fmu_file: Path) -> None:
    scenario_from_dict(SCENARIO)  # h = 0.01 s is fine on the default vehicle
    light_roll = {"I_o[1,1]": 1000.0, "M_A[4,4]": 500.0}
    with pytest.raises(ScenarioError, match=r"^h: .* on this vehicle"):
        scenario_from_dict(with_plant(parameters=light_roll))
    scenario_from_dict({**with_plant(parameters=light_roll), "h": 0.005})


@pytest.mark.parametrize(("plant", "message"), [
    ({"parameters": {"mas": 1.0}},
     "plant.parameters.mas: no parameter 'mas' in AUV6DOF.fmu (did you mean 'm'?)"),
    ({"parameters": {"eta.x": 1.0}}, "plant.parameters.eta.x: 'eta.x' in AUV6DOF.fmu is a "
                                     "continuous output"),
    ({"parameters": {"munk": 1}}, "plant.parameters.munk: expected true or false"),
    ({"parameters": {"m": "heavy"}}, "plant.parameters.m: expected a number"),
    ({"variables": {"tau.X": "Fx"}}, "plant.variables.tau.X: no variable 'Fx' in AUV6DOF.fmu"),
    ({"variables": {"tau.X": "eta.y"}}, "plant.variables.tau.X: 'eta.y' in AUV6DOF.fmu is a "
                                        "Real output; tau.X needs a Real input"),
    ({"variables": {"thrust": "tau.X"}}, "plant.variables.thrust: not a signal"),
    ({"fmu": "missing.fmu"}, "plant.fmu: file"),
    ({"colour": "red"}, "plant.colour: unknown key"),
])
def test_bad_plant_tables_name_the_key(fmu_file: Path, plant: dict, message: str) -> None:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(with_plant(**plant))
    assert str(info.value).startswith(message), str(info.value)
    assert "\n" not in str(info.value)


def test_a_foreign_named_fmu_mapped_in_plant_variables_runs_identically(
        renamed_fmu: tuple[Path, dict[str, str]], tmp_path: Path) -> None:
    fmu, names = renamed_fmu
    # a foreign FMU without the mapping is refused, naming the signal to map
    with pytest.raises(ScenarioError, match=r"^plant.variables.eta.x: AUV6DOF_renamed.fmu has "
                                            r"no variable 'eta.x': map it"):
        scenario_from_dict(with_plant(fmu=str(fmu)))
    # a scenario file with a relative fmu path, mapping every port
    (tmp_path / "plants").mkdir()
    shutil.copyfile(fmu, tmp_path / "plants" / fmu.name)
    text = scenario_to_toml(scenario_from_dict(SCENARIO)) + "\n[plant]\nfmu = \"plants/" + \
        fmu.name + "\"\n[plant.variables]\n" + "".join(f'"{k}" = "{v}"\n'
                                                      for k, v in names.items())
    (tmp_path / "s.toml").write_text(text)
    foreign = load_scenario(tmp_path / "s.toml")
    assert foreign.plant.fmu == str((tmp_path / "plants" / fmu.name).resolve())
    a = run_scenario(scenario_from_dict(SCENARIO))
    b = run_scenario(foreign, out=tmp_path / "foreign.mcap")
    assert b.status == "completed"
    for topic in a.data.signals:
        assert np.array_equal(a.data.signals[topic], b.data.signals[topic]), topic
    v = verify_run(read_run(tmp_path / "foreign.mcap"))
    assert v.max_deviation == 0.0 and v.same_fmu is True
    # the scenario written back reads back the same
    assert load_scenario_text(scenario_to_toml(foreign), tmp_path) == foreign


def load_scenario_text(text: str, d: Path):
    p = d / "again.toml"
    p.write_text(text)
    return load_scenario(p)


def test_paper_record_main_records_only_the_two_tables(tmp_path: Path) -> None:
    from cosim.paper import paper_tasks, recorded_samples
    from cosim.recording.size import ESTIMATED_BYTES_PER_SAMPLE, estimated_bytes

    _, _, _, every = paper_tasks(tmp_path, record="all")
    _, _, _, main = paper_tasks(tmp_path, record="main")
    _, _, _, none = paper_tasks(tmp_path, record="none")
    kept = {t.run_id for t in main if t.out and t.record == "all"}
    assert len(kept) == 16 and not any("no_learning" in k or "tuned" in k for k in kept)
    assert recorded_samples(none) == 0
    assert 0 < recorded_samples(main) < recorded_samples(every)
    # the paper's 24 table runs at h = 0.01 s: about 2.7 GB at today's bytes per sample
    assert estimated_bytes(recorded_samples(every)) == (recorded_samples(every)
                                                        * ESTIMATED_BYTES_PER_SAMPLE)


def test_the_bundled_fmus_declared_min_refuses_a_negative_mass() -> None:
    # modelDescription.xml declares min="0" for m (fmu_src/README.md, Variables), so a scenario
    # with m = -7000 kg is refused on load, naming the bound, before any FMU is instantiated
    with pytest.raises(ScenarioError, match=r"^plant.parameters.m: must be >= 0 \(min of 'm' in "):
        scenario_from_dict(with_plant(parameters={"m": -7000.0}))


def test_min_and_max_of_the_model_description_bound_a_parameter(fmu_file: Path,
                                                                tmp_path: Path) -> None:
    import re
    import zipfile

    # a copy of the FMU whose modelDescription.xml bounds m to [4000, 8000] kg
    bounded = tmp_path / "bounded.fmu"
    with zipfile.ZipFile(fmu_file) as src, zipfile.ZipFile(bounded, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                text, n = re.subn(r'(name="m"[^>]*>\s*<Real unit="kg")(?: min="[^"]*")?',
                                  r'\1 min="4000" max="8000"', data.decode())
                assert n == 1
                data = text.encode()
            dst.writestr(item, data)
    scenario_from_dict(with_plant(fmu=str(bounded), parameters={"m": 7000.0}))
    for value, bound in ((3000.0, ">= 4000"), (9000.0, "<= 8000")):
        with pytest.raises(ScenarioError, match=rf"^plant.parameters.m: must be {bound} "
                                                r"\((min|max) of 'm' in bounded.fmu\)"):
            scenario_from_dict(with_plant(fmu=str(bounded), parameters={"m": value}))
