"""Drive a controller in a fresh process and save every step (run by test_ctrl_jit.py).

    python jit_probe.py CASE OUT.npz [--steps N] [--budget S] [--prepare N] [--compile]

The kernels' compiled state is process-wide, so each policy (``AUV_COSIM_JIT`` in the
environment, a smaller automatic budget, an announced run) gets a process of its own. Saves
``rows`` (per step: tau, the diagnostics' vectors and counters), the final weights and
centres; prints one JSON line: whether the kernels ended compiled, whether numba was imported,
the first step after which they were compiled, the rule count and the interpreted seconds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from controllers import AdaptiveFNNController, PDController, jit

VECTORS = ("tau", "tau_pd", "f_hat", "alpha", "s", "w_norms")
SCALARS = ("b_norm", "n_rules", "rules_added", "projection_active")


def random_args(rng: np.random.Generator, scale: float) -> tuple[np.ndarray, ...]:
    eta = rng.uniform(-1, 1, 6) * [50, 50, 10, 0.3, 0.3, 4]
    nu = rng.uniform(-1, 1, 6) * [2, 0.5, 0.5, 0.2, 0.2, 0.2] * scale
    eta_d = eta + rng.uniform(-1, 1, 6) * [5, 5, 2, 0.1, 0.1, 0.3] * scale
    eta_d_dot = rng.uniform(-1, 1, 6) * [2, 2, 0.5, 0.1, 0.1, 0.1] * scale
    eta_d_ddot = rng.uniform(-1, 1, 6) * [0.2, 0.2, 0.1, 0.05, 0.05, 0.05] * scale
    return eta, nu, eta_d, eta_d_dot, eta_d_ddot


def spd(seed: int) -> np.ndarray:
    a = np.random.default_rng(seed).normal(size=(6, 6))
    return 1e4 * (a @ a.T + 6 * np.eye(6))


#: case -> (controller factory, default steps, closed loop on the test plant?)
CASES = {
    # rule growth to a large network (small k_md), storage doubling, projection active
    "growth": (lambda: AdaptiveFNNController(k_md=0.02, max_rules=200, initial_capacity=4,
                                             gamma_w=1e5, M=[300.0] * 6), 500, False),
    # the tanh robust term with the eta inputs (wrapped psi)
    "tanh_eta": (lambda: AdaptiveFNNController(inputs="eta", robust="tanh", k_md=0.04,
                                               max_rules=120, initial_capacity=4, gamma_w=1e5),
                 500, False),
    # PD with a full symmetric positive definite K_d
    "pd": (lambda: PDController(K_d=spd(2)), 500, False),
    # the adaptive controller closing the loop around the test plant (feedback amplifies any
    # difference), growing rules in the tight turn (a 10 m radius after 10 m north)
    "closed_loop": (lambda: AdaptiveFNNController(k_md=0.01, gamma_w=1e4), 2000, True),
}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("case", choices=sorted(CASES))
    p.add_argument("out", type=Path)
    p.add_argument("--steps", type=int)
    p.add_argument("--budget", type=float, help="override jit.AUTO_BUDGET_S")
    p.add_argument("--prepare", type=int, help="call jit.prepare(N) first")
    p.add_argument("--compile", action="store_true", help="call jit.compile_kernels() first")
    a = p.parse_args()
    make, steps, closed = CASES[a.case]
    n = a.steps if a.steps is not None else steps
    if a.budget is not None:
        jit.AUTO_BUDGET_S = a.budget
    if a.prepare is not None:
        jit.prepare(a.prepare)
    compiled_by_call = jit.compile_kernels() if a.compile else None
    ctrl = make()
    rows = np.empty((n, 6 * len(VECTORS) + len(SCALARS)))
    switch = None
    h = 0.01
    if closed:
        from controllers_plant import TurnPath, step

        path = TurnPath(L1=10.0, R=10.0)
        e0, ed0, _ = path(0.0)
        x = np.zeros(12)
        x[:6] = e0
        x[6] = ed0[0]
    else:
        rng = np.random.default_rng(3)
    for k in range(n):
        t = k * h
        if closed:
            ed, edd, eddd = path(t)
            tau = ctrl.step(t, x[:6].copy(), x[6:].copy(), ed, edd, eddd)
            x = step(x, tau, t, h)
        else:
            ctrl.step(t, *random_args(rng, 0.3))
        d = ctrl.diagnostics()
        rows[k] = np.concatenate([d[v] for v in VECTORS] + [[d[s] for s in SCALARS]])
        if switch is None and jit.is_compiled():
            switch = k
    fnn = getattr(ctrl, "fnn", None)
    np.savez(
        a.out,
        rows=rows,
        W=np.zeros((0, 6)) if fnn is None else fnn.W_hat,
        C=np.zeros((0, 0)) if fnn is None else fnn.centres,
    )
    print(json.dumps({
        "compiled": jit.is_compiled(),
        "compile_kernels": compiled_by_call,
        "numba_imported": "numba" in sys.modules,
        "switch_step": switch,
        "n_rules": ctrl.n_rules,
        "projections": int(rows[:, -1].sum()),
        "interpreted_s": jit.interpreted_seconds(),
    }))


if __name__ == "__main__":
    main()
