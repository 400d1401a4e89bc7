"""The plant's outputs are read from its modelDescription.xml and recorded, with no Python edit.

By construction: a copy of the bundled FMU whose model description declares one more output
(``sensor.depth``, an alias of ``eta.z``'s value reference, so the binary serves it) runs,
records the new field in memory and in MCAP, in the general and the compiled loop alike, and
``replay --verify`` re-drives it. Nothing in ``cosim`` names the new output. (FMI 2.0 only:
FMI 3.0 forbids two variables with one value reference, so its XML cannot be widened this
way; both versions' outputs go through the same ``cosim.channels.output_signals``.)
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim import fmu_path
from cosim.channels import STATE_TOPIC, bundled_outputs
from cosim.plant_fmu import PlantFMU
from cosim.recording import read_run
from cosim.run import run_scenario
from cosim.scenario import scenario_from_dict
from cosim.verify import verify_run

NEW = "sensor.depth"


def _add_output(xml: str) -> str:
    """Declare NEW as one more output with eta.z's value reference (the FMU serves it)."""
    n = len(re.findall(r"<ScalarVariable\b", xml)) + 1
    var = (f'<ScalarVariable name="{NEW}" valueReference="10" causality="output" '
           'variability="continuous" initial="calculated"><Real unit="m"/></ScalarVariable>\n')
    xml = xml.replace("</ModelVariables>", var + "</ModelVariables>")
    xml = xml.replace("</Outputs>", f'<Unknown index="{n}" dependencies=""/>\n</Outputs>')
    return xml.replace("</InitialUnknowns>", f'<Unknown index="{n}"/>\n</InitialUnknowns>')


@pytest.fixture(scope="module")
def wider_fmu(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("outputs") / "AUV6DOF_wider.fmu"
    with zipfile.ZipFile(fmu_path()) as zin, \
            zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                data = _add_output(data.decode("utf-8")).encode("utf-8")
            zout.writestr(item, data)
    return out


def test_the_plant_reads_every_output_its_model_description_declares(wider_fmu: Path) -> None:
    with PlantFMU(wider_fmu) as plant:
        assert plant.output_names == bundled_outputs() + (NEW,)
        assert plant.outputs.shape == (len(bundled_outputs()) + 1,)
    with PlantFMU(fmu_path()) as plant:
        assert plant.output_names == bundled_outputs()


def test_one_more_output_is_recorded_in_both_loops_and_verifies(wider_fmu: Path,
                                                               tmp_path: Path) -> None:
    scenario = scenario_from_dict({
        "name": "wider", "duration": 30.0,
        "trajectory": {"kind": "triangle", "geometry": {"side": 150.0}, "radius": 10.0},
        "plant": {"fmu": str(wider_fmu)},
    })
    runs = {c: run_scenario(scenario, out=tmp_path / f"{c}.mcap", compiled=c)
            for c in (False, True)}
    assert runs[True].compiled_samples > 0 and runs[False].compiled_samples == 0
    for res in runs.values():
        assert res.status == "completed"
        fields = res.data.fields[STATE_TOPIC]
        assert fields[-1] == NEW and len(fields) == len(bundled_outputs()) + 1
        depth = res.data.column(STATE_TOPIC, NEW)
        np.testing.assert_array_equal(depth, res.data.column(STATE_TOPIC, "z"))
        assert np.ptp(depth) > 0.0  # a real signal, not zeros
    for topic, values in runs[False].data.signals.items():
        np.testing.assert_array_equal(runs[True].data.signals[topic], values, err_msg=topic)
    back = read_run(tmp_path / "True.mcap")
    assert back.fields[STATE_TOPIC] == runs[True].data.fields[STATE_TOPIC]
    np.testing.assert_array_equal(back.signals[STATE_TOPIC], runs[True].data.signals[STATE_TOPIC])
    v = verify_run(back)
    assert v.max_deviation == 0.0 and v.same_fmu is True
