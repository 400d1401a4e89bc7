"""A third importer, Ecos (ecospy from PyPI; needs Debian's libtbb12), agrees with fmpy.

Ecos is lenient (it runs zeros when an instance cannot be made), so the values are compared: it
advances time as t += h with the nominal h, exactly as ``run_open_loop`` does, so its outputs must
equal fmpy's bit for bit, from Initialization (eta0) to the end.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from fmi_harness import INPUTS, OUTPUTS, Slave, run_open_loop
from fmu_scenarios import N_STEPS, STEP_NS, scenario

PROBE = Path(__file__).with_name("ecos_probe.py")


def test_ecos_agrees_with_fmpy(fmu_file, fmu_dir, tmp_path):
    values, steps = scenario()
    h = STEP_NS / 1e9
    spec = {"fmu": str(fmu_file), "step": h, "initial": values, "outputs": OUTPUTS,
            "steps": [dict(zip(INPUTS, row, strict=True)) for row in steps]}
    spec_file = tmp_path / "ecos_spec.json"
    spec_file.write_text(json.dumps(spec))
    proc = subprocess.run([sys.executable, str(PROBE), str(spec_file)], capture_output=True,
                          text=True, timeout=120, cwd=str(tmp_path))
    assert proc.returncode == 0, (
        f"ecos probe died ({proc.returncode}); it needs `pip install ecospy` and Debian's "
        f"libtbb12:\n{proc.stderr[-3000:]}")
    lines = proc.stdout.strip().splitlines()
    result = json.loads(lines[-1])
    log = lines[:-1] + proc.stderr.splitlines()
    assert [line for line in log if "error" in line.lower() or "warn" in line.lower()] == []
    ecos_rows = np.array(result["rows"])
    assert len(ecos_rows) == N_STEPS
    assert abs(result["times"][-1] - N_STEPS * h) < 1e-9

    with Slave(fmu_dir, "fmpy_for_ecos") as slave:
        slave.initialize(values)
        ours = run_open_loop(slave, [(h, row[:6], row[6], row[7]) for row in steps])
    eta0 = [values[f"eta0.{n}"] for n in ("x", "y", "z", "phi", "theta", "psi")]
    assert result["initial"][:6] == eta0
    fmpy_rows = np.hstack([ours["eta"][1:], ours["nu"][1:], ours["nu_dot"]])
    diff = np.abs(ecos_rows - fmpy_rows).max()
    print(f"ecos vs fmpy: max |diff| = {diff:.3e} over {N_STEPS} steps")
    assert np.array_equal(ecos_rows, fmpy_rows), diff
