"""Co-simulate the plant FMU with libcosimpy (OSP libcosim + FMI Library) and print JSON.

Usage: ``python libcosim_probe.py SPEC.json``. The spec gives the FMU path, the step in integer
nanoseconds, initial values of parameters (by value reference) and, per step, the Real inputs to
override (value reference -> value). The probe prints one JSON line with the output values after
every step (value references of ``output_refs``). libcosim segfaults on some load errors, so the
test runs this in a subprocess and reads libcosim's log from the process's stdout/stderr.
"""

from __future__ import annotations

import json
import sys

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave


def main() -> None:
    with open(sys.argv[1]) as f:
        spec = json.load(f)
    log_output_level(CosimLogLevel.INFO)
    execution = CosimExecution.from_step_size(step_size=spec["step_ns"])
    slave = CosimLocalSlave(fmu_path=spec["fmu"], instance_name="auv")
    index = execution.add_local_slave(local_slave=slave)
    if index < 0:
        raise SystemExit("add_local_slave failed")
    observer = CosimObserver.create_last_value()
    manipulator = CosimManipulator.create_override()
    assert execution.add_observer(observer=observer)
    assert execution.add_manipulator(manipulator=manipulator)
    for ref, value in spec["initial_real"].items():
        assert execution.real_initial_value(index, int(ref), float(value)), ref
    for ref, value in spec["initial_boolean"].items():
        assert execution.boolean_initial_value(index, int(ref), bool(value)), ref
    variables = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    out_refs = [int(r) for r in spec["output_refs"]]
    rows = []
    for inputs in spec["steps"]:
        refs = [int(r) for r in inputs]
        assert manipulator.slave_real_values(index, refs, [float(v) for v in inputs.values()])
        assert execution.step(), "libcosim step failed"
        rows.append(observer.last_real_values(index, out_refs))
    status = execution.status()
    print(json.dumps({"rows": rows, "time_ns": status.current_time,
                      "error_code": status.error_code, "variables": variables}))


if __name__ == "__main__":
    main()
