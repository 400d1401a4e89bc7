"""The SSP package run by OSP libcosim against our master running the same three FMUs.

    python benchmarks/bench_experiment_ssp.py [SCENARIO.toml] [--duration S]

Writes the scenario's package (``auv-cosim export-ssp``; default the paper's rectangle with the
adaptive controller, full length), then times, each in its own process, best of 3:

- libcosim (libcosimpy): ``CosimExecution.from_ssp_file`` with the package's step annotation,
  then ``simulate_until`` the stop time (load and run timed apart; no observer);
- the same with ``step_size=`` passed;
- our master: ``run_scenario`` of the scenario with the three FMUs (in-memory recording of
  every sample) with ``coupling = "jacobi"`` (libcosim's answer; the general loop) and with
  the default coupling (the compiled loop), and the Python run (compiled loop) for scale.

and prints the wall times and the ratios to libcosim's run. Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

LIBCOSIM = """
import json, sys, time
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
log_output_level(CosimLogLevel.ERROR)
path, step_ns, stop_ns = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
t = time.perf_counter()
ex = (CosimExecution.from_ssp_file(ssp_path=path) if step_ns == 0
      else CosimExecution.from_ssp_file(ssp_path=path, step_size=step_ns))
load = time.perf_counter() - t
t = time.perf_counter()
assert ex.simulate_until(target_time=stop_ns)
run = time.perf_counter() - t
print(json.dumps({"load_s": load, "run_s": run, "time_ns": ex.status().current_time}))
"""

OURS = """
import json, sys, time
from cosim.run import run_scenario
from cosim.scenario import ModelsSpec, load_scenario
s = load_scenario(sys.argv[1], duration=float(sys.argv[2]) if sys.argv[2] != "-" else None)
if sys.argv[3] != "python":
    s = s.replace(coupling=sys.argv[3], models=ModelsSpec(controller="fmu", mission="fmu"))
t = time.perf_counter()
r = run_scenario(s)
print(json.dumps({"run_s": time.perf_counter() - t, "status": r.status,
                  "rules": r.metrics.final_rules}))
"""


def best(cmd: list[str], repeat: int = 3) -> dict:
    results = []
    for _ in range(repeat):
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=True)
        results.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return min(results, key=lambda r: r["run_s"])


def main() -> None:
    from cosim.export_ssp import export_ssp
    from cosim.scenario import load_scenario

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenario", nargs="?",
                    default=str(ROOT / "results" / "scenarios" / "rectangle_adaptive.toml"))
    ap.add_argument("--duration", type=float, default=None)
    args = ap.parse_args()
    scenario = load_scenario(args.scenario, duration=args.duration)
    stop_ns = round(scenario.n_steps * scenario.h * 1e9)
    with tempfile.TemporaryDirectory() as tmp:
        package = export_ssp(scenario, Path(tmp) / "experiment.ssp")
        annotated = best([sys.executable, "-c", LIBCOSIM, str(package), "0", str(stop_ns)])
        stepped = best([sys.executable, "-c", LIBCOSIM, str(package),
                        str(round(scenario.h * 1e9)), str(stop_ns)])
    duration = "-" if args.duration is None else repr(args.duration)
    fmus = best([sys.executable, "-c", OURS, args.scenario, duration, "jacobi"])
    gauss = best([sys.executable, "-c", OURS, args.scenario, duration, "gauss-seidel"])
    python = best([sys.executable, "-c", OURS, args.scenario, duration, "python"])
    base = annotated["run_s"]
    print(f"{scenario.name}: {scenario.n_steps} steps of {scenario.h} s (best of 3, wall s)")
    print(f"  libcosim, step from the annotation: load {annotated['load_s']:.2f}, run "
          f"{annotated['run_s']:.2f} (to t = {annotated['time_ns'] / 1e9:g} s)")
    print(f"  libcosim, step_size passed:         load {stepped['load_s']:.2f}, run "
          f"{stepped['run_s']:.2f} ({stepped['run_s'] / base:.2f}x)")
    print(f"  our master, jacobi, the three FMUs: run {fmus['run_s']:.2f} "
          f"({fmus['run_s'] / base:.2f}x), {fmus['rules']} rules")
    print(f"  our master, gauss-seidel, the three FMUs (compiled loop): run {gauss['run_s']:.2f} "
          f"({gauss['run_s'] / base:.2f}x), {gauss['rules']} rules")
    print(f"  our master, Python parts (compiled): run {python['run_s']:.2f} "
          f"({python['run_s'] / base:.2f}x), {python['rules']} rules")


if __name__ == "__main__":
    main()
