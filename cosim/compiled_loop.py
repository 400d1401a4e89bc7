"""The master's compiled closed loop: many lockstep steps per call, the general loop's numbers.

:class:`cosim.master.Master` runs a step in Python (the general loop, any controller,
trajectory and current). When the kernels are compiled (:mod:`controllers.jit`), the
controller gives a loop step kernel (``kernel_args()``, the protocol of
:class:`controllers.protocol.KernelController`: the built-in controllers on their numba
backend, or any controller written to it), and the trajectory and the current can evaluate
a block of times bit for bit (``evaluate_block``), it hands the ordinary steps to
:class:`CompiledLoop`: one call of a numba kernel runs up to a block of steps

1. step the FMU from the previous sample (its set, doStep and get functions called
   through their C pointers, statuses checked),
2. the controller's loop step kernel on the FMU's outputs and the block's reference, which
   fills the sample's control and learning rows,
3. the rest of the sample's row: every channel of the run side by side in one row of an
   (m, n_fields) block (:class:`cosim.channels.RowLayout`), as
   :class:`cosim.channels.StepRows` fills them,
4. the inputs of the next step (tau, current),

and the recorders get the block (``sample_block``, or one ``sample`` per row). The
kernel stops at anything that is not an ordinary step and reports it: a step where the
controller would add a rule or refuses its inputs (the master runs that step in
Python, exactly as the general loop does, and goes on), a non-finite tau, an FMU error
or warning, the end of the run or of the block (where the master calls the progress
callback and checks for a stop request). So every sample, event and outcome is the
general loop's; ``tests/integration/test_compiled_loop.py`` compares the recordings
message for message.

The loop is one template, :func:`_run`, compiled once per pair of controller kernel and FMI
version with both bound in (:func:`controllers.jit.bind`, which says why: a kernel passed
as an argument would be recompiled in every process), and runs without the GIL
(``release_gil``): the process's other threads, an MCAP recorder's chunk writer or a Dask
worker's event loop, run Python while a block of steps runs.

Two norms of a row (the position error and |s|) are computed by the driver with
:func:`math.hypot`, as the general loop does: numba has no n-argument hypot, and
``sqrt`` of a sum of squares differs from it in the last bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from controllers import jit
from controllers import protocol as R
from controllers.jit import is_compiled, kernel
from cosim.channels import (
    COL_CONTROL,
    COL_CONTROL_END,
    COL_DIRECTION,
    COL_ERROR,
    COL_FNN,
    COL_FNN_END,
    COL_REFERENCE,
    COL_SPEED,
    COL_STATE,
    COL_V_EAST,
    COL_V_NORTH,
    CONTROL_TOPIC,
    ERROR_TOPIC,
    IN_CURRENT_DIRECTION,
    IN_CURRENT_SPEED,
    IN_TAU,
    N_REFERENCE,
    OUT_ETA,
    OUT_NU,
    R_ETA_D,
    R_ETA_D_DDOT,
    R_ETA_D_DOT,
    RowLayout,
)
from cosim.observer import Channel

__all__ = ["CompiledLoop", "compiled_loop_for"]

# what a kernel call ended with (the FMU is at sample ``k`` unless said otherwise)
DONE = 0  # sample n_steps recorded: the run is complete
BLOCK_END = 1  # sample k_last recorded; the step from it is owed (pending)
CTRL_STOP = 2  # the controller's kernel did not give an ordinary step at k: run k in Python
TAU_NONFINITE = 3  # sample k recorded with a NaN or infinite tau
FMU_SET, FMU_DO_STEP, FMU_GET, FMU_TERMINATE = 4, 5, 6, 7  # the step from sample k failed
WARNED = 8  # the step into k logged a warning; sample k not yet computed
PAUSED = 9  # stepped past k_last into k (``step_after_last``); sample k not yet computed
STEPPED = -1  # (internal) the FMU step or the sample went through

#: Steps per kernel call (recorders with ``sample_block``); fewer when a recorder takes one
#: sample at a time (e.g. a live view pacing the run), so a stop request is seen soon.
BLOCK_STEPS = 1024
PER_SAMPLE_BLOCK_STEPS = 32


@kernel
def _step_fmi2(fmu, k, t0, h):
    """Step an FMI 2.0 plant from sample ``k - 1``: (STEPPED, 0) or (failure code, status)."""
    fset, fdo, fget, comp, a_vr_in, n_in, a_buf_in, a_vr_out, n_out, a_buf_out = fmu
    st = fset(comp, a_vr_in, n_in, a_buf_in)
    if st > 1:
        return FMU_SET, st
    st = fdo(comp, t0 + (k - 1) * h, h, 1)
    if st > 1:
        return FMU_DO_STEP, st
    st = fget(comp, a_vr_out, n_out, a_buf_out)
    if st > 1:
        return FMU_GET, st
    return STEPPED, 0


@kernel
def _step_fmi3(fmu, k, t0, h):
    """:func:`_step_fmi2` for an FMI 3.0 plant (``flags``: event, terminate, early return)."""
    (fset, fdo, fget, comp, a_vr_in, n_in, a_buf_in, a_vr_out, n_out, a_buf_out, a_flags,
     flags, a_last) = fmu
    st = fset(comp, a_vr_in, n_in, a_buf_in, n_in)
    if st > 1:
        return FMU_SET, st
    st = fdo(comp, t0 + (k - 1) * h, h, True, a_flags, a_flags + 1, a_flags + 2, a_last)
    if st > 1:
        return FMU_DO_STEP, st
    if flags[1] != 0:
        return FMU_TERMINATE, st
    st = fget(comp, a_vr_out, n_out, a_buf_out, n_out)
    if st > 1:
        return FMU_GET, st
    return STEPPED, 0


@kernel
def _write_row(row, cols, state, ref, speed, direction):
    """Fill the state, reference, error and current fields of a sample's row.

    The controller's kernel has filled the control and learning fields; the error's two
    norms are the driver's (module docstring).
    """
    c0 = cols[COL_STATE]
    for c in range(state.shape[0]):
        row[c0 + c] = state[c]
    c0 = cols[COL_REFERENCE]
    for c in range(N_REFERENCE):
        row[c0 + c] = ref[c]
    c0 = cols[COL_ERROR]
    for c in range(6):
        row[c0 + c] = ref[R_ETA_D + c] - state[OUT_ETA + c]  # eta_d - eta
    row[cols[COL_SPEED]] = speed
    row[cols[COL_DIRECTION]] = direction
    row[cols[COL_V_NORTH]] = speed * math.cos(direction)
    row[cols[COL_V_EAST]] = speed * math.sin(direction)


@kernel
def _after_sample(k, n_steps, row, cols, inputs, speed, direction):
    """After sample k: the code that ends the call there, or STEPPED (next inputs written)."""
    if k == n_steps:
        return DONE
    tau = cols[COL_CONTROL] + R.TAU
    for c in range(6):
        if not math.isfinite(row[tau + c]):
            return TAU_NONFINITE
    for c in range(6):
        inputs[IN_TAU + c] = row[tau + c]
    inputs[IN_CURRENT_SPEED] = speed
    inputs[IN_CURRENT_DIRECTION] = direction
    return STEPPED


# The two names the template :func:`_run` calls and :func:`controllers.jit.bind` binds: the
# FMI version's step (:func:`_step_fmi2`, :func:`_step_fmi3`) and the controller's loop step
# kernel. Unbound, they only say so.
def fmu_step(fmu: Any, k: int, t0: float, h: float) -> tuple[int, int]:
    """Step the plant (bound by :func:`controllers.jit.bind`)."""
    raise RuntimeError("compiled_loop._run is a template: compile it with controllers.jit.bind")


def controller_step(*args: Any) -> int:
    """Run the controller's loop step (bound by :func:`controllers.jit.bind`)."""
    raise RuntimeError("compiled_loop._run is a template: compile it with controllers.jit.bind")


def _run(fmu, inputs, state, warn, k, pending, k_last, step_after_last, n_steps, t0, h,
         ref_block, cur_block, rows, s_rows, cols, ctrl_args):
    """Run steps from sample ``k``; return (code, k, FMI status, rows recorded).

    A template: :func:`controllers.jit.bind` compiles it with ``fmu_step`` (the FMI
    version's :func:`_step_fmi2` or :func:`_step_fmi3`) and ``controller_step`` (the
    controller's loop step kernel) bound.
    """
    kbase = k
    warn_seen = warn[0]
    eta = state[OUT_ETA : OUT_ETA + 6]
    nu = state[OUT_NU : OUT_NU + 6]
    ctrl0, ctrl1 = cols[COL_CONTROL], cols[COL_CONTROL_END]
    fnn0, fnn1 = cols[COL_FNN], cols[COL_FNN_END]
    while True:
        if pending:
            code, st = fmu_step(fmu, k, t0, h)
            if code != STEPPED:
                return code, k - 1, st, k - kbase
            pending = False
            if warn[0] != warn_seen:
                return WARNED, k, 0, k - kbase
            if k > k_last:
                return PAUSED, k, 0, k - kbase
        i = k - kbase
        ref = ref_block[i]
        row = rows[i]
        st = controller_step(
            t0 + k * h, eta, nu, ref[R_ETA_D : R_ETA_D + 6], ref[R_ETA_D_DOT : R_ETA_D_DOT + 6],
            ref[R_ETA_D_DDOT : R_ETA_D_DDOT + 6], ctrl_args,
            row[ctrl0:ctrl1], row[fnn0:fnn1], s_rows[i],
        )
        if st != R.STEP_OK:
            return CTRL_STOP, k, st, i
        speed = cur_block[i, 0]
        direction = cur_block[i, 1]
        _write_row(row, cols, state, ref, speed, direction)
        code = _after_sample(k, n_steps, row, cols, inputs, speed, direction)
        if code != STEPPED:
            return code, k, 0, i + 1
        pending = True
        if k == k_last and not step_after_last:
            return BLOCK_END, k, 0, i + 1
        k += 1


class CompiledLoop:
    """Runs ordinary steps of one closed loop in the compiled kernel (see the module docstring).

    Build it with :func:`compiled_loop_for`; :meth:`advance` runs and records a block.
    """

    def __init__(self, plant: Any, controller: Any, trajectory: Any, current: Any,
                 recorders: Sequence[Any], channels: Sequence[Channel], t0: float, h: float,
                 n_steps: int) -> None:
        self.plant = plant
        self.controller = controller
        self.trajectory = trajectory
        self.current = current
        self.t0, self.h, self.n_steps = float(t0), float(h), int(n_steps)
        self._fmu_args = plant.compiled_step_args()
        self._fmu_step = _step_fmi3 if plant.fmi_version == "3.0" else _step_fmi2
        self._blocks = [rec.sample_block for rec in recorders if hasattr(rec, "sample_block")]
        self._samples = [rec.sample for rec in recorders if not hasattr(rec, "sample_block")]
        self.max_block = PER_SAMPLE_BLOCK_STEPS if self._samples else BLOCK_STEPS
        # |s| (math.hypot of six numbers per row, in Python) only if some recorder reads it
        self._s_norm_read = any(
            "s_norm" in getattr(rec, "fields_read", {ERROR_TOPIC: ("s_norm",)}).get(
                ERROR_TOPIC, ()) for rec in recorders)
        self.layout = layout = RowLayout(channels)
        self._cols = layout.kernel_columns()
        self._tau = layout.start(CONTROL_TOPIC) + R.TAU
        self._position_error = layout.column(ERROR_TOPIC, "position_error")
        self._e_x = layout.column(ERROR_TOPIC, "e_x")
        self._s_norm = layout.column(ERROR_TOPIC, "s_norm")
        m = self.max_block
        self._times = np.empty(m)
        self._ref = np.empty((m, N_REFERENCE))
        self._cur = np.empty((m, 2))
        self._rows = np.zeros((m, layout.n_fields))
        self._s = np.zeros((m, 6))
        self._steps = np.arange(m, dtype=np.float64)
        self._last_row = 0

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
        ctrl = self.controller
        given = ctrl.kernel_args()
        if given is None:
            raise RuntimeError(f"{type(ctrl).__name__}.kernel_args() gave a kernel when the run "
                               "started and None now (it must keep giving one)")
        loop_step, ctrl_args = given
        run = jit.bind(_run, release_gil=True, fmu_step=self._fmu_step,
                       controller_step=loop_step)
        m = k_last - k + 1
        times = self._times[:m]
        np.multiply(self._steps[:m] + k, self.h, out=times)
        np.add(times, self.t0, out=times)  # t0 + k·h with the general loop's two roundings
        self.trajectory.evaluate_block(times, self._ref[:m])
        self.current.evaluate_block(times, self._cur[:m])
        plant = self.plant
        code, k_end, status, n = run(
            self._fmu_args, plant.inputs, plant.outputs, plant.warning_count, k, pending,
            k_last, step_after_last, self.n_steps, self.t0, self.h, self._ref, self._cur,
            self._rows, self._s, self._cols, ctrl_args)
        ctrl.sync_from_kernel()
        self._last_row = int(n) - 1
        if n:
            self._record(k, n)
        return int(code), int(k_end), int(status), int(n)

    def tau(self) -> np.ndarray:
        """Return the tau (6,) of the last sample recorded (the controller's last step)."""
        return self._rows[self._last_row, self._tau : self._tau + 6].copy()

    def _record(self, k0: int, n: int) -> None:
        rows = self._rows[:n]
        hypot = math.hypot
        e = self._e_x
        rows[:, self._position_error] = list(map(hypot, *rows[:, e : e + 3].T.tolist()))
        if self._s_norm_read:
            rows[:, self._s_norm] = list(map(hypot, *self._s[:n].T.tolist()))
        for sample_block in self._blocks:
            sample_block(k0, rows)
        if self._samples:
            split = self.layout.split
            for i in range(n):
                parts = split(rows[i])
                for sample in self._samples:
                    sample(k0 + i, parts)


def compiled_loop_for(plant: Any, controller: Any, trajectory: Any, current: Any,
                      recorders: Sequence[Any], channels: Sequence[Channel], t0: float,
                      h: float, n_steps: int) -> CompiledLoop | None:
    """Return a :class:`CompiledLoop` for this run, or None where the general loop must run.

    Needs compiled kernels, a controller that gives a loop step kernel now
    (:class:`controllers.protocol.KernelController`; its ``kernel_args()`` not None), a
    trajectory and a current with ``evaluate_block``, and a plant that gives its step
    functions.
    """
    if not is_compiled():
        return None
    if not isinstance(controller, R.KernelController) or controller.kernel_args() is None:
        return None
    if not (hasattr(trajectory, "evaluate_block") and hasattr(current, "evaluate_block")):
        return None
    if not hasattr(plant, "compiled_step_args"):
        return None
    return CompiledLoop(plant, controller, trajectory, current, recorders, channels, t0, h,
                        n_steps)
