"""The model version of modelDescription.xml names the model's numbers.

Both FMUs state the model version in the ``version`` attribute (fmu_src/auv6dof/variables.cpp,
``kModelVersion``); the GUID / instantiationToken names the interface. A study may key its runs
on the two together, so the version must change whenever the same inputs and parameters give
other outputs, and only then. ``OUTPUTS`` holds, per model version, the outputs after two
reference runs of the FMI 2.0 FMU (the FMI 3.0 one is bit-identical to it, ``test_fmu3.py``):
the default vehicle and one with every parameter changed, each 60 s of random tau held for 1 s
and a turning current at h = 0.01 s. A change of the model's numbers under an unchanged version
fails here: raise ``kModelVersion`` and record the new outputs under the new version (the old
entries stay, as a record of what each version gave).
"""

from __future__ import annotations

import numpy as np
import pytest
from fmi_harness import ETA0, NU0, run_open_loop
from native_build import schedule_60s
from test_fmu_agreement import perturbed_vehicle

#: model version -> reference run -> outputs after it (eta 6, nu 6, nu_dot 6), Linux x86-64
OUTPUTS: dict[str, dict[str, list[float]]] = {
    "1": {  # the numbers of every release before the version was declared
        "default": [
            58.559203633126614, -20.693690010071332, 0.43253641371576856, -0.0043192087351032376,
            -0.02003624327046868, -0.23146048960925628, 2.0464204301203845, 0.13750043963760616,
            -0.01175202992910328, 0.0012803145438331919, 0.0024885775955005318,
            0.009403953722626996, 0.022231277677195436, 0.031357778192649274,
            0.0014552900422006249, 0.0010322912332511509, -0.00017450989302283091,
            -0.009104236445838916],
        "perturbed": [
            7.929616033275823, 11.010769351580729, 14.748810834257178, -0.3217243691456176,
            0.11447001812725308, -2.298079180853975, 1.1076253133771639, -0.10042080660025336,
            0.02740494954240603, 0.004284268599520127, 0.005178330856566241, 0.005735679715148838,
            0.02804183487745176, 0.018911040085975765, -0.005189856296470067,
            -0.003290355746987981, -0.004142269874061188, -0.007602876711333154],
    },
}
RTOL = 1e-12  # far above the last-bit differences of another libm, far below any model change


def version_of(md) -> str:
    """The model version: the ``version`` attribute of fmiModelDescription."""
    return md.version


def reference_outputs(make_slave, name: str) -> np.ndarray:
    slave = make_slave(name)
    values: dict[str, float | bool] = {}
    if name == "perturbed":
        values.update(perturbed_vehicle().fmi_values())
        values.update(dict(zip(ETA0, [0.0, 0.0, 5.0, 0.1, 0.0, 2.5], strict=True)))
        values.update(dict(zip(NU0, [1.0, 0.0, 0.0, 0.0, 0.0, 0.1], strict=True)))
    slave.initialize(values)
    run = run_open_loop(slave, schedule_60s(h=0.01, seed=7))
    return np.concatenate([run["eta"][-1], run["nu"][-1], run["nu_dot"][-1]])


def test_both_fmus_state_the_same_model_version(model_description, fmu3_dir) -> None:
    from fmpy import read_model_description

    md3 = read_model_description(str(fmu3_dir))
    assert version_of(model_description) == version_of(md3)
    assert version_of(model_description) in OUTPUTS, (
        f"model version {version_of(model_description)!r} has no recorded outputs in OUTPUTS")


@pytest.mark.parametrize("run", ["default", "perturbed"])
def test_outputs_are_those_of_the_model_version(run: str, make_slave, model_description) -> None:
    version = version_of(model_description)
    recorded = np.array(OUTPUTS[version][run])
    got = reference_outputs(make_slave, run)
    assert recorded.shape == got.shape
    worst = np.max(np.abs(got - recorded) / np.maximum(np.abs(recorded), 1e-3))
    assert worst <= RTOL, (
        f"the {run} run gives other numbers than model version {version} recorded (worst "
        f"relative difference {worst:.3g}): if the model changed on purpose, raise kModelVersion "
        "in fmu_src/auv6dof/variables.cpp and record these outputs under the new version")
