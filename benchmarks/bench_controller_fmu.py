"""The controller FMU's step against the Python controller's, at 200 rules, in one run.

    python benchmarks/bench_controller_fmu.py [--rules N] [--steps N] [--repeat N]

Both controllers get the same rule base: the default options with max_rules = N, grown by N steps
of random inputs (a rule a step; the FMU and Python grow the same rules bit for bit), then the
same inputs near a path at cruise (learning on: weight law and projection every step, growth
checked every step, no rule added). Figures, µs per step (best of --repeat; CPU time of this
process where Python is in the loop):

- Python: ``AdaptiveFNNController.step`` with the numba kernels compiled (the yardstick);
- FMU native: fmi2SetReal of the 30 inputs + fmi2DoStep, timed in C++
  (fmu_src/tests/bench_controller_step.cpp, compiled here);
- FMU from Python: set 30 inputs + fmi2DoStep + get the 30 outputs through fmpy's ctypes
  functions with preallocated arrays (what a Python master pays per step);

and the ratios. Target (issue 20): the FMU's step at 200 rules costs no more than the Python
kernel's step. Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import fmpy
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Integer, fmi2Real, fmi2True, fmi2ValueReference

from controllers import AdaptiveFNNController, jit

H = 0.01
BENCH_SOURCE = (Path(__file__).resolve().parents[1] / "fmu_src" / "tests"
                / "bench_controller_step.cpp")
E6 = ("x", "y", "z", "phi", "theta", "psi")
INPUTS = ([f"eta.{n}" for n in E6] + [f"nu.{n}" for n in ("u", "v", "w", "p", "q", "r")]
          + [f"{p}.{n}" for p in ("eta_d", "eta_d_dot", "eta_d_ddot") for n in E6])
OUTPUTS = [f"{p}.{n}" for p in ("tau", "tau_pd", "f_hat", "alpha", "w_norm")
           for n in ("X", "Y", "Z", "K", "M", "N")]


def growth_inputs(n: int, seed: int = 1) -> np.ndarray:
    """Random inputs far apart in the FNN's input space: every step adds a rule."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, (n, 30)) * np.tile([2.0, 2.0, 2.0, 0.3, 0.3, 0.3], 5)


def path_inputs(n: int, seed: int = 0) -> np.ndarray:
    """Inputs near a path at cruise (benchmarks/bench_controllers.py's shape)."""
    rng = np.random.default_rng(seed)
    x = np.empty((n, 30))
    for k in range(n):
        eta = rng.uniform(-1, 1, 6) * [50, 50, 10, 0.1, 0.1, 3]
        nu = np.array([2.0, 0, 0, 0, 0, 0]) + rng.normal(0, 0.05, 6)
        eta_d = eta + rng.normal(0, 0.2, 6) * [1, 1, 1, 0.05, 0.05, 0.05]
        eta_d_dot = np.array([2.0, 0, 0, 0, 0, 0]) + rng.normal(0, 0.05, 6)
        eta_d_ddot = rng.normal(0, 0.01, 6)
        x[k] = np.concatenate([eta, nu, eta_d, eta_d_dot, eta_d_ddot])
    return x


def python_us(rules: int, grow: np.ndarray, path: np.ndarray, repeat: int
              ) -> tuple[float, float, np.ndarray]:
    """Best-of-repeat (wall, CPU) µs per step of the compiled Python controller; its last tau."""
    ctrl = AdaptiveFNNController(max_rules=rules)
    t = 0.0
    for x in grow:
        ctrl.step(t, x[0:6], x[6:12], x[12:18], x[18:24], x[24:30])
        t += H
    assert ctrl.n_rules == rules
    args = [(x[0:6].copy(), x[6:12].copy(), x[12:18].copy(), x[18:24].copy(), x[24:30].copy())
            for x in path]
    best, best_cpu = np.inf, np.inf
    last = np.zeros(30)
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        for a in args:
            ctrl.step(t, *a)
            t += H
        best = min(best, (time.perf_counter() - w0) / len(args))
        best_cpu = min(best_cpu, (time.process_time() - c0) / len(args))
        d = ctrl.diagnostics()
        last = np.concatenate([d["tau"], d["tau_pd"], d["f_hat"], d["alpha"], d["w_norms"]])
    return best * 1e6, best_cpu * 1e6, last


def fmu_python_us(fmu: str, rules: int, grow: np.ndarray, path: np.ndarray, repeat: int
                  ) -> tuple[float, float, np.ndarray]:
    """The same through fmpy's ctypes functions: set 30 inputs, doStep, get 30 outputs."""
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(fmu)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    try:
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setInteger([vr["max_rules"]], [rules])
        slave.exitInitializationMode()
        c = slave.component
        vin = (fmi2ValueReference * 30)(*[vr[n] for n in INPUTS])
        vout = (fmi2ValueReference * 30)(*[vr[n] for n in OUTPUTS])
        x_in = np.zeros(30)
        x_out = np.zeros(30)
        p_in = x_in.ctypes.data_as(ctypes.POINTER(fmi2Real))
        p_out = x_out.ctypes.data_as(ctypes.POINTER(fmi2Real))
        set_real, get_real, do_step = slave.fmi2SetReal, slave.fmi2GetReal, slave.fmi2DoStep
        t = 0.0
        for x in grow:
            x_in[:] = x
            set_real(c, vin, 30, p_in)
            do_step(c, t, H, fmi2True)
            t += H
        n = (fmi2Integer * 1)()
        slave.fmi2GetInteger(c, (fmi2ValueReference * 1)(vr["n_rules"]), 1, n)
        assert n[0] == rules, n[0]
        rows = [np.ascontiguousarray(x) for x in path]
        best, best_cpu = np.inf, np.inf
        for _ in range(repeat):
            w0, c0 = time.perf_counter(), time.process_time()
            for x in rows:
                ctypes.memmove(p_in, x.ctypes.data, 240)
                set_real(c, vin, 30, p_in)
                do_step(c, t, H, fmi2True)
                get_real(c, vout, 30, p_out)
                t += H
            best = min(best, (time.perf_counter() - w0) / len(rows))
            best_cpu = min(best_cpu, (time.process_time() - c0) / len(rows))
        return best * 1e6, best_cpu * 1e6, x_out.copy()
    finally:
        slave.terminate()
        slave.freeInstance()


def native_us(fmu: str, rules: int, steps: int) -> tuple[float, float, int] | None:
    cxx = shutil.which("c++") or shutil.which("g++")
    if cxx is None:
        return None
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    assert [vr[n] for n in INPUTS] == list(range(30))
    unzipdir = extract(fmu)
    so = Path(unzipdir) / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    include = Path(fmpy.__file__).parent / "c-code"
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "bench_controller_step"
        subprocess.run([cxx, "-O2", "-std=c++17", f"-I{include}", str(BENCH_SOURCE), "-o",
                        str(exe), "-ldl"], check=True)
        out = subprocess.run([str(exe), str(so), md.guid, str(vr["max_rules"]),
                              str(vr["n_rules"]), str(rules), str(steps)], check=True,
                             capture_output=True, text=True).stdout.split()
    return float(out[1]) / 1000.0, float(out[3]) / 1000.0, int(out[5])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=None,
                        help="controller FMU (default: cosim.fmu_path(model='controller'))")
    parser.add_argument("--rules", type=int, default=200)
    parser.add_argument("--steps", type=int, default=4000, help="steps per timed loop")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    if args.fmu is None:
        from cosim import fmu_path

        args.fmu = fmu_path(model="controller")
    fmu = str(args.fmu)
    assert jit.compile_kernels(), "the Python yardstick is the compiled kernels"
    AdaptiveFNNController().step(0.0, *np.zeros((5, 6)))  # load the cached machine code
    grow, path = growth_inputs(args.rules), path_inputs(args.steps)
    load = os.getloadavg()[0]
    py_wall, py_cpu, py_last = python_us(args.rules, grow, path, args.repeat)
    fmu_wall, fmu_cpu, fmu_last = fmu_python_us(fmu, args.rules, grow, path, args.repeat)
    native = native_us(fmu, args.rules, 5 * args.steps)
    print(f"load average before the run: {load:.2f} (2 cores; others share them)")
    print(f"{args.rules} rules, 20 inputs, learning on; best of {args.repeat} x {args.steps} steps")
    print(f"{'step':52s} wall us  CPU us")
    python_row = "Python AdaptiveFNNController.step (numba, compiled)"
    print(f"{python_row:52s} {py_wall:7.2f} {py_cpu:7.2f}")
    print(f"{'FMU from Python: set 30 + fmi2DoStep + get 30':52s} {fmu_wall:7.2f} {fmu_cpu:7.2f}")
    if native is not None:
        us, cpu, n = native
        print(f"{'FMU native: fmi2SetReal(30) + fmi2DoStep (C++ timer)':52s} {us:7.2f} {cpu:7.2f}"
              f"   ({n} rules)")
        print(f"\nratio FMU native / Python step (CPU): {cpu / py_cpu:.2f} (target <= 1)")
    print(f"ratio FMU from Python / Python step: {fmu_cpu / py_cpu:.2f}")
    same = np.array_equal(py_last, fmu_last)
    print(f"last step's tau, tau_pd, f_hat, alpha, ||w_k||: "
          f"{'bit-identical' if same else 'DIFFERENT'} (FMU and Python)")


if __name__ == "__main__":
    main()
