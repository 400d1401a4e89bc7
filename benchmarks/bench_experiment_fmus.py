"""The whole experiment as FMUs against the Python runs: the 8 Table 1 runs at full length.

    python benchmarks/bench_experiment_fmus.py [--duration S] [--only NAME ...] [--step-only]

Per Table 1 scenario (``results/scenarios/*.toml``, 132,587 to 225,144 steps each):

1. the Python run (controller, reference and current in Python; the compiled loop);
2. the same scenario with ``[models] controller = "fmu"`` and ``mission = "fmu"`` (the
   controller and mission FMUs in our master, the general loop);
3. the Python run with ``coupling = "jacobi"`` (tau reaches the plant one step later, as in
   libcosim's fixed-step algorithm).

Printed per scenario: the final rule counts of 1 and 2, the relative differences of their RMS
and max position errors, the largest |eta_2 - eta_1| over the run (and whether every sample is
bit-identical), the wall times, and the RMS of 3 against 1 (how far the two couplings' RMS
errors differ). Then the cost of one controller step at 200 rules in the same process: the
Python kernel's ``AdaptiveFNNController.step`` and :class:`cosim.fmu_models.FMUController`'s
``step`` (set 30 inputs, fmi2DoStep, get 31 Reals and 3 Integers), best of 5 blocks of 20,000
steps with the inputs as the master passes them (views of its state and reference rows,
refilled before each step), and their ratio; then both controllers' loop step kernels (what
the master's compiled loop calls: the numba kernel, and the one that calls the controller FMU
through its C pointers) driven from compiled code over the same inputs. Issue 20's target:
the FMU's step costs no more than the Python kernel's.
Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cosim.run import run_scenario
from cosim.scenario import ModelsSpec, load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "results" / "scenarios"
ETA = ("x", "y", "z", "phi", "theta", "psi")


def eta_of(result) -> np.ndarray:
    return np.column_stack([result.data.column("/auv/state", n) for n in ETA])


def rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b) if b else abs(a - b)


def compare_table1(names: list[str], duration: float | None) -> None:
    print(f"{'run':20s} {'steps':>7s} {'rules py/fmu':>12s} {'dRMS rel':>9s} {'dmax rel':>9s} "
          f"{'max|deta|':>10s} {'bits':>5s} {'py s':>6s} {'fmu s':>6s} "
          f"{'RMS GS':>9s} {'RMS Jac':>9s} {'Jac/GS-1':>9s}")
    for name in names:
        base = load_scenario(SCENARIOS / f"{name}.toml", duration=duration)
        t = time.perf_counter()
        python = run_scenario(base)
        t_py = time.perf_counter() - t
        t = time.perf_counter()
        fmus = run_scenario(base.replace(models=ModelsSpec(controller="fmu", mission="fmu")))
        t_fmu = time.perf_counter() - t
        jacobi = run_scenario(base.replace(coupling="jacobi"))
        for r in (python, fmus, jacobi):
            assert r.status == "completed", r.message
        d_eta = float(np.max(np.abs(eta_of(fmus) - eta_of(python))))
        same = all(np.array_equal(v, fmus.data.signals[k], equal_nan=True)
                   for k, v in python.data.signals.items())
        mp, mf, mj = python.metrics, fmus.metrics, jacobi.metrics
        print(f"{name:20s} {base.n_steps:7d} {mp.final_rules:5d}/{mf.final_rules:<6d} "
              f"{rel(mf.rms_m, mp.rms_m):9.2e} {rel(mf.max_m, mp.max_m):9.2e} {d_eta:10.3e} "
              f"{'yes' if same else 'no':>5s} {t_py:6.1f} {t_fmu:6.1f} "
              f"{mp.rms_m:9.6f} {mj.rms_m:9.6f} {mj.rms_m / mp.rms_m - 1:+9.2e}", flush=True)


def _drive(n, t0, h, x, args, ctrl, fnn, s):
    """Call a loop step kernel on n rows of inputs (a template: controller_step is bound)."""
    bad = 0
    for k in range(n):
        r = x[k]
        bad += controller_step(t0 + k * h, r[0:6], r[6:12], r[12:18], r[18:24], r[24:30],  # noqa: F821
                               args, ctrl, fnn, s) != 0
    return bad


def kernel_costs(python, fmu, near: np.ndarray, t0: float, h: float, repeat: int) -> dict:
    """Best-of-repeat CPU µs per step of both loop step kernels, called from compiled code."""
    from controllers import jit

    rows = np.zeros(24), np.zeros(10), np.zeros(6)
    best = {}
    for label, c in (("python", python), ("fmu", fmu)):
        loop_step, args = c.kernel_args()
        drive = jit.bind(_drive, controller_step=loop_step)
        drive(1, t0, h, near, args, *rows)  # compile (or load from the cache)
        t1 = t0 + h
        times = []
        for _ in range(repeat):
            t = time.process_time()
            bad = drive(near.shape[0], t1, h, near, args, *rows)
            times.append((time.process_time() - t) / near.shape[0] * 1e6)
            t1 += near.shape[0] * h
            assert bad == 0, f"{label}: {bad} steps were not ordinary"
        best[label] = min(times)
    return best


def step_costs(rules: int = 200, steps: int = 20_000, repeat: int = 5) -> None:
    from controllers import AdaptiveFNNController, jit
    from cosim import fmu_path
    from cosim.fmu_models import FMUController
    from cosim.scenario import ControllerSpec

    jit.prepare(10**9)  # compile the kernels now, as a long run does
    rng = np.random.default_rng(1)
    grow = rng.uniform(-1.0, 1.0, (rules, 30)) * np.tile([2.0, 2.0, 2.0, 0.3, 0.3, 0.3], 5)
    near = np.empty((steps, 30))
    for k in range(steps):  # near a path at cruise: learning on, no rule added
        eta = rng.uniform(-1, 1, 6) * [50, 50, 10, 0.1, 0.1, 3]
        near[k] = np.concatenate([eta, [2.0, 0, 0, 0, 0, 0] + rng.normal(0, 0.05, 6),
                                  eta + rng.normal(0, 0.2, 6) * [1, 1, 1, .05, .05, .05],
                                  [2.0, 0, 0, 0, 0, 0] + rng.normal(0, 0.05, 6),
                                  rng.normal(0, 0.01, 6)])
    h = 0.01
    spec = ControllerSpec(kind="adaptive", options={"max_rules": rules})
    python = AdaptiveFNNController(max_rules=rules)
    with FMUController(spec, h, fmu_path("2.0", model="controller")) as fmu:
        fmu.reset()
        python.reset()
        k = 0
        for x in grow:  # the same rule base in both
            for c in (python, fmu):
                c.step(k * h, x[0:6], x[6:12], x[12:18], x[18:24], x[24:30])
            k += 1
        assert python.n_rules == fmu.diagnostics()["n_rules"] == rules
        # as in the master: the same views every step (eta, nu of one buffer, the reference's
        # three rows of another), refilled before each step (for both controllers alike)
        state, ref = np.zeros(12), np.zeros((3, 6))
        views = (state[0:6], state[6:12], ref[0], ref[1], ref[2])
        best = {"python": np.inf, "fmu": np.inf}
        for _ in range(repeat):
            for label, c in (("python", python), ("fmu", fmu)):
                step = c.step
                k0 = k
                t = time.process_time()
                for i in range(steps):
                    x = near[i]
                    state[:] = x[0:12]
                    ref.reshape(18)[:] = x[12:30]
                    step((k0 + i) * h, *views)
                best[label] = min(best[label], (time.process_time() - t) / steps * 1e6)
            k += steps
        assert python.n_rules == fmu.diagnostics()["n_rules"], "the rule bases drifted apart"
        kernels = kernel_costs(python, fmu, near, k * h, h, repeat)
    print(f"controller step at {rules} rules (CPU µs, best of {repeat} x {steps}), called from "
          f"Python: Python controller {best['python']:.2f}, FMUController.step {best['fmu']:.2f}, "
          f"ratio FMU/Python {best['fmu'] / best['python']:.2f}")
    print(f"  the loop step kernels, called from compiled code (as the master's compiled loop "
          f"does): Python controller {kernels['python']:.2f}, controller FMU "
          f"{kernels['fmu']:.2f}, ratio FMU/Python {kernels['fmu'] / kernels['python']:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=None, help="shorten every run [s]")
    ap.add_argument("--only", nargs="*", default=None, help="scenario names")
    ap.add_argument("--step-only", action="store_true", help="only the step cost")
    args = ap.parse_args()
    if not args.step_only:
        names = args.only or sorted(p.stem for p in SCENARIOS.glob("*.toml"))
        compare_table1(names, args.duration)
    step_costs()


if __name__ == "__main__":
    main()
