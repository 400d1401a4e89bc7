"""Per-step cost of the controllers, compiled and interpreted, and the JIT break-even.

    python benchmarks/bench_controllers.py [--repeat N] [--startup-runs N]

Measures us per AdaptiveFNNController.step (learning on: weight law and projection every step,
growth check every step) at 0, 50, 200 and 500 rules with the 20-input default, and per
PDController.step, with the compiled kernels; the numpy reference backend and the numpy
kinematics alone are measured in the same run as the yardstick. Target (issue 3): <= 20 us per
adaptive step at 200 rules.

Then the numbers behind controllers.jit's policy: the same steps with the kernels interpreted
(0, 10, 50, 200 rules), the start-up of the compiled kernels in fresh processes (import numba,
first calls served from numba's on-disk cache; median of --startup-runs), and the break-even
step count of each row: start-up / (interpreted - compiled). Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from controllers import AdaptiveFNNController, PDController, jit
from controllers.kinematics import J, J_dot, J_inv

#: A fresh process: the start-up of the compiled kernels, split into its parts [s].
STARTUP_CODE = """
import json, time
import numpy as np
from controllers import AdaptiveFNNController, PDController, jit
z = np.zeros(6)
eta_d = np.array([1.0, 0, 0, 0, 0, 0])
a, p = AdaptiveFNNController(), PDController()
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
assert jit.compile_kernels()
a.step(0.0, z, z, eta_d, z, z)
a.step(0.01, z, z, eta_d, z, z)
p.step(0.0, z, z, eta_d, z, z)
t2 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "first_calls": t2 - t1, "total": t2 - t0}))
"""


def startup_cost(runs: int) -> dict[str, float]:
    """Median over fresh processes of numba's import and the first (cached) kernel calls [s]."""
    root = Path(__file__).resolve().parent.parent
    path = os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])
    env = dict(os.environ, PYTHONPATH=path)
    env.pop(jit.ENV_VAR, None)
    out = []
    for _ in range(runs + 1):  # the first one fills numba's cache if it is empty
        proc = subprocess.run([sys.executable, "-c", STARTUP_CODE], env=env, check=True,
                              capture_output=True, text=True)
        out.append(json.loads(proc.stdout))
    return {k: float(np.median([o[k] for o in out[1:]])) for k in out[0]}


def make_inputs(n: int, seed: int = 0) -> list[tuple[np.ndarray, ...]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        eta = rng.uniform(-1, 1, 6) * [50, 50, 10, 0.1, 0.1, 3]
        nu = np.array([2.0, 0, 0, 0, 0, 0]) + rng.normal(0, 0.05, 6)
        eta_d = eta + rng.normal(0, 0.2, 6) * [1, 1, 1, 0.05, 0.05, 0.05]
        eta_d_dot = np.array([2.0, 0, 0, 0, 0, 0]) + rng.normal(0, 0.05, 6)
        eta_d_ddot = rng.normal(0, 0.01, 6)
        out.append((eta, nu, eta_d, eta_d_dot, eta_d_ddot))
    return out


def prefill(ctrl: AdaptiveFNNController, n_rules: int, seed: int = 1) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(n_rules):
        ctrl.fnn.add_rule(rng.uniform(-1, 1, ctrl.config.n_inputs), rng.normal(0, 100, 6))


def time_steps(ctrl, inputs, repeat: int) -> tuple[float, float]:
    """Best-of-``repeat`` mean us per step (wall, and CPU time of this process)."""
    best = np.inf
    best_cpu = np.inf
    t = 0.0
    for _ in range(repeat):
        t0 = time.perf_counter()
        c0 = time.process_time()
        for args in inputs:
            t += 0.01
            ctrl.step(t, *args)
        best = min(best, (time.perf_counter() - t0) / len(inputs))
        best_cpu = min(best_cpu, (time.process_time() - c0) / len(inputs))
    return best * 1e6, best_cpu * 1e6


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--startup-runs", type=int, default=5)
    a = p.parse_args()
    inputs = make_inputs(a.steps)
    load = os.getloadavg()

    # the kernels interpreted (AUV_COSIM_JIT=never keeps the policy from compiling them)
    os.environ[jit.ENV_VAR] = "never"
    interp_inputs = inputs[:200]
    interpreted = {}
    pd = PDController()
    pd.step(0.0, *inputs[0])
    interpreted["PDController.step"] = time_steps(pd, interp_inputs, 3)[1]
    for n in (0, 10, 50, 200):
        ctrl = AdaptiveFNNController(max_rules=max(n, 1))
        prefill(ctrl, n)
        if n == 0:
            ctrl = AdaptiveFNNController(k_e=1e12)
        interpreted[f"AdaptiveFNNController.step, {n:3d} rules"] = time_steps(
            ctrl, interp_inputs, 3)[1]
        assert ctrl.n_rules == n
    del os.environ[jit.ENV_VAR]
    assert jit.compile_kernels()

    # warm-up: JIT (cached on disk after the first run) and caches
    for backend in ("numba", "numpy"):
        AdaptiveFNNController(backend=backend).step(0.0, *inputs[0])
        PDController(backend=backend).step(0.0, *inputs[0])

    rows = []
    for backend in ("numba", "numpy"):
        pd = PDController(backend=backend)
        rows.append((f"PDController.step ({backend})", time_steps(pd, inputs, a.repeat)))
    for n in (0, 50, 200, 500):
        for backend in ("numba", "numpy"):
            if backend == "numpy" and n == 500:
                continue
            ctrl = AdaptiveFNNController(backend=backend, max_rules=max(n, 1))
            prefill(ctrl, n)
            if n == 0:  # no rules and no growth: max_rules = 0 would change M_k, so block growth
                ctrl = AdaptiveFNNController(backend=backend, k_e=1e12)
            reps = a.repeat if backend == "numba" else max(1, a.repeat // 3)
            us = time_steps(ctrl, inputs, reps)
            assert ctrl.n_rules == n
            rows.append((f"AdaptiveFNNController.step, {n:3d} rules ({backend})", us))

    eta, nu = inputs[0][0], inputs[0][1]
    n = 20000
    t0 = time.perf_counter()
    c0 = time.process_time()
    for _ in range(n):
        J(eta), J_inv(eta), J_dot(eta, J(eta) @ nu)
    rows.append(
        (
            "numpy J, J_inv, J_dot (reference kinematics)",
            ((time.perf_counter() - t0) / n * 1e6, (time.process_time() - c0) / n * 1e6),
        )
    )

    width = max(len(r[0]) for r in rows)
    print(f"load average before the run: {load[0]:.2f} (2 cores; others share them)")
    print(f"{'operation':{width}s}  wall us/step  CPU us/step")
    for name, (us, cpu) in rows:
        print(f"{name:{width}s}  {us:12.2f}  {cpu:11.2f}")
    d = {name: cpu for name, (_, cpu) in rows}
    print("\nfigures below use the CPU time (robust to other processes on the cores)")
    a200 = d["AdaptiveFNNController.step, 200 rules (numba)"]
    print(
        f"\nadaptive step at 200 rules: {a200:.2f} us (target <= 20 us); "
        f"numpy/numba ratio at 200 rules: "
        f"{d['AdaptiveFNNController.step, 200 rules (numpy)'] / a200:.1f}x"
    )
    per_rule = (
        d["AdaptiveFNNController.step, 500 rules (numba)"]
        - d["AdaptiveFNNController.step,   0 rules (numba)"]
    ) / 500
    print(f"marginal cost per rule (numba, 20 inputs, 6 outputs): {per_rule * 1000:.1f} ns")

    start = startup_cost(a.startup_runs)
    print(f"\nstart-up of the compiled kernels (fresh process, numba cache warm, median of "
          f"{a.startup_runs}): {start['total']:.3f} s = import numba {start['import']:.3f} s + "
          f"first calls {start['first_calls']:.3f} s (controllers.jit.AUTO_BUDGET_S = "
          f"{jit.AUTO_BUDGET_S} s)")
    compiled_50_10 = {  # rows measured compiled above, or interpolated per rule
        "AdaptiveFNNController.step,  10 rules": d["AdaptiveFNNController.step,   0 rules (numba)"]
        + 10 * per_rule,
    }
    print(f"\n{'step (CPU us)':{width}s}  interpreted  compiled  break-even steps")
    for name, us in interpreted.items():
        comp = d.get(f"{name} (numba)", compiled_50_10.get(name))
        steps = start["total"] / ((us - comp) * 1e-6)
        print(f"{name:{width}s}  {us:11.1f}  {comp:8.2f}  {steps:16,.0f}")
    per_rule_i = (interpreted["AdaptiveFNNController.step, 200 rules"]
                  - interpreted["AdaptiveFNNController.step,   0 rules"]) / 200
    print(f"marginal cost per rule, interpreted: {per_rule_i:.2f} us")


if __name__ == "__main__":
    main()
