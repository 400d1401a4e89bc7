"""An independent C++ importer, OSP libcosim (FMI Library) via libcosimpy, agrees with fmpy.

libcosim loads the FMU with FMI Library, calls it with its own time arithmetic (integer
nanoseconds, t = k * step / 1e9 s as doubles) and its own initialization sequence. Both masters
drive the same binary with the same inputs. libcosim passes h = t_(k+1) - t_k (a difference of
doubles, not the nominal 0.05): driven with those same doubles, fmpy must give bit-identical
outputs; with the nominal step they agree to rounding (1e-12 relative). Its log must show no
error line.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from fmi_harness import INPUTS, OK, OUTPUTS, Slave
from fmu_scenarios import N_STEPS, STEP_NS, scenario

PROBE = Path(__file__).with_name("libcosim_probe.py")
def test_libcosim_agrees_with_fmpy(fmu_file, fmu_dir, tmp_path):
    values, steps = scenario()
    ref = Slave(fmu_dir, "libcosim_vr")
    vr, kinds = ref.vr, ref.kind
    ref.free()
    spec = {
        "fmu": str(fmu_file), "step_ns": STEP_NS,
        "initial_real": {str(vr[k]): v for k, v in values.items() if kinds[k] == "Real"},
        "initial_boolean": {str(vr[k]): v for k, v in values.items() if kinds[k] == "Boolean"},
        "output_refs": [vr[n] for n in OUTPUTS],
        "steps": [{str(vr[n]): v for n, v in zip(INPUTS, row, strict=True)} for row in steps],
    }
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(spec))
    proc = subprocess.run([sys.executable, str(PROBE), str(spec_file)], capture_output=True,
                          text=True, timeout=120, cwd=str(tmp_path))
    assert proc.returncode == 0, f"libcosim probe died ({proc.returncode}):\n{proc.stderr[-3000:]}"
    lines = proc.stdout.strip().splitlines()
    result = json.loads(lines[-1])
    log = lines[:-1] + proc.stderr.splitlines()
    print("\n".join(log[-40:]))
    assert [line for line in log if "error" in line.lower()] == []
    assert result["error_code"] == 0
    assert result["time_ns"] == N_STEPS * STEP_NS
    assert "time" not in result["variables"]
    cosim = np.array(result["rows"])

    def fmpy_run(name: str, libcosim_times: bool) -> np.ndarray:
        with Slave(fmu_dir, name) as slave:
            slave.initialize(values)
            rows = []
            for k, row in enumerate(steps):
                assert slave.set_real(INPUTS, row) == OK
                t = k * STEP_NS / 1e9
                # libcosim passes h = t_{k+1} - t_k of its double time points; fmpy-style
                # masters pass the nominal step.
                h = (k + 1) * STEP_NS / 1e9 - t if libcosim_times else STEP_NS / 1e9
                assert slave.do_step(t, h) == OK
                rows.append(slave.outputs())
        return np.array(rows)

    same_times = fmpy_run("fmpy_libcosim_times", True)
    nominal = fmpy_run("fmpy_nominal_h", False)
    # With libcosim's own time arithmetic the two importers give bit-identical outputs...
    assert np.array_equal(cosim, same_times), np.abs(cosim - same_times).max()
    # ...and with the nominal step the difference is rounding of h in the last bit.
    scale = np.maximum(np.abs(nominal).max(axis=0), 1.0)
    rel = (np.abs(cosim - nominal) / scale).max()
    print(f"libcosim vs fmpy: identical with libcosim's h = t_(k+1) - t_k; with nominal h "
          f"max |diff| / scale = {rel:.3e} over {N_STEPS} steps "
          f"({np.abs(cosim - nominal).max():.3e} absolute)")
    assert rel <= 1e-12
    # The run did something: the vehicle moved and turned.
    assert np.abs(nominal[-1, :2] - [5.0, -3.0]).max() > 1.0
    assert abs(nominal[-1, 5] - 3.0) > 1.0
