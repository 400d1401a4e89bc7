"""Per-step cost of the co-simulation master, split into FMU exchange, controller, recording.

Prints figures and ratios measured in the same run, beside fmpy.simulate_fmu's per-step cost
on the same FMU. Not a test: nothing here asserts a time.

    python benchmarks/bench_cosim.py            # per-step figures (about a minute)
    python benchmarks/bench_cosim.py --paper    # also time `auv-cosim paper --main-only`

It ends with the master's per-step cost with the FMI 2.0 and the FMI 3.0 FMU (the same plant
built twice), measured alternately in the same run.

Targets: the full loop (adaptive controller, MCAP recording of every signal, the paper's
scenario) at most 0.6 of simulate_fmu's per-step cost driving the plant alone (ratio <= 0.6);
`auv-cosim run` start-up (a 1 s run, wall time of the whole process) <= 0.4 s; the 8 main
paper runs <= 60 s.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cosim import fmu_path
from cosim.channels import CHANNELS, REFERENCE_TOPIC, STATE_TOPIC
from cosim.master import Master, PlantFMU
from cosim.observer import RunInfo
from cosim.paper import make_scenario
from cosim.recording import InMemoryRecorder, McapRecorder
from cosim.run import build_controller, build_current, build_trajectory, run_scenario


def best_of(fn, repeat: int = 3) -> float:
    return min(fn() for _ in range(repeat))


class ZeroController:
    def reset(self) -> None:
        pass

    def step(self, t, eta, nu, eta_d, eta_d_dot, eta_d_ddot):
        return np.zeros(6)

    def diagnostics(self):
        return {}


class StillReference:
    duration = 1e9

    def evaluate(self, t, out):
        out[:] = 0.0
        return out


class NoCurrent:
    def evaluate(self, t):
        return 0.0, 0.0


def time_simulate_fmu(fmu: Path, steps: int) -> float:
    """Wall time of one ``fmpy.simulate_fmu`` run of ``steps`` steps of 0.01 s [s]."""
    from fmpy import simulate_fmu

    t = time.perf_counter()
    simulate_fmu(str(fmu), stop_time=steps * 0.01, step_size=0.01, output_interval=0.01,
                 fmi_type="CoSimulation")
    return time.perf_counter() - t


def bench_simulate_fmu(fmu: Path, n: int, repeat: int = 3) -> tuple[float, float]:
    # slope between two lengths: the per-step cost without the fixed start-up; each length
    # keeps its own best (the best of a difference would favour a slow short run)
    a = best_of(lambda: time_simulate_fmu(fmu, n // 5), repeat)
    b = best_of(lambda: time_simulate_fmu(fmu, n), repeat)
    return (b - a) / (n - n // 5), b / n


def bench_exchange(plant: PlantFMU, n: int) -> tuple[float, float]:
    """Raw exchange_and_step loop, and the doStep alone."""
    def loop() -> float:
        plant.initialize(0.0, np.zeros(6), np.zeros(6))
        t = time.perf_counter()
        for k in range(n):
            plant.exchange_and_step(k * 0.01, 0.01)
        return (time.perf_counter() - t) / n

    def dostep_only() -> float:
        plant.initialize(0.0, np.zeros(6), np.zeros(6))
        fmu = plant._fmu
        f = fmu._functions["fmi2DoStep"]  # the bare ctypes function (no fmpy wrapper)
        c = fmu.component
        t = time.perf_counter()
        for k in range(n):
            f(c, k * 0.01, 0.01, 1)
        return (time.perf_counter() - t) / n

    return best_of(loop), best_of(dostep_only)


def bench_fmi_versions(n: int, rounds: int = 5) -> dict[str, tuple[float, float]]:
    """Per FMI version: (exchange_and_step loop, master loop with a zero controller) [s/step].

    The two FMUs are opened side by side and timed alternately, best of ``rounds`` each, so
    load changes of the shared machine hit both alike.
    """
    best: dict[str, list[float]] = {"2.0": [1.0, 1.0], "3.0": [1.0, 1.0]}
    with PlantFMU(fmu_path("2.0")) as p2, PlantFMU(fmu_path("3.0")) as p3:
        plants = {"2.0": p2, "3.0": p3}
        for _ in range(rounds):
            for version, plant in plants.items():
                plant.initialize(0.0, np.zeros(6), np.zeros(6))
                t = time.perf_counter()
                for k in range(n):
                    plant.exchange_and_step(k * 0.01, 0.01)
                best[version][0] = min(best[version][0], (time.perf_counter() - t) / n)
                loop = bench_master_loop(plant, n)
                best[version][1] = min(best[version][1], loop)
    return {v: (b[0], b[1]) for v, b in best.items()}


def bench_reset_vs_new(fmu: Path, plant: PlantFMU, n: int = 50) -> tuple[float, float]:
    """Cost of starting a run: fmi2Reset of a used instance vs a fresh PlantFMU."""
    plant.initialize(0.0, np.zeros(6), np.zeros(6))

    def reset() -> float:
        t = time.perf_counter()
        for _ in range(n):
            plant.initialize(0.0, np.zeros(6), np.zeros(6))
        return (time.perf_counter() - t) / n

    def fresh() -> float:
        t = time.perf_counter()
        for _ in range(n):
            with PlantFMU(fmu) as p:
                p.initialize(0.0, np.zeros(6), np.zeros(6))
        return (time.perf_counter() - t) / n

    return best_of(reset), best_of(fresh)


def bench_master_loop(plant: PlantFMU, n: int, recorders_factory=lambda: []) -> float:
    m = Master(plant)

    def run() -> float:
        recs = recorders_factory()
        t = time.perf_counter()
        m.run(controller=ZeroController(), trajectory=StillReference(), current=NoCurrent(),
              h=0.01, n_steps=n, eta0=np.zeros(6), nu0=np.zeros(6), recorders=recs)
        return (time.perf_counter() - t) / n

    return best_of(run)


def bench_controller(n: int) -> tuple[float, float, int]:
    """Adaptive and PD step cost on the inputs of a recorded closed-loop run."""
    scenario = make_scenario("triangle", "rounded", "adaptive", duration=n * 0.01)
    res = run_scenario(scenario)
    d = res.data
    eta = d.signals[STATE_TOPIC][:, 0:6].copy()
    nu = d.signals[STATE_TOPIC][:, 6:12].copy()
    ref = d.signals[REFERENCE_TOPIC].copy()
    out = {}
    for kind in ("adaptive", "pd"):
        ctrl = build_controller(make_scenario("triangle", "rounded", kind).controller)

        def run(ctrl=ctrl) -> float:
            # what the master does: step, then the parts written into the rows
            ctrl_row, fnn_row = np.zeros(24), np.zeros(10)
            ctrl.reset()
            t0 = time.perf_counter()
            for k in range(d.t.size):
                r = ref[k]
                ctrl.step(d.t[k], eta[k], nu[k], r[0:6], r[6:12], r[12:18])
                ctrl.write_parts(ctrl_row, fnn_row)
            return (time.perf_counter() - t0) / d.t.size

        out[kind] = best_of(run)
    return out["adaptive"], out["pd"], res.metrics.final_rules


def bench_recorders(n: int, tmp: Path, block_rows: int = 1000) -> tuple[float, float, float]:
    """One sample per recorder on the rows of a real run (what zstd compresses matters).

    Also McapRecorder.sample_block on the same rows, in blocks of ``block_rows`` (the
    kernels are compiled by then: the runs before were long enough).
    """
    data = run_scenario(make_scenario("rectangle", "rounded", "adaptive", duration=60.0)).data
    real = [[data.signals[ch.topic][k].copy() for ch in CHANNELS] for k in range(data.t.size)]
    block = np.ascontiguousarray([np.concatenate(real[k % len(real)]) for k in range(n + 1)])
    info = RunInfo(name="bench", t0=0.0, dt=0.01, n_steps=n, epoch_ns=0, channels=CHANNELS)

    def run(rec) -> float:
        rec.start(info)
        t = time.perf_counter()
        for k in range(n + 1):
            rec.sample(k, real[k % len(real)])
        dt = (time.perf_counter() - t) / (n + 1)
        rec.finish("completed")
        return dt

    def run_blocks(rec) -> float:
        rec.start(info)
        t = time.perf_counter()
        for k0 in range(0, n + 1, block_rows):
            rec.sample_block(k0, block[k0 : k0 + block_rows])
        dt = (time.perf_counter() - t) / (n + 1)
        rec.finish("completed")
        return dt

    mem = best_of(lambda: run(InMemoryRecorder()))
    mcap = best_of(lambda: run(McapRecorder(tmp / "bench.mcap")))
    mcap_block = best_of(lambda: run_blocks(McapRecorder(tmp / "bench.mcap")))
    return mem, mcap, mcap_block


class NullBlockRecorder:
    """Takes every block and drops it: the closed loop's own cost, without recording."""

    def start(self, info) -> None:
        pass

    def sample_block(self, k0, rows) -> None:
        pass

    def sample(self, k, rows) -> None:
        pass

    def event(self, event) -> None:
        pass

    def finish(self, status, message="") -> None:
        pass


def bench_compiled_loop(plant: PlantFMU, seconds: float) -> tuple[float, int]:
    """The compiled loop alone (FMU, adaptive controller, reference, current, rows, norms)."""
    scenario = make_scenario("rectangle", "rounded", "adaptive", duration=seconds)
    traj, cur = build_trajectory(scenario.trajectory), build_current(scenario.current)
    ctrl = build_controller(scenario.controller)
    eta0, nu0 = traj.start_state()
    n = int(round(seconds / 0.01))
    m = Master(plant)
    compiled = [0]

    def run() -> float:
        t = time.perf_counter()
        out = m.run(controller=ctrl, trajectory=traj, current=cur, h=0.01, n_steps=n,
                    eta0=eta0, nu0=nu0, recorders=[NullBlockRecorder()])
        dt = (time.perf_counter() - t) / n
        compiled[0] = out.compiled_samples
        return dt

    return best_of(run), compiled[0]


def bench_full(plant: PlantFMU, seconds: float, tmp: Path, fmu: Path, n_sim: int,
               rounds: int = 5) -> tuple[dict[str, float], dict[str, float]]:
    """Full adaptive loop (the paper's run_scenario): compiled and general, MCAP and memory.

    The variants and ``fmpy.simulate_fmu`` (key ``simulate_fmu``: its per-step slope between
    a run of ``n_sim`` steps and one of a fifth of that, each the best of its rounds) are
    timed in turns, ``rounds`` times, and each keeps its best: a load change of the shared
    machine then hits the loop and its yardstick alike. The general loop, 4x slower and
    no target, gets two rounds. A recording run keeps no rows in memory (``keep="metrics"``,
    as ``auv-cosim run --out`` runs); ``memory`` keeps every row and writes no file. Returns
    the seconds per step and the bytes per sample of each recording.
    """
    scenario = make_scenario("rectangle", "rounded", "adaptive", duration=seconds)
    n = int(round(seconds / 0.01))
    sizes: dict[str, float] = {}

    def run(out, compiled=True, keep="metrics", **mcap) -> float:
        if out is not None:
            # a new file, as a run usually writes: replacing last round's would time the
            # file system freeing its pages (tens of ms for a 40 MB file) as the run's
            out.unlink(missing_ok=True)
        recs = [] if out is None else [McapRecorder(out, **mcap)]
        t = time.perf_counter()
        run_scenario(scenario, recorders=recs, plant=plant, compiled=compiled, keep=keep)
        dt = (time.perf_counter() - t) / n
        if out is not None:
            sizes[out.stem] = out.stat().st_size / (n + 1)
        return dt

    variants = {
        "simulate_fmu_short": lambda: time_simulate_fmu(fmu, n_sim // 5),
        "simulate_fmu_long": lambda: time_simulate_fmu(fmu, n_sim),
        "mcap": lambda: run(tmp / "mcap.mcap"),
        "memory": lambda: run(None, keep="all"),
        "mcap_memory": lambda: run(tmp / "mcap_memory.mcap", keep="all"),
        "thread": lambda: run(tmp / "thread.mcap", compress_in_thread=True),
        "inline": lambda: run(tmp / "inline.mcap", compress_in_thread=False),
        "zstd1": lambda: run(tmp / "zstd1.mcap", compression_level=1),
        "zstd-1": lambda: run(tmp / "zstd-1.mcap", compression_level=-1),
        "general_mcap": lambda: run(tmp / "general_mcap.mcap", compiled=False),
        "general_memory": lambda: run(None, compiled=False, keep="all"),
    }
    best = dict.fromkeys(variants, math.inf)
    for r in range(rounds):
        for name, fn in variants.items():
            if name.startswith("general") and r >= 2:
                continue
            best[name] = min(best[name], fn())
    short, long = best.pop("simulate_fmu_short"), best.pop("simulate_fmu_long")
    best["simulate_fmu"] = (long - short) / (n_sim - n_sim // 5)
    return best, sizes


def bench_startup(tmp: Path, repeat: int = 5) -> float:
    """Median wall time of a whole `auv-cosim run` process for a 1 s run (imports, FMU, run).

    Python keeps the compiled bytecode of the modules it imports (``__pycache__``; pip
    writes it for an installed package at install time). An environment that sets
    PYTHONDONTWRITEBYTECODE (some CI and sandbox images do) would recompile this source
    tree's modules at every start, about 50 ms, which no installed copy pays: the variable
    is dropped here, and a first run writes the cache.
    """
    scenario = Path(__file__).resolve().parent.parent / "results/scenarios/triangle_adaptive.toml"
    cmd = [sys.executable, "-m", "cosim.cli", "run", str(scenario), "--duration", "1",
           "--out", str(tmp / "startup.mcap")]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)  # writes the cache
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--paper", action="store_true", help="also time the 8 main paper runs")
    ap.add_argument("--full-seconds", type=float, default=600.0,
                    help="simulated time of the full-loop runs (a paper run is 1000-3000 s)")
    args = ap.parse_args()
    n = args.steps
    n_full = int(round(args.full_seconds / 0.01))
    from controllers import jit

    jit.compile_kernels()  # steady-state figures; the start-up line measures a fresh process
    fmu = fmu_path()
    print(f"FMU: {fmu.name}; {n} steps of h = 0.01 s per figure, best of 3; "
          f"{os.cpu_count()} CPUs (shared)")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        sim_slope, sim_raw = bench_simulate_fmu(fmu, n)
        with PlantFMU(fmu) as plant:
            exch, dostep = bench_exchange(plant, n)
            t_reset, t_fresh = bench_reset_vs_new(fmu, plant)
            loop = bench_master_loop(plant, n)
            loop_mem = bench_master_loop(plant, n, lambda: [InMemoryRecorder()])
            ctrl_ad, ctrl_pd, rules = bench_controller(min(n, 6000))
            rec_mem, rec_mcap, rec_block = bench_recorders(n, tmp)
            loop_c, n_compiled = bench_compiled_loop(plant, args.full_seconds)
            full, sizes = bench_full(plant, args.full_seconds, tmp, fmu, n)
        startup = bench_startup(tmp)
        us = 1e6
        print(f"fmpy.simulate_fmu                     {sim_slope * us:8.2f} us/step "
              f"(slope; {sim_raw * us:.2f} incl. start-up)")
        print(f"FMU doStep alone (bare ctypes)        {dostep * us:8.2f} us/step")
        print(f"exchange: setReal + doStep + getReal  {exch * us:8.2f} us/step "
              f"(interface overhead {max(exch - dostep, 0) * us:.2f})")
        print(f"master loop, zero controller, no rec. {loop * us:8.2f} us/step "
              f"-> ratio to simulate_fmu {loop / sim_slope:.2f} (target <= 1)")
        print(f"  + in-memory recorder                {loop_mem * us:8.2f} us/step")
        print(f"start of a run: fmi2Reset {t_reset * 1e3:.3f} ms vs new instance (unzip, load, "
              f"instantiate) {t_fresh * 1e3:.3f} ms -> reset {t_fresh / t_reset:.0f}x faster")
        print(f"controller: adaptive step+write_parts {ctrl_ad * us:8.2f} us/step "
              f"({rules} rules at the end of {min(n, 6000) * 0.01:g} s)")
        print(f"controller: PD step+write_parts       {ctrl_pd * us:8.2f} us/step")
        print(f"recording: in-memory sample           {rec_mem * us:8.2f} us/step")
        print(f"recording: MCAP sample (real rows)    {rec_mcap * us:8.2f} us/step")
        print(f"recording: MCAP sample_block (same)   {rec_block * us:8.2f} us/step "
              f"(blocks of 1000 rows; x sample {rec_block / rec_mcap:.2f})")
        print(f"compiled loop alone (FMU, adaptive, reference, current, rows) "
              f"{loop_c * us:6.2f} us/step ({n_compiled} of {n_full + 1} samples compiled)")
        print(f"full loop, the paper's rectangle run with the adaptive controller, "
              f"{args.full_seconds:g} s ({n_full} steps):")
        print(f"  timed in turns with fmpy.simulate_fmu {full['simulate_fmu'] * us:.2f} us/step, "
              "best of 5 rounds each")
        sim = full["simulate_fmu"]
        print(f"full loop adaptive + MCAP             {full['mcap'] * us:8.2f} us/step "
              f"-> ratio to simulate_fmu {full['mcap'] / sim:.2f} (target <= 0.6; "
              f"{sizes['mcap']:.0f} B/sample; no rows kept in memory, as auv-cosim run)")
        print(f"  + every row kept in memory too      {full['mcap_memory'] * us:8.2f} us/step "
              f"(ratio {full['mcap_memory'] / sim:.2f})")
        print(f"  chunks on the worker thread         {full['thread'] * us:8.2f} us/step "
              f"(ratio {full['thread'] / sim:.2f})")
        default = "thread" if McapRecorder(tmp / "x").compress_in_thread else "inline"
        print(f"  chunks compressed inline            {full['inline'] * us:8.2f} us/step "
              f"(ratio {full['inline'] / sim:.2f}; default here: {default})")
        for level in ("1", "-1"):
            key = f"zstd{level}"
            print(f"  zstd level {level:>2} instead of CHUNK_COMPRESSION "
                  f"{full[key] * us:5.2f} us/step "
                  f"(ratio {full[key] / sim:.2f}; {sizes[key]:.0f} B/sample, "
                  f"{100 * (sizes[key] / sizes['mcap'] - 1):+.0f} %)")
        print(f"full loop adaptive, memory only       {full['memory'] * us:8.2f} us/step")
        print(f"general loop (compiled=False): MCAP {full['general_mcap'] * us:.2f}, memory only "
              f"{full['general_memory'] * us:.2f} us/step -> compiled "
              f"{full['general_mcap'] / full['mcap']:.1f}x / "
              f"{full['general_memory'] / full['memory']:.1f}x faster")
        versions = bench_fmi_versions(n)
        (e2, l2), (e3, l3) = versions["2.0"], versions["3.0"]
        print(f"FMI 2.0 vs FMI 3.0 FMU, alternately: exchange {e2 * us:.2f} vs {e3 * us:.2f} "
              f"us/step "
              f"(ratio 3.0/2.0 {e3 / e2:.2f}); master loop, zero controller {l2 * us:.2f} vs "
              f"{l3 * us:.2f} us/step (ratio {l3 / l2:.2f})")
        print(f"auv-cosim run start-up, a 1 s run     {startup:8.2f} s "
              "(median of 5; target <= 0.4)")
        if args.paper:
            from cosim.paper import run_paper

            t = time.perf_counter()
            run_paper(tmp / "paper", jobs=os.cpu_count() or 1, main_only=True,
                      log=lambda m: None)
            print(f"auv-cosim paper --main-only (8 runs + 8 regression runs, "
                  f"{os.cpu_count()} processes): {time.perf_counter() - t:.1f} s (target <= 60)")


if __name__ == "__main__":
    main()
