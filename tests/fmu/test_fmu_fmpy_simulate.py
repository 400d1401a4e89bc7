"""fmpy's own master (``fmpy.simulate_fmu``) runs the FMU as a user would first try it.

simulate_fmu sets stopTimeDefined, derives its step sizes as differences of floats and applies
inputs through its own Input class; the plant must accept all of that (its time tolerance is
1e-9 s) and give the low-level run's numbers to rounding.
"""

from __future__ import annotations

import numpy as np
from fmi_harness import INPUTS, OUTPUTS, Slave, run_open_loop
from fmpy import simulate_fmu

START = {"eta0.z": 3.0, "eta0.psi": 3.0, "nu0.u": 1.0, "munk": True, "W": 53700.0}
TAU = [300.0, 50.0, -20.0, 10.0, -50.0, 1500.0]


def test_simulate_fmu_with_the_default_experiment(fmu_file):
    result = simulate_fmu(str(fmu_file), fmi_type="CoSimulation", output=OUTPUTS)
    assert result["time"][0] == 0.0
    assert np.isclose(result["time"][-1], 60.0)  # DefaultExperiment stopTime
    for name in OUTPUTS[:12]:
        assert result[name][0] == 0.0  # eta0 = nu0 = 0 by default
    assert np.all(np.isfinite(np.column_stack([result[n] for n in OUTPUTS])))


def test_simulate_fmu_agrees_with_the_low_level_run(fmu_file, fmu_dir):
    dtype = [("time", float)] + [(n, float) for n in INPUTS]
    signal = np.array([(0.0, *TAU, 0.3, 0.8), (20.0, *TAU, 0.3, 0.8)], dtype=dtype)
    result = simulate_fmu(str(fmu_file), fmi_type="CoSimulation", start_values=START,
                          input=signal, stop_time=10.0, output_interval=0.05, output=OUTPUTS)
    assert len(result) == 201
    with Slave(fmu_dir, "low_level_for_simulate_fmu") as slave:
        slave.initialize(START)
        ours = run_open_loop(slave, [(0.05, TAU, 0.3, 0.8)] * 200)
    theirs = np.column_stack([result[n] for n in OUTPUTS])
    assert np.array_equal(theirs[0, :12], np.r_[ours["eta"][0], ours["nu"][0]])
    scale = np.maximum(np.abs(ours["eta"]).max(axis=0), 1.0)
    assert (np.abs(theirs[:, :6] - ours["eta"]) / scale).max() < 1e-12
    assert np.abs(theirs[:, 6:12] - ours["nu"]).max() < 1e-12
    assert np.abs(theirs[1:, 12:] - ours["nu_dot"]).max() < 1e-12
    assert abs(ours["eta"][-1, 5] - 3.0) > 1.0  # it turned (past pi)
