"""Co-simulate the plant FMU with ecospy (Ecos, a third FMI 2.0 importer) and print JSON.

Usage: ``python ecos_probe.py SPEC.json`` with the same spec as ``libcosim_probe.py`` but with
variable names instead of value references: ``step`` [s], ``initial`` (name -> value, applied as
an Ecos parameter set), ``steps`` (per step, input name -> value) and ``outputs`` (names). Prints
the outputs after every step and Ecos's time. Ecos runs zeros when an instance cannot be made, so
the test compares values, not only success flags.
"""

from __future__ import annotations

import json
import sys

from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure


def main() -> None:
    with open(sys.argv[1]) as f:
        spec = json.load(f)
    EcosLib.set_log_level("info")
    structure = EcosSimulationStructure()
    structure.add_model("auv", spec["fmu"])
    structure.add_parameter_set("initial", {f"auv::{k}": v for k, v in spec["initial"].items()})
    rows, times = [], []
    with EcosSimulation(structure=structure, step_size=spec["step"]) as sim:
        sim.init(parameter_set="initial")
        initial = [sim.get_real(f"auv::{n}") for n in spec["outputs"]]
        for inputs in spec["steps"]:
            for name, value in inputs.items():
                sim.set_real(f"auv::{name}", float(value))
            times.append(sim.step())
            rows.append([sim.get_real(f"auv::{n}") for n in spec["outputs"]])
    print(json.dumps({"initial": initial, "rows": rows, "times": times}))


if __name__ == "__main__":
    main()
