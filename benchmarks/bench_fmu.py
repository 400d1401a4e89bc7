"""Cost of one AUV6DOF doStep at h = 0.01 s, measured in one run (prints figures, asserts nothing).

Figures (best of several repeats, µs per step):
- native: the FMU's own fmi2DoStep, timed in C++ (fmu_src/tests/bench_dostep.cpp, compiled here);
- fmpy low level: ``fmu.fmi2DoStep`` of fmpy's FMU2Slave (ctypes) with held inputs;
- fmpy exchange: set 8 inputs + fmi2DoStep + get 18 outputs with preallocated ctypes arrays;
- fmpy.simulate_fmu: per-step cost on the same FMU (100 s run minus a 1 s run, over the steps);
and the ratios between them. Target: native doStep (RK4, default vehicle) <= 2 µs.

Usage: python benchmarks/bench_fmu.py [--fmu PATH] [--steps N]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import fmpy
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2True, fmi2ValueReference

H = 0.01
BENCH_SOURCE = Path(__file__).resolve().parents[1] / "fmu_src" / "tests" / "bench_dostep.cpp"


def best_of(fn, repeats: int = 5) -> float:
    best = float("inf")
    for _ in range(repeats):
        best = min(best, fn())
    return best


def native_us(so: Path, xml: Path, steps: int) -> tuple[float, float] | None:
    """(doStep, one-value GetReal) in µs per call, timed in C++; None without a compiler."""
    cxx = shutil.which("c++") or shutil.which("g++")
    if cxx is None or not BENCH_SOURCE.is_file():
        return None
    include = Path(fmpy.__file__).parent / "c-code"
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "bench_dostep"
        subprocess.run([cxx, "-O2", "-std=c++17", f"-I{include}", str(BENCH_SOURCE), "-o", str(exe),
                        "-ldl"], check=True)
        out = subprocess.run([str(exe), str(so), str(xml), str(steps), str(H)], check=True,
                             capture_output=True, text=True).stdout
    figures = dict(line.split() for line in out.splitlines())
    return float(figures["ns_per_step"]) / 1000.0, float(figures["ns_per_call"]) / 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=None,
                        help="FMU to measure (default: cosim.fmu_path())")
    parser.add_argument("--steps", type=int, default=20000, help="steps per timed loop")
    args = parser.parse_args()
    if args.fmu is None:
        from cosim import fmu_path

        args.fmu = fmu_path()
    fmu = str(args.fmu)
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(fmu)
    so = Path(unzipdir) / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    steps = args.steps

    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    comp = slave.component
    in_names = ["tau.X", "tau.Y", "tau.Z", "tau.K", "tau.M", "tau.N", "current.speed",
                "current.direction"]
    out_names = [f"{g}.{c}" for g, cs in (("eta", "x y z phi theta psi"), ("nu", "u v w p q r"),
                                          ("nu_dot", "u v w p q r")) for c in cs.split()]
    vr_in = (fmi2ValueReference * len(in_names))(*[vr[n] for n in in_names])
    vr_out = (fmi2ValueReference * len(out_names))(*[vr[n] for n in out_names])
    u = (fmi2Real * len(in_names))(235.0, 0.0, 0.0, 0.0, 0.0, 500.0, 0.26, 0.87)
    y = (fmi2Real * len(out_names))()
    slave.fmi2SetReal(comp, vr_in, len(in_names), u)
    state = {"k": 0}

    def timed_steps(do_step) -> Callable[[], float]:  # noqa: ANN001 - an fmi2DoStep callable
        """A timing loop of ``steps`` calls of ``do_step`` continuing the instance's time."""

        def loop() -> float:
            k0 = state["k"]
            t0 = time.perf_counter()
            for k in range(k0, k0 + steps):
                do_step(comp, k * H, H, fmi2True)
            state["k"] = k0 + steps
            return (time.perf_counter() - t0) / steps * 1e6

        return loop

    loop_dostep = timed_steps(slave.fmi2DoStep)  # fmpy's wrapper (status check, logging)
    loop_raw = timed_steps(slave.dll.fmi2DoStep)  # the bare ctypes function

    def loop_exchange() -> float:
        do_step, set_real, get_real = slave.fmi2DoStep, slave.fmi2SetReal, slave.fmi2GetReal
        n_in, n_out = len(in_names), len(out_names)
        k0 = state["k"]
        t0 = time.perf_counter()
        for k in range(k0, k0 + steps):
            set_real(comp, vr_in, n_in, u)
            do_step(comp, k * H, H, fmi2True)
            get_real(comp, vr_out, n_out, y)
        state["k"] = k0 + steps
        return (time.perf_counter() - t0) / steps * 1e6

    t_fmpy = best_of(loop_dostep)
    t_raw = best_of(loop_raw)
    t_exchange = best_of(loop_exchange)
    slave.terminate()
    slave.freeInstance()

    def simulate(stop: float) -> float:
        t0 = time.perf_counter()
        simulate_fmu(fmu, fmi_type="CoSimulation", stop_time=stop, step_size=H, output_interval=H,
                     start_values={"tau.X": 235.0})
        return time.perf_counter() - t0

    long_stop, short_stop = 100.0, 1.0
    t_sim = (best_of(lambda: simulate(long_stop), 3) - best_of(lambda: simulate(short_stop), 3)) / (
        round((long_stop - short_stop) / H)) * 1e6
    native = native_us(so, Path(unzipdir) / "modelDescription.xml", 100_000)
    t_native, t_call = native if native is not None else (None, None)
    shutil.rmtree(unzipdir, ignore_errors=True)

    print(f"AUV6DOF doStep cost at h = {H} s ({os.cpu_count()} CPUs, best of repeats), µs per step")
    if t_native is not None:
        print(f"  native fmi2DoStep (C++ loop, the FMU's own cost)   {t_native:8.3f}   target <= 2")
        print(f"  native fmi2GetReal of one value (any call's cost)   {t_call:8.3f}")
    else:
        print("  native fmi2DoStep                                   n/a (no C++ compiler)")
    print(f"  fmpy low level: fmu.fmi2DoStep                      {t_fmpy:8.3f}")
    print(f"  ctypes dll.fmi2DoStep (no fmpy status check)        {t_raw:8.3f}")
    print(f"  fmpy exchange: set 8 + doStep + get 18 (ctypes)     {t_exchange:8.3f}")
    print(f"  fmpy.simulate_fmu, per step                         {t_sim:8.3f}")
    print("ratios")
    print(f"  simulate_fmu / low-level exchange                   {t_sim / t_exchange:8.2f}")
    if t_native is not None:
        print(f"  fmpy fmi2DoStep / native                            {t_fmpy / t_native:8.2f}")
        print(f"  simulate_fmu / native                               {t_sim / t_native:8.2f}")


if __name__ == "__main__":
    main()
