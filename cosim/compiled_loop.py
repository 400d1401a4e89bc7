"""The master's compiled closed loop: many lockstep steps per call, the general loop's numbers.

:class:`cosim.master.Master` runs a step in Python (the general loop, any controller,
trajectory and current). When the kernels are compiled (:mod:`controllers.jit`), the
controller is a built-in one on its numba backend, and the trajectory and the current
can evaluate a block of times bit for bit (``evaluate_block``), it hands the ordinary
steps to :class:`CompiledLoop`: one call of a numba kernel runs up to a block of steps

1. step the FMU from the previous sample (its set, doStep and get functions called
   through their C pointers, statuses checked),
2. the controller's kernel on the FMU's outputs and the block's reference,
3. the sample's row: every channel of :data:`cosim.channels.CHANNELS` in one row of a
   (m, 82) block, as :class:`cosim.channels.StepRows` fills them,
4. the inputs of the next step (tau, current),

and the recorders get the block (``sample_block``, or one ``sample`` per row). The
kernel stops at anything that is not an ordinary step and reports it: a step where the
controller would add a rule or refuses its inputs (the master runs that step in
Python, exactly as the general loop does, and goes on), a non-finite tau, an FMU error
or warning, the end of the run or of the block (where the master calls the progress
callback and checks for a stop request). So every sample, event and outcome is the
general loop's; ``tests/integration/test_compiled_loop.py`` compares the recordings
byte for byte.

Two norms of a row (the position error and |s|) are computed by the driver with
:func:`math.hypot`, as the general loop does: numba has no n-argument hypot, and
``sqrt`` of a sum of squares differs from it in the last bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from controllers import _kernels as K
from controllers.jit import is_compiled, kernel
from cosim.channels import CHANNELS

__all__ = ["N_FIELDS", "CompiledLoop", "compiled_loop_for"]

#: Fields of one sample row: the channels of CHANNELS one after the other.
N_FIELDS = sum(len(ch.fields) for ch in CHANNELS)
_OFFSETS = np.cumsum([0] + [len(ch.fields) for ch in CHANNELS])
_STATE, _REF, _CTRL, _ERR, _FNN, _CUR = (int(o) for o in _OFFSETS[:-1])
assert N_FIELDS == _CUR + 4

# what a kernel call ended with (the FMU is at sample ``k`` unless said otherwise)
DONE = 0  # sample n_steps recorded: the run is complete
BLOCK_END = 1  # sample k_last recorded; the step from it is owed (pending)
CTRL_STOP = 2  # the controller's kernel did not give an ordinary step at k: run k in Python
TAU_NONFINITE = 3  # sample k recorded with a NaN or infinite tau
FMU_SET, FMU_DO_STEP, FMU_GET, FMU_TERMINATE = 4, 5, 6, 7  # the step from sample k failed
WARNED = 8  # the step into k logged a warning; sample k not yet computed
PAUSED = 9  # stepped past k_last into k (``step_after_last``); sample k not yet computed

CTRL_PD, CTRL_ADAPTIVE = 0, 1

#: Steps per kernel call (recorders with ``sample_block``); fewer when a recorder takes one
#: sample at a time (e.g. a live view pacing the run), so a stop request is seen soon.
BLOCK_STEPS = 1024
PER_SAMPLE_BLOCK_STEPS = 32


@kernel
def _sample(k, t0, h, i, state, ref_block, cur_block, rows, s_rows, kind, lam, Kd, P, C,
            inv_sig2, W, psi, out, n_rules, base_flags, gamma_w, max_rules, cstate):
    """Sample ``k`` into ``rows[i]``; return the controller kernel's status (OK: row written).

    ``cstate`` holds the controller's step state (has a previous step, its time, ||b||,
    outputs projected); it is updated only by an ordinary step.
    """
    t = t0 + k * h
    ref = ref_block[i]
    eta = state[0:6]
    nu = state[6:12]
    eta_d = ref[0:6]
    n_proj = 0
    if kind == CTRL_ADAPTIVE:
        dt = t - cstate[1] if cstate[0] != 0.0 else 0.0
        flags = base_flags
        if gamma_w > 0.0 and n_rules < max_rules:
            flags |= K.FLAG_GROW
        status, nb, n_proj = K.adaptive_step(
            eta, nu, eta_d, ref[6:12], ref[12:18], P, C, inv_sig2, W, psi, out, n_rules,
            flags, gamma_w * dt,
        )
    else:
        status, nb = K.pd_step(eta, nu, eta_d, ref[6:12], ref[12:18], lam, Kd, out)
    if status != K.OK:
        return status
    cstate[0] = 1.0
    cstate[1] = t
    cstate[2] = nb
    cstate[3] = n_proj
    row = rows[i]
    for c in range(18):
        row[_STATE + c] = state[c]
        row[_REF + c] = ref[c]
    for c in range(6):
        row[_CTRL + c] = out[K.TAU + c]
        row[_CTRL + 6 + c] = out[K.TAU_PD + c]
        row[_CTRL + 12 + c] = out[K.F_HAT + c]
        row[_CTRL + 18 + c] = out[K.ALPHA + c]
        row[_ERR + c] = eta_d[c] - eta[c]
        row[_FNN + 2 + c] = out[K.W_NORMS + c]
        s_rows[i, c] = out[K.S + c]
    row[_ERR + 6] = 0.0  # the norms: math.hypot in the driver
    row[_ERR + 7] = 0.0
    row[_FNN] = n_rules if kind == CTRL_ADAPTIVE else 0
    row[_FNN + 1] = nb
    row[_FNN + 8] = 0  # rules added: an ordinary step adds none
    row[_FNN + 9] = n_proj
    speed = cur_block[i, 0]
    direction = cur_block[i, 1]
    row[_CUR] = speed
    row[_CUR + 1] = direction
    row[_CUR + 2] = speed * math.cos(direction)
    row[_CUR + 3] = speed * math.sin(direction)
    return K.OK


@kernel
def _after_sample(k, n_steps, i, out, inputs, cur_block):
    """After sample k: the code that ends the call there, or -1 (inputs of the step written)."""
    if k == n_steps:
        return DONE
    for c in range(6):
        if not math.isfinite(out[K.TAU + c]):
            return TAU_NONFINITE
    for c in range(6):
        inputs[c] = out[K.TAU + c]
    inputs[6] = cur_block[i, 0]
    inputs[7] = cur_block[i, 1]
    return -1


@kernel
def _run_fmi2(fset, fdo, fget, comp, a_vr_in, n_in, a_buf_in, a_vr_out, n_out, a_buf_out,
              inputs, state, warn, k, pending, k_last, step_after_last, n_steps, t0, h, ref_block,
              cur_block, rows, s_rows, kind, lam, Kd, P, C, inv_sig2, W, psi, out, n_rules,
              base_flags, gamma_w, max_rules, cstate):
    """Run steps of an FMI 2.0 plant from sample ``k``; return (code, k, FMI status, rows)."""
    kbase = k
    warn_seen = warn[0]
    while True:
        if pending:
            tp = t0 + (k - 1) * h
            st = fset(comp, a_vr_in, n_in, a_buf_in)
            if st > 1:
                return FMU_SET, k - 1, st, k - kbase
            st = fdo(comp, tp, h, 1)
            if st > 1:
                return FMU_DO_STEP, k - 1, st, k - kbase
            st = fget(comp, a_vr_out, n_out, a_buf_out)
            if st > 1:
                return FMU_GET, k - 1, st, k - kbase
            pending = False
            if warn[0] != warn_seen:
                return WARNED, k, 0, k - kbase
            if k > k_last:
                return PAUSED, k, 0, k - kbase
        i = k - kbase
        st = _sample(k, t0, h, i, state, ref_block, cur_block, rows, s_rows, kind, lam, Kd, P,
                     C, inv_sig2, W, psi, out, n_rules, base_flags, gamma_w, max_rules, cstate)
        if st != K.OK:
            return CTRL_STOP, k, st, i
        code = _after_sample(k, n_steps, i, out, inputs, cur_block)
        if code >= 0:
            return code, k, 0, i + 1
        pending = True
        if k == k_last and not step_after_last:
            return BLOCK_END, k, 0, i + 1
        k += 1


@kernel
def _run_fmi3(fset, fdo, fget, comp, a_vr_in, n_in, a_buf_in, a_vr_out, n_out, a_buf_out,
              a_flags, flags, a_last, inputs, state, warn, k, pending, k_last, step_after_last,
              n_steps, t0, h, ref_block, cur_block, rows, s_rows, kind, lam, Kd, P, C, inv_sig2,
              W, psi, out, n_rules, base_flags, gamma_w, max_rules, cstate):
    """:func:`_run_fmi2` for an FMI 3.0 plant (``flags``: event, terminate, early return)."""
    kbase = k
    warn_seen = warn[0]
    while True:
        if pending:
            tp = t0 + (k - 1) * h
            st = fset(comp, a_vr_in, n_in, a_buf_in, n_in)
            if st > 1:
                return FMU_SET, k - 1, st, k - kbase
            st = fdo(comp, tp, h, True, a_flags, a_flags + 1, a_flags + 2, a_last)
            if st > 1:
                return FMU_DO_STEP, k - 1, st, k - kbase
            if flags[1] != 0:
                return FMU_TERMINATE, k - 1, st, k - kbase
            st = fget(comp, a_vr_out, n_out, a_buf_out, n_out)
            if st > 1:
                return FMU_GET, k - 1, st, k - kbase
            pending = False
            if warn[0] != warn_seen:
                return WARNED, k, 0, k - kbase
            if k > k_last:
                return PAUSED, k, 0, k - kbase
        i = k - kbase
        st = _sample(k, t0, h, i, state, ref_block, cur_block, rows, s_rows, kind, lam, Kd, P,
                     C, inv_sig2, W, psi, out, n_rules, base_flags, gamma_w, max_rules, cstate)
        if st != K.OK:
            return CTRL_STOP, k, st, i
        code = _after_sample(k, n_steps, i, out, inputs, cur_block)
        if code >= 0:
            return code, k, 0, i + 1
        pending = True
        if k == k_last and not step_after_last:
            return BLOCK_END, k, 0, i + 1
        k += 1


_EMPTY2 = np.zeros((1, 1))
_EMPTY1 = np.zeros(1)


class CompiledLoop:
    """Runs ordinary steps of one closed loop in the compiled kernel (see the module docstring).

    Build it with :func:`compiled_loop_for`; :meth:`advance` runs and records a block.
    """

    def __init__(self, plant: Any, controller: Any, trajectory: Any, current: Any,
                 recorders: Sequence[Any], t0: float, h: float, n_steps: int) -> None:
        self.plant = plant
        self.controller = controller
        self.trajectory = trajectory
        self.current = current
        self.t0, self.h, self.n_steps = float(t0), float(h), int(n_steps)
        self._fmu_args = plant.compiled_step_args()
        self._fmi3 = plant.fmi_version == "3.0"
        self._blocks = [rec.sample_block for rec in recorders if hasattr(rec, "sample_block")]
        self._samples = [rec.sample for rec in recorders if not hasattr(rec, "sample_block")]
        self.max_block = PER_SAMPLE_BLOCK_STEPS if self._samples else BLOCK_STEPS
        self._block = self.max_block
        m = self.max_block
        self._times = np.empty(m)
        self._ref = np.empty((m, 18))
        self._cur = np.empty((m, 2))
        self._rows = np.zeros((m, N_FIELDS))
        self._s = np.zeros((m, 6))
        self._cstate = np.zeros(4)
        self._ks = np.arange(m, dtype=np.float64)

    def _controller_args(self) -> tuple[Any, ...]:
        ctrl = self.controller
        cs = self._cstate
        cs[0] = 0.0 if ctrl._t_prev is None else 1.0
        cs[1] = 0.0 if ctrl._t_prev is None else ctrl._t_prev
        if hasattr(ctrl, "fnn"):  # the adaptive controller
            fnn, cfg = ctrl.fnn, ctrl.config
            return (CTRL_ADAPTIVE, _EMPTY1, _EMPTY1, ctrl._P, fnn._C, fnn._inv_sig2, fnn._W,
                    fnn._psi, ctrl._out, fnn._n, ctrl._flags, cfg.gamma_w, cfg.max_rules, cs)
        return (CTRL_PD, ctrl._lam, ctrl._K_d_flat, _EMPTY1, _EMPTY2, _EMPTY2, _EMPTY2, _EMPTY1,
                ctrl._out, 0, 0, 0.0, 0, cs)

    def _sync_controller(self) -> None:
        """Give the controller the state of its last ordinary step in the kernel."""
        ctrl, cs = self.controller, self._cstate
        if cs[0] != 0.0:
            ctrl._t_prev = float(cs[1])
            ctrl._b_norm = float(cs[2])
            if hasattr(ctrl, "fnn"):
                ctrl._n_proj = int(cs[3])
                ctrl._rules_added = 0

    def advance(
        self, k: int, pending: bool, k_last: int, step_after_last: bool
    ) -> tuple[int, int, int, int]:
        """Run samples ``k`` .. at most ``k_last`` and record them.

        Parameters
        ----------
        k : int
            Next sample; the FMU is at sample ``k - 1`` with the step owed if ``pending``,
            else at ``k``.
        pending : bool
            Whether the step from sample ``k - 1`` (inputs written) comes first.
        k_last : int
            Last sample of this call (``<= n_steps``).
        step_after_last : bool
            Also take the step from ``k_last`` (the call ends :data:`PAUSED` at
            ``k_last + 1``) instead of owing it (:data:`BLOCK_END`).

        Returns
        -------
        (code, k, status, n_rows)
            What ended the call (the module's codes), the sample it concerns, the FMI
            status of a failed call, and the samples recorded.
        """
        m = k_last - k + 1
        times = self._times[:m]
        np.multiply(self._ks[:m] + k, self.h, out=times)
        np.add(times, self.t0, out=times)  # t0 + k·h with the general loop's two roundings
        self.trajectory.evaluate_block(times, self._ref[:m])
        self.current.evaluate_block(times, self._cur[:m])
        plant = self.plant
        ctrl_args = self._controller_args()
        args = (*self._fmu_args, plant.inputs, plant.outputs, plant.warning_count, k, pending,
                k_last, step_after_last, self.n_steps, self.t0, self.h, self._ref, self._cur,
                self._rows, self._s, *ctrl_args)
        code, k_end, status, n = (_run_fmi3 if self._fmi3 else _run_fmi2)(*args)
        self._sync_controller()
        if n:
            self._record(k, n)
        return int(code), int(k_end), int(status), int(n)

    def tau(self) -> np.ndarray:
        """Return the tau of the controller's last step (6,)."""
        out = self.controller._out
        return np.array(out[K.TAU : K.TAU + 6])

    def _record(self, k0: int, n: int) -> None:
        rows = self._rows[:n]
        hypot = math.hypot
        err = _ERR
        rows[:, err + 6] = list(map(hypot, *rows[:, err : err + 3].T.tolist()))
        rows[:, err + 7] = list(map(hypot, *self._s[:n].T.tolist()))
        for sample_block in self._blocks:
            sample_block(k0, rows)
        if self._samples:
            cuts = _OFFSETS
            for i in range(n):
                r = rows[i]
                parts = [r[cuts[j] : cuts[j + 1]] for j in range(len(CHANNELS))]
                for sample in self._samples:
                    sample(k0 + i, parts)


def compiled_loop_for(plant: Any, controller: Any, trajectory: Any, current: Any,
                      recorders: Sequence[Any], t0: float, h: float,
                      n_steps: int) -> CompiledLoop | None:
    """Return a :class:`CompiledLoop` for this run, or None where the general loop must run.

    Needs compiled kernels, a built-in controller on its numba backend (exactly the
    classes, not subclasses, whose step the kernel reproduces), a trajectory and a current
    with ``evaluate_block``, and a plant that gives its step functions.
    """
    from controllers.adaptive import AdaptiveFNNController
    from controllers.pd import PDController

    if not is_compiled():
        return None
    if type(controller) not in (AdaptiveFNNController, PDController):
        return None
    if not getattr(controller, "_numba", False):
        return None
    if not (hasattr(trajectory, "evaluate_block") and hasattr(current, "evaluate_block")):
        return None
    if not hasattr(plant, "compiled_step_args"):
        return None
    return CompiledLoop(plant, controller, trajectory, current, recorders, t0, h, n_steps)
