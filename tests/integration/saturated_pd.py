"""A third controller, written outside ``controllers/`` to the documented protocol only.

A PD law on the pose error with each component of tau saturated:

    tau = sat(J(eta)^T (K_p (eta_d - eta) + K_v (eta_d_dot - J(eta) nu)), tau_max)

It has ``reset``, ``step``, ``diagnostics``, ``max_step``, ``write_parts`` and the compiled
loop's ``kernel_args`` / ``sync_from_kernel`` (:mod:`controllers.protocol`), and its own
numba kernel, which both ``step`` and the loop step call, so the Python step and the
compiled one give the same floats. Nothing of ``cosim`` names it: the master's compiled loop
takes it through the protocol.
"""

from __future__ import annotations

import math

import numpy as np

from controllers import protocol as R
from controllers.jit import kernel

# the part of ``out`` each value goes to: the saturated tau, the unsaturated PD term, s
_TAU, _PD, _S = 0, 6, 12


@kernel
def saturated_pd(eta, nu, eta_d, eta_d_dot, kp, kv, tau_max, out):
    """Fill out[_TAU], out[_PD], out[_S] (the pose error) for one step."""
    cph, sph = math.cos(eta[3]), math.sin(eta[3])
    cth, sth = math.cos(eta[4]), math.sin(eta[4])
    cps, sps = math.cos(eta[5]), math.sin(eta[5])
    J = np.zeros((6, 6))
    J[0, 0] = cps * cth
    J[0, 1] = -sps * cph + cps * sth * sph
    J[0, 2] = sps * sph + cps * cph * sth
    J[1, 0] = sps * cth
    J[1, 1] = cps * cph + sph * sth * sps
    J[1, 2] = -cps * sph + sth * sps * cph
    J[2, 0] = -sth
    J[2, 1] = cth * sph
    J[2, 2] = cth * cph
    J[3, 3] = 1.0
    J[3, 4] = sph * sth / cth
    J[3, 5] = cph * sth / cth
    J[4, 4] = cph
    J[4, 5] = -sph
    J[5, 4] = sph / cth
    J[5, 5] = cph / cth
    f = np.empty(6)
    for i in range(6):
        eta_dot = 0.0
        for j in range(6):
            eta_dot += J[i, j] * nu[j]
        e = eta_d[i] - eta[i]
        out[_S + i] = e
        f[i] = kp[i] * e + kv[i] * (eta_d_dot[i] - eta_dot)
    for i in range(6):
        v = 0.0
        for j in range(6):
            v += J[j, i] * f[j]
        out[_PD + i] = v
        out[_TAU + i] = min(max(v, -tau_max[i]), tau_max[i])


@kernel
def saturated_pd_loop_step(t, eta, nu, eta_d, eta_d_dot, eta_d_ddot, args, ctrl, fnn, s):
    """Run the compiled loop's step (the protocol of controllers.protocol.KernelController)."""
    kp, kv, tau_max, out = args
    for i in range(6):
        if not (math.isfinite(eta[i]) and math.isfinite(nu[i]) and math.isfinite(eta_d[i])
                and math.isfinite(eta_d_dot[i])):
            return 1  # not an ordinary step: step() refuses it in Python
    saturated_pd(eta, nu, eta_d, eta_d_dot, kp, kv, tau_max, out)
    for i in range(6):
        ctrl[R.TAU + i] = out[_TAU + i]
        ctrl[R.TAU_PD + i] = out[_PD + i]
        ctrl[R.F_HAT + i] = 0.0
        ctrl[R.ALPHA + i] = 0.0
        s[i] = out[_S + i]
    for i in range(len(R.FNN_FIELDS)):
        fnn[i] = 0.0
    return R.STEP_OK


class SaturatedPD:
    """The saturated PD controller of the module docstring (gains per component of eta)."""

    def __init__(self, kp=(500.0, 500.0, 500.0, 2e4, 2e4, 2e4),
                 kv=(4e3, 4e3, 4e3, 8e4, 8e4, 8e4),
                 tau_max=(1500.0, 1500.0, 1500.0, 4e3, 4e3, 4e3)) -> None:
        self.kp, self.kv, self.tau_max = (np.array(x, dtype=float) for x in (kp, kv, tau_max))
        self._out = np.zeros(18)

    def reset(self) -> None:
        self._out[:] = 0.0

    def step(self, t, eta, nu, eta_d, eta_d_dot, eta_d_ddot):
        arrays = [np.asarray(a, dtype=float) for a in (eta, nu, eta_d, eta_d_dot)]
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise ValueError("SaturatedPD needs finite measurements and references")
        saturated_pd(*arrays, self.kp, self.kv, self.tau_max, self._out)
        return self._out[_TAU : _TAU + 6].copy()

    def diagnostics(self):
        o = self._out
        return {"tau_pd": o[_PD : _PD + 6].copy(), "s": o[_S : _S + 6].copy(), "b_norm": 0.0}

    def write_parts(self, ctrl, fnn):
        o = self._out
        ctrl[R.TAU : R.TAU + 6] = o[_TAU : _TAU + 6]
        ctrl[R.TAU_PD : R.TAU_PD + 6] = o[_PD : _PD + 6]
        ctrl[R.F_HAT : R.F_HAT + 6] = 0.0
        ctrl[R.ALPHA : R.ALPHA + 6] = 0.0
        fnn[:] = 0.0
        return math.hypot(*o[_S : _S + 6].tolist()), 0

    def max_step(self, M):
        lam = np.linalg.eigvals(np.linalg.solve(np.asarray(M, float), np.diag(self.kv)))
        return float(2.0 / np.max(np.abs(lam)))

    def kernel_args(self):
        return saturated_pd_loop_step, (self.kp, self.kv, self.tau_max, self._out)

    def sync_from_kernel(self) -> None:
        pass  # the kernel keeps nothing but the last step's parts, in self._out
