"""Study throughput on a Dask LocalCluster of 1 and 2 workers, and the study machinery's overhead.

    python benchmarks/bench_study.py [--runs 8] [--duration 120]
    python benchmarks/bench_study.py --full [--runs 40] [--rounds 2] [--profile]

``--full`` times full-length metrics-only runs (``--record none``): ``--runs`` random draws
of ``results/montecarlo/study.toml`` (its four paths, both controllers, random vehicles and
currents; ``--runs`` / 8 draws per point). It prints runs per second with 1 and 2 workers,
µs per step per worker, the per-run overhead measured in a worker (a run's wall time minus
its steps' own, ``RunResult.loop_s``), the ratio to the compiled loop alone on the same
runs' vehicles, currents and paths, and the extrapolated wall time of 1000 such runs on 2
workers. ``--profile`` adds a cProfile of full-length runs in a worker process.

A study's wall time is its runs (first task submitted to last row in the table) and a part
it pays once however many runs it has (the folder and the table before; the Parquet file
and ``rms.png``, about 2 s, after). The per-step figures and the speedup are of the runs;
the once-per-study part is printed beside them, and the 1000-run figure is that part once
plus 1000 times a run. The machine's speed drifts (shared cores, other tenants): each
figure is timed once per round, the rounds in turns, and the best of each is kept, so a
ratio compares two figures timed minutes apart at most.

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
import math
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
    ap.add_argument("--rounds", type=int, default=2,
                    help="with --full: rounds of the timings, in turns (best of each)")
    ap.add_argument("--profile", action="store_true", help="with --full: cProfile in a worker")
    args = ap.parse_args()
    if args.full:
        full(args.runs or 40, max(1, args.rounds), args.profile)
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


def overhead_probes(client, points, profile: bool) -> None:
    """Print the per-run overhead in a worker (and with ``profile`` a cProfile of runs)."""
    probes = [client.submit(timed_run, RunTask(r.run_id, r.scenario), pure=False).result()
              for r in points]
    over = [w - s for w, s, _ in probes]
    cpu_share = sum(c for *_, c in probes) / sum(w for w, *_ in probes)
    print(f"per-run overhead in a worker (wall - the steps' own), {len(probes)} runs: mean "
          f"{1e3 * sum(over) / len(over):.1f} ms, max {1e3 * max(over):.1f} ms (target <= 30 ms; "
          f"the worker had {100 * cpu_share:.0f} % of a CPU)")
    # the same scenarios for one step: everything but the steps, in CPU time
    ones = [client.submit(timed_run, RunTask(r.run_id, r.scenario.replace(
        duration=r.scenario.h)), pure=False).result() for r in points]
    print(f"  one-step runs of the same scenarios: wall "
          f"{1e3 * sum(w for w, *_ in ones) / len(ones):.1f} ms, CPU "
          f"{1e3 * sum(c for *_, c in ones) / len(ones):.1f} ms per run")
    if profile:
        print(client.submit(profile_runs, [RunTask(r.run_id, r.scenario) for r in points],
                            pure=False).result())


def timed_study(study: Study, out: Path, workers: int, warm: list[RunTask],
                before=None) -> tuple[float, float, float]:
    """The study on a new ``workers``-worker LocalCluster, metrics only.

    Returns (wall, the runs' part of it, the workers' CPU time) [s]. The runs' part is from
    the first task submitted to the last row in the table (the study's progress callback is
    called once before the first task and once per row); the rest is once per study: the
    folder and the table before, the Parquet file and ``rms.png`` after.
    """
    with dask_client(workers) as client:
        for t in warm:
            client.run(run_task, t)
        if before is not None:
            before(client)
        marks: list[float] = []
        cpu0 = client.run(cpu_seconds)
        t1 = time.perf_counter()
        rows = run_study(study, out, client=client, record="none", log=lambda m: None,
                         progress=lambda *_: marks.append(time.perf_counter()))
        wall = time.perf_counter() - t1
        cpu1 = client.run(cpu_seconds)
    assert all(r["status"] == "completed" for r in rows), [r["message"] for r in rows]
    return wall, marks[-1] - marks[0], sum(cpu1[w] - cpu0[w] for w in cpu1)


def full(runs: int, rounds: int, profile: bool) -> None:
    from controllers import jit

    with tempfile.TemporaryDirectory() as d:
        study = monte_carlo_study(runs, Path(d))
        n = len(study.runs)
        steps = sum(r.scenario.n_steps for r in study.runs)
        print(f"{n} full-length runs of {MONTE_CARLO.relative_to(ROOT)} ({n // 8} draws x 4 "
              f"paths x 2 controllers), {steps} steps, {os.cpu_count()} CPUs (shared); "
              f"{rounds} rounds in turns (the loop alone, 1 worker, 2 workers), best of each")
        # one run per point for the overhead probes
        points = list({(r.values["path"], r.values["controller"]): r
                       for r in study.runs}.values())
        warm = [RunTask(f"warm-{r.run_id}", r.scenario.replace(duration=200.0))
                for r in points[:2]]
        jit.compile_kernels()
        for t in warm:
            run_task(t)
        # the machine's speed drifts (shared cores): every figure is timed once a round, the
        # rounds in turns, and each keeps its best; a ratio is of two bests
        loop = [math.inf, math.inf]  # wall, CPU [s]
        best = {w: [math.inf, math.inf, math.inf] for w in (1, 2)}  # wall, runs' part, CPU
        for rnd in range(rounds):
            # the compiled loop alone on every run's vehicle, current and path: a run's cost
            # per step depends on its draw (the adaptive controller's rule count)
            loop_s = loop_cpu = 0.0
            for r in study.runs:
                s, c, _ = compiled_loop_alone(r.scenario)
                loop_s, loop_cpu = loop_s + s, loop_cpu + c
            loop = [min(loop[0], loop_s), min(loop[1], loop_cpu)]
            line = [f"round {rnd + 1}: loop alone {1e6 * loop_s / steps:.3f} us/step"]
            for workers in (1, 2):
                before = ((lambda c: overhead_probes(c, points, profile))
                          if workers == 1 and rnd == 0 else None)
                got = timed_study(study, Path(d) / f"out{rnd}-{workers}", workers, warm, before)
                best[workers] = [min(a, b) for a, b in zip(best[workers], got, strict=True)]
                line.append(f"{workers} worker(s) {1e6 * got[1] * workers / steps:.3f} "
                            f"us/step per worker ({got[0]:.2f} s wall)")
            print("; ".join(line))
        loop_us, loop_cpu_us = 1e6 * loop[0] / steps, 1e6 * loop[1] / steps
        print(f"compiled loop alone (FMU, controller, reference, current, rows; this process), "
              f"the same {n} runs: {loop_us:.3f} us/step wall, {loop_cpu_us:.3f} CPU")
        for workers in (1, 2):
            wall, runs_s, cpu = best[workers]
            per_step = 1e6 * runs_s * workers / steps
            print(f"study, {workers} worker(s): {wall:7.2f} s wall = {runs_s:.2f} s of runs + "
                  f"{wall - runs_s:.2f} s once per study (folder and table before, Parquet and "
                  f"rms.png after); {n / runs_s:.3f} runs/s")
            print(f"  {per_step:.3f} us/step per worker ({per_step / loop_us:.2f}x the compiled "
                  f"loop alone; target <= 1.3); with the once-per-study part "
                  f"{1e6 * wall * workers / steps:.3f} ({wall * workers / loop[0]:.2f}x); workers' "
                  f"CPU {1e6 * cpu / steps:.3f} us/step ({cpu / loop[1]:.2f}x its CPU)")
        speedup = best[1][1] / best[2][1]
        print(f"speedup 2 workers / 1 worker: {speedup:.2f}x over the runs, "
              f"{best[1][0] / best[2][0]:.2f}x with the once-per-study part (target >= 1.8 on "
              "an idle machine; 2 cores shared with whatever else runs)")
        wall_2, runs_2, _ = best[2]
        t1000 = (wall_2 - runs_2) + 1000 * runs_2 / n
        print(f"1000 such runs on 2 workers, extrapolated: {t1000:.0f} s = {t1000 / 60:.1f} min "
              f"(target <= 5 min): {wall_2 - runs_2:.1f} s once + 1000 x {1e3 * runs_2 / n:.0f} "
              "ms")

if __name__ == "__main__":
    main()
