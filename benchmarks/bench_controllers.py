"""Per-step cost of the controllers (prints figures; asserts nothing).

    python benchmarks/bench_controllers.py [--repeat N]

Measures us per AdaptiveFNNController.step (learning on: weight law and projection every step,
growth check every step) at 0, 50, 200 and 500 rules with the 20-input default, and per
PDController.step; the numpy reference backend and the numpy kinematics alone are measured in
the same run as the yardstick. Target (issue 3): <= 20 us per adaptive step at 200 rules.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from controllers import AdaptiveFNNController, PDController
from controllers.kinematics import J, J_dot, J_inv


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
    a = p.parse_args()
    inputs = make_inputs(a.steps)
    load = os.getloadavg()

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


if __name__ == "__main__":
    main()
