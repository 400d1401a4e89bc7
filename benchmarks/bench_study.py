"""Study throughput on a Dask LocalCluster of 1 and 2 workers, and the study machinery's overhead.

    python benchmarks/bench_study.py [--runs 8] [--duration 120]

The same runs (the rectangle, PD and adaptive, over vehicle masses) are done

1. one after the other in this process (``run_task``; the runs' own time),
2. as a study (``run_study``: results table, Dask tasks) on a 1-worker LocalCluster,
3. the same on a 2-worker LocalCluster,

and it prints runs per second, the 2-worker speedup, the cluster's start-up time, the
workers' first imports (numba-cached controllers, fmpy: a 1 s run on every worker before
timing) and the per-run overhead of the study machinery: (study wall time − the runs' own
time in this process) / runs, with 1 worker (where nothing runs in parallel).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from cosim.study import RunTask, dask_client, load_study, run_study, run_task

STUDY = """
name = "bench"
base = "{base}"
duration = {duration}
[[axis]]
key = "controller.kind"
values = ["pd", "adaptive"]
[[axis]]
key = "plant.parameters.m"
values = {masses}
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8, help="runs (even; default 8)")
    ap.add_argument("--duration", type=float, default=600.0, help="simulated s per run")
    args = ap.parse_args()
    root = Path(__file__).resolve().parents[1]
    n_mass = max(1, args.runs // 2)
    masses = [4000.0 + 3000.0 * i / max(1, n_mass - 1) for i in range(n_mass)]
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "study.toml"
        path.write_text(STUDY.format(base=root / "results/scenarios/rectangle_adaptive.toml",
                                     duration=args.duration, masses=masses))
        study = load_study(path)
        n = len(study.runs)
        print(f"{n} runs of {args.duration:g} s simulated (rectangle, PD and adaptive, "
              f"m = {masses[0]:g}..{masses[-1]:g} kg)")

        # one 1 s run of each controller first (imports, numba-cached kernels), here and on
        # every worker
        warm = [RunTask(f"warm-up-{r.run_id}", r.scenario.replace(duration=1.0))
                for r in (study.runs[0], study.runs[-1])]
        for t in warm:
            run_task(t)
        t0 = time.perf_counter()
        own = sum(run_task(RunTask(r.run_id, r.scenario))["wall_s"] for r in study.runs)
        serial = time.perf_counter() - t0
        print(f"in this process, one after the other: {serial:7.2f} s wall "
              f"({n / serial:.3f} runs/s; the runs' own time {own:.2f} s)")

        walls = {}
        for workers in (1, 2):
            t0 = time.perf_counter()
            with dask_client(workers) as client:
                startup = time.perf_counter() - t0
                t1 = time.perf_counter()
                for t in warm:
                    client.run(run_task, t)
                first = time.perf_counter() - t1
                t1 = time.perf_counter()
                rows = run_study(study, Path(d) / f"out{workers}", client=client,
                                 record="none", log=lambda m: None)
                wall = time.perf_counter() - t1
            total = time.perf_counter() - t0
            assert all(r["status"] == "completed" for r in rows)
            walls[workers] = wall
            in_runs = sum(r["wall_s"] for r in rows)
            print(f"study, {workers} worker(s): {wall:7.2f} s wall for the runs "
                  f"({n / wall:.3f} runs/s); cluster start {startup:.2f} s, first imports "
                  f"{first:.2f} s, {total:.2f} s in all; runs' own time in the workers "
                  f"{in_runs:.2f} s")
            if workers == 1:
                per_run = (wall - own) / n
                print(f"  study machinery per run (1 worker, vs this process): "
                      f"{1e3 * per_run:.1f} ms = {100 * per_run * n / own:.1f} % of the runs' "
                      f"own time; of which outside the runs (tasks, table): "
                      f"{1e3 * (wall - in_runs) / n:.1f} ms")
        print(f"speedup 2 workers / 1 worker: {walls[1] / walls[2]:.2f}x "
              f"(2 cores shared with whatever else runs)")


if __name__ == "__main__":
    main()
