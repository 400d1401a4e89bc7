"""Study throughput on a Dask LocalCluster of 1 and 2 workers, and the study machinery's overhead.

    python benchmarks/bench_study.py [--runs 8] [--duration 120]
    python benchmarks/bench_study.py --full [--runs 40] [--profile]

``--full`` times full-length metrics-only runs (``--record none``): ``--runs`` random draws
of ``results/montecarlo/study.toml`` (its four paths, both controllers, random vehicles and
currents; ``--runs`` / 8 draws per point). It prints runs per second with 1 and 2 workers,
µs per step per worker, the per-run overhead measured in a worker (a run's wall time minus
its steps' own, ``RunResult.loop_s``), the ratio to the compiled loop alone on the same
vehicles timed in the same run, and the extrapolated wall time of 1000 such runs on 2
workers. ``--profile`` adds a cProfile of full-length runs in a worker process.

Without ``--full``:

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
import os
import re
import tempfile
import time
from pathlib import Path

from bench_cosim import NullBlockRecorder  # the same null recorder as its compiled-loop figure

from cosim.master import Master
from cosim.plant_fmu import PlantFMU
from cosim.run import build_controller, build_current, build_trajectory, run_scenario
from cosim.study import RunTask, Study, dask_client, load_study, run_study, run_task

ROOT = Path(__file__).resolve().parents[1]
MONTE_CARLO = ROOT / "results/montecarlo/study.toml"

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
    ap.add_argument("--runs", type=int, default=None,
                    help="runs (even; default 8, with --full 40: a multiple of 8)")
    ap.add_argument("--duration", type=float, default=600.0, help="simulated s per run")
    ap.add_argument("--full", action="store_true",
                    help="full-length random runs of results/montecarlo/study.toml")
    ap.add_argument("--profile", action="store_true", help="with --full: cProfile in a worker")
    args = ap.parse_args()
    if args.full:
        full(args.runs or 40, args.profile)
        return
    args.runs = args.runs or 8
    root = ROOT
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



# -- --full: full-length metrics-only runs ------------------------------------------------


def monte_carlo_study(runs: int, directory: Path) -> Study:
    """The Monte Carlo study with ``runs`` / 8 draws per point (4 paths x 2 controllers)."""
    text = MONTE_CARLO.read_text(encoding="utf-8")
    text = re.sub(r"(?m)^n = \d+$", f"n = {max(1, runs // 8)}", text, count=1)
    text = text.replace('base = "../scenarios/', f'base = "{ROOT / "results/scenarios"}/')
    path = directory / "study.toml"
    path.write_text(text, encoding="utf-8")
    return load_study(path)


def timed_run(task: RunTask) -> tuple[float, float, float]:
    """Run a task's scenario metrics-only here: (wall, its steps' own wall, CPU time) [s]."""
    c, t = time.process_time(), time.perf_counter()
    res = run_scenario(task.scenario, keep="metrics")
    wall = time.perf_counter() - t
    return wall, res.loop_s, time.process_time() - c


def cpu_seconds() -> float:
    """This process's CPU time [s] (run on every worker)."""
    return time.process_time()


def compiled_loop_alone(scenario) -> tuple[float, float, int]:
    """The compiled loop alone on a scenario's vehicle: (wall, CPU time [s], steps)."""
    spec = scenario.plant
    traj, cur = build_trajectory(scenario.trajectory), build_current(scenario.current)
    ctrl = build_controller(scenario.controller)
    eta0, nu0 = traj.start_state()
    with PlantFMU(spec.path, parameters=spec.parameters, variables=spec.variables) as plant:
        c, t = time.process_time(), time.perf_counter()
        out = Master(plant).run(controller=ctrl, trajectory=traj, current=cur, h=scenario.h,
                                n_steps=scenario.n_steps, eta0=eta0, nu0=nu0,
                                recorders=[NullBlockRecorder()])
        return time.perf_counter() - t, time.process_time() - c, out.n_steps


def profile_runs(tasks: list[RunTask], top: int = 22) -> str:
    """cProfile of ``tasks`` run one after the other (in a worker); the report as text."""
    import cProfile
    import io
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    for t in tasks:
        run_task(t)
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def full(runs: int, profile: bool) -> None:
    from controllers import jit

    with tempfile.TemporaryDirectory() as d:
        study = monte_carlo_study(runs, Path(d))
        n = len(study.runs)
        steps = sum(r.scenario.n_steps for r in study.runs)
        print(f"{n} full-length runs of {MONTE_CARLO.relative_to(ROOT)} ({n // 8} draws x 4 "
              f"paths x 2 controllers), {steps} steps, {os.cpu_count()} CPUs (shared)")
        # one run per point: the same vehicles for the compiled loop alone and the overhead
        points = list({(r.values["path"], r.values["controller"]): r
                       for r in study.runs}.values())
        warm = [RunTask(f"warm-{r.run_id}", r.scenario.replace(duration=200.0))
                for r in points[:2]]
        jit.compile_kernels()
        for t in warm:
            run_task(t)
        loop_s = loop_cpu = loop_steps = 0.0
        for r in points:
            s, c, k = compiled_loop_alone(r.scenario)
            loop_s, loop_cpu, loop_steps = loop_s + s, loop_cpu + c, loop_steps + k
        loop_us, loop_cpu_us = 1e6 * loop_s / loop_steps, 1e6 * loop_cpu / loop_steps
        print(f"compiled loop alone (FMU, controller, reference, current, rows; this process), "
              f"{len(points)} runs: {loop_us:.3f} us/step wall, {loop_cpu_us:.3f} CPU")
        walls: dict[int, float] = {}
        for workers in (1, 2):
            with dask_client(workers) as client:
                for t in warm:
                    client.run(run_task, t)
                if workers == 1:
                    probes = [client.submit(timed_run, RunTask(r.run_id, r.scenario),
                                            pure=False).result() for r in points]
                    over = [w - s for w, s, _ in probes]
                    cpu_share = sum(c for *_, c in probes) / sum(w for w, *_ in probes)
                    print(f"per-run overhead in a worker (wall - the steps' own), "
                          f"{len(probes)} runs: mean {1e3 * sum(over) / len(over):.1f} ms, "
                          f"max {1e3 * max(over):.1f} ms (target <= 30 ms; the worker had "
                          f"{100 * cpu_share:.0f} % of a CPU)")
                    # the same scenarios for one step: everything but the steps, in CPU time
                    ones = [client.submit(timed_run, RunTask(r.run_id, r.scenario.replace(
                        duration=r.scenario.h)), pure=False).result() for r in points]
                    print(f"  one-step runs of the same scenarios: wall "
                          f"{1e3 * sum(w for w, *_ in ones) / len(ones):.1f} ms, CPU "
                          f"{1e3 * sum(c for *_, c in ones) / len(ones):.1f} ms per run")
                    if profile:
                        print(client.submit(profile_runs, [RunTask(r.run_id, r.scenario)
                                                           for r in points],
                                            pure=False).result())
                cpu0 = client.run(cpu_seconds)
                t1 = time.perf_counter()
                rows = run_study(study, Path(d) / f"out{workers}", client=client,
                                 record="none", log=lambda m: None)
                wall = time.perf_counter() - t1
                cpu1 = client.run(cpu_seconds)
            assert all(r["status"] == "completed" for r in rows), [r["message"] for r in rows]
            walls[workers] = wall
            per_step = 1e6 * wall * workers / steps
            cpu_us = 1e6 * sum(cpu1[w] - cpu0[w] for w in cpu1) / steps
            print(f"study, {workers} worker(s): {wall:7.2f} s wall, {n / wall:.3f} runs/s, "
                  f"{per_step:.3f} us/step per worker ({per_step / loop_us:.2f}x the compiled "
                  f"loop alone; target <= 1.3); workers' CPU {cpu_us:.3f} us/step "
                  f"({cpu_us / loop_cpu_us:.2f}x its CPU)")
        speedup = walls[1] / walls[2]
        print(f"speedup 2 workers / 1 worker: {speedup:.2f}x (target >= 1.8 on an idle machine; "
              "2 cores shared with whatever else runs)")
        t1000 = 1000 * walls[2] / n
        print(f"1000 such runs on 2 workers, extrapolated: {t1000:.0f} s = {t1000 / 60:.1f} min "
              "(target <= 5 min)")


if __name__ == "__main__":
    main()
