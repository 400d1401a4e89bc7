"""Lockstep co-simulation master: fmpy drives ``AUV6DOF.fmu`` with a Python controller.

:class:`Master` runs one closed loop at a time on a :class:`cosim.plant_fmu.PlantFMU` (the
importer: one FMU instance behind preallocated buffers), feeding the recorders (the
observers of :mod:`cosim.observer`); :func:`cosim.run.run_scenario` builds a scenario's parts
and runs it here. What the master needs of a controller is :class:`Controller`
(:mod:`controllers.protocol`, with the compiled loop's optional kernel protocol).
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from controllers import jit
from controllers.protocol import Controller
from cosim.channels import (
    IN_CURRENT_DIRECTION,
    IN_CURRENT_SPEED,
    IN_TAU,
    OUT_ETA,
    OUT_NU,
    StepRows,
    channels_for,
)
from cosim.compiled_loop import (
    BLOCK_END,
    DONE,
    FMU_SET,
    FMU_TERMINATE,
    PAUSED,
    TAU_NONFINITE,
    WARNED,
    CompiledLoop,
    compiled_loop_for,
)
from cosim.errors import FMUError
from cosim.limits import MAX_STEPS
from cosim.observer import Event, Recorder, RunInfo
from cosim.plant_fmu import PlantFMU

__all__ = [
    "DEFAULT_EPOCH_NS",
    "Controller",
    "Current",
    "Master",
    "PlantFMU",
    "RunOutcome",
    "Trajectory",
]

#: Fixed epoch of MCAP log times: 2000-01-01T00:00:00Z in ns (simulation time is added).
DEFAULT_EPOCH_NS = 946_684_800 * 1_000_000_000

class Trajectory(Protocol):
    """What the master needs of a reference trajectory (see :mod:`cosim.trajectories`)."""

    duration: float

    def evaluate(self, t: float, out: np.ndarray) -> np.ndarray:
        """Fill ``out`` (3, 6) with [eta_d, eta_d_dot, eta_d_ddot] at time t [s]."""


class Current(Protocol):
    """What the master needs of a current model (see :mod:`cosim.current`)."""

    def evaluate(self, t: float) -> tuple[float, float]:
        """Return (speed [m/s], direction the water flows towards [rad]) at t [s]."""


@dataclass(frozen=True)
class RunOutcome:
    """How a run ended.

    Attributes
    ----------
    status : str
        "completed", "interrupted" or "failed".
    message : str
        Why the run ended early (empty when completed).
    n_samples : int
        Samples handed to the recorders (``n_steps + 1`` when completed).
    n_steps : int
        Steps the FMU completed.
    compiled_samples : int
        Samples the compiled loop produced (:mod:`cosim.compiled_loop`); the general loop
        produced the others.
    loop_s : float
        Wall time of the steps themselves [s], from the FMU's initialization to the last
        sample (what a run costs beyond it is its set-up and tear-down).
    """

    status: str
    message: str
    n_samples: int
    n_steps: int
    compiled_samples: int = 0
    loop_s: float = 0.0


class Master:
    """Run closed loops of a controller and the plant FMU in lockstep.

    Order of one step k (t_k = t0 + k·h, k an integer):

    1. read y_k = (eta, nu, nu_dot) from the FMU;
    2. r_k = trajectory(t_k) = (eta_d, eta_d_dot, eta_d_ddot);
    3. current_k = current(t_k) (speed, direction), held over [t_k, t_k+1);
    4. u_k = controller.step(t_k, eta, nu, eta_d, eta_d_dot, eta_d_ddot);
    5. recorders.sample(k, ...) with y_k, r_k, u_k and its parts, errors, current_k;
    6. set tau = u_k and the current, doStep(t_k, h).

    A run of n steps therefore hands n + 1 samples to the recorders; the last control
    is computed and recorded but never applied (the convention of :mod:`cosim.observer`).
    Log times are integer nanoseconds (:meth:`RunInfo.time_ns`).

    An FMU error (or a controller that refuses its inputs) ends the run: the samples so far
    are recorded, an error :class:`~cosim.observer.Event` is emitted and the recorders are
    finished with ``"failed"`` and the message. :meth:`request_stop` (e.g. from a SIGINT or
    SIGTERM handler the CLI installs) ends the run after the current sample with
    ``"interrupted"``.

    Ordinary steps run in the compiled loop of :mod:`cosim.compiled_loop` where it can run
    them (the kernels compiled, a built-in controller, trajectory and current): the same
    samples, events and outcome, many steps per call. Every other step, and every step of a
    user-written controller, trajectory or current, runs in the general loop here.

    Parameters
    ----------
    plant : PlantFMU
        An open plant (``with PlantFMU() as plant``); the master does not close it.
    stop : threading.Event, optional
        Set it to end the run after the current sample ("interrupted").
    compiled : bool
        Let the compiled loop run the ordinary steps (default); False runs every step here.
    """

    def __init__(
        self, plant: PlantFMU, stop: threading.Event | None = None, *, compiled: bool = True
    ) -> None:
        self.plant = plant
        self._stop = stop if stop is not None else threading.Event()
        #: run ordinary steps in the compiled loop where it can (False: always the general loop)
        self.compiled = compiled

    def request_stop(self) -> None:
        """Ask the running loop to end after the current sample (safe from a signal handler)."""
        self._stop.set()

    def run(
        self,
        *,
        controller: Controller,
        trajectory: Trajectory,
        current: Current,
        h: float,
        n_steps: int,
        eta0: np.ndarray,
        nu0: np.ndarray,
        recorders: Sequence[Recorder] = (),
        t0: float = 0.0,
        name: str = "run",
        metadata: dict[str, dict[str, str]] | None = None,
        attachments: dict[str, bytes] | None = None,
        path_ned: np.ndarray | None = None,
        epoch_ns: int = DEFAULT_EPOCH_NS,
        progress: Callable[[int, int], None] | None = None,
        progress_every: int = 1000,
        coupling: str = "gauss-seidel",
    ) -> RunOutcome:
        """Run one closed loop of ``n_steps`` steps of ``h`` [s] from (eta0, nu0) at ``t0``.

        Parameters
        ----------
        controller : Controller
            Reset before the run.
        trajectory : Trajectory
            Reference; ``evaluate(t, out)`` fills (3, 6).
        current : Current
            Ocean current; ``evaluate(t) -> (speed [m/s], direction [rad])``.
        h : float
            Communication step [s].
        n_steps : int
            Steps to run (``n_steps + 1`` samples).
        eta0, nu0 : (6,) ndarray
            Initial pose [m, rad] and body velocity [m/s, rad/s].
        recorders : sequence of Recorder
            Observers; every one gets start / sample / event / finish.
        t0 : float
            Start time [s].
        name : str
            Run name (recorded).
        metadata : dict, optional
            Metadata records for the recorders.
        attachments : dict, optional
            Files (name -> bytes) for the recorders to embed.
        path_ned : (N, 3) ndarray, optional
            Planned path [m] for display.
        epoch_ns : int
            Epoch of the log times [ns].
        progress : callable(k, n_steps), optional
            Called every ``progress_every`` steps and at the end.
        progress_every : int
            Steps between progress calls.
        coupling : {"gauss-seidel", "jacobi"}
            "gauss-seidel": the step from t_k applies u_k (the order above). "jacobi": it
            applies u_(k-1) (0 on the first step), as a master that steps every FMU from the
            values of t_k before exchanging any (OSP libcosim's fixed-step algorithm); the
            samples still record u_k, the controller's output at t_k. Jacobi runs every step
            in the general loop.

        Returns
        -------
        RunOutcome
        """
        if not 0 <= n_steps <= MAX_STEPS:
            raise ValueError(f"n_steps must be in [0, {MAX_STEPS}] (MAX_STEPS), got {n_steps}")
        if not (h > 0 and math.isfinite(h)):
            raise ValueError(f"h must be a positive finite step [s], got {h}")
        if coupling not in ("gauss-seidel", "jacobi"):
            raise ValueError(f"coupling must be 'gauss-seidel' or 'jacobi', got {coupling!r}")
        # jacobi: the tau the controller gave at the previous sample (the plant's next input)
        held_tau = np.zeros(6) if coupling == "jacobi" else None
        plant = self.plant
        # a long run compiles the kernels at its first steps, a short one stays interpreted
        jit.prepare(n_steps + 1)
        # the state channel records every output the plant reads (its model description's)
        channels = channels_for(plant.output_names)
        info = RunInfo(
            name=name,
            t0=float(t0),
            dt=float(h),
            n_steps=int(n_steps),
            epoch_ns=int(epoch_ns),
            channels=channels,
            metadata=dict(metadata or {}),
            attachments=dict(attachments or {}),
            path_ned=np.zeros((0, 3)) if path_ned is None else np.asarray(path_ned, float),
        )
        # the state row is the FMU's output buffer itself (eta, nu, its other outputs: no copy)
        step_rows = StepRows(plant.outputs, channels)
        rows, pack, ctrl_tau = step_rows.rows, step_rows.pack, step_rows.tau
        pack_parts = step_rows.pack_parts
        state = step_rows.state
        ref3 = step_rows.ref3  # trajectory.evaluate fills the reference row in place
        eta, nu = state[OUT_ETA : OUT_ETA + 6], state[OUT_NU : OUT_NU + 6]
        eta_d, eta_d_dot, eta_d_ddot = ref3[0], ref3[1], ref3[2]
        inputs = plant.inputs
        tau_in = inputs[IN_TAU : IN_TAU + 6]
        isfinite = math.isfinite
        sample_fns = [rec.sample for rec in recorders]
        controller.reset()
        for rec in recorders:
            rec.start(info)
        status, message = "completed", ""
        k = 0
        n_samples = 0
        compiled_samples = 0
        steps_done = 0
        t_loop = time.perf_counter()
        try:
            plant.initialize(t0, np.asarray(eta0, float), np.asarray(nu0, float))
            plant.read()
            stop = self._stop
            step = plant.exchange_and_step
            fmu_warnings = plant.warnings
            evaluate_r = trajectory.evaluate
            evaluate_c = current.evaluate
            control = controller.step
            # a controller that writes its parts into the rows saves a dict per step
            write_parts = getattr(controller, "write_parts", None)
            diagnostics = controller.diagnostics

            def stepped_into(k: int) -> None:
                # after the step into sample k: the FMU's warnings as events, then progress
                if fmu_warnings:
                    for text in fmu_warnings:
                        ev = Event(k, t0 + k * h, "warning", f"FMU: {text}")
                        for rec in recorders:
                            rec.event(ev)
                    fmu_warnings.clear()
                if progress is not None and k % progress_every == 0:
                    progress(k, n_steps)

            # ordinary steps go to the compiled loop where it can run them (same samples)
            want_fast = self.compiled and held_tau is None

            def compiled_loop() -> CompiledLoop | None:
                return compiled_loop_for(plant, controller, trajectory, current, recorders,
                                         channels, t0, h, n_steps)

            fast = compiled_loop() if want_fast else None
            pending = False  # the compiled loop owes the step from sample k - 1
            block = fast.max_block if fast is not None else 0
            while True:
                if fast is not None:
                    # a block ends before the next progress call (the step into it taken) or
                    # sooner, owing its last step; a step run in Python starts small blocks
                    k_pause = (k // progress_every + 1) * progress_every
                    k_last = min(n_steps, k + block - 1, k_pause - 1)
                    code, kc, fmi_status, n = fast.advance(
                        k, pending, k_last, k_last == k_pause - 1 and k_last < n_steps
                    )
                    n_samples += n
                    compiled_samples += n
                    steps_done = kc  # the FMU is at sample kc (an owed step is not taken)
                    block = min(fast.max_block, 2 * block)
                    if code == BLOCK_END:
                        k, pending = kc + 1, True
                        if stop.is_set():
                            status = "interrupted"
                            message = f"stopped at t = {t0 + kc * h:.6g} s (sample {kc})"
                            break
                        continue
                    k, pending = kc, False
                    if code == DONE:
                        break
                    if code == TAU_NONFINITE:
                        raise _ControllerError(_nonfinite_message(t0 + kc * h, fast.tau()))
                    if FMU_SET <= code <= FMU_TERMINATE:  # the step from sample kc failed
                        function = ("terminateSimulation" if code == FMU_TERMINATE
                                    else plant.STEP_FUNCTIONS[code - FMU_SET])
                        raise plant.step_error(t0 + kc * h, function, fmi_status)
                    if code in (WARNED, PAUSED):  # stepped into k, as the general loop does
                        stepped_into(k)
                        if not stop.is_set():
                            continue
                        # a stop request: sample k in Python, then the general loop stops
                    else:  # CTRL_STOP: sample k is no ordinary step (a rule, a refusal)
                        block = 16
                # one step of the general loop
                t = t0 + k * h
                evaluate_r(t, ref3)
                speed, direction = evaluate_c(t)
                try:
                    tau = control(t, eta, nu, eta_d, eta_d_dot, eta_d_ddot)
                except (ValueError, ArithmeticError) as exc:
                    raise _ControllerError(
                        f"controller refused the step at t = {t:.6g} s: {exc}"
                    ) from exc
                if write_parts is not None:
                    added = pack_parts(tau, write_parts, speed, direction)
                else:
                    added = pack(tau, diagnostics(), speed, direction)
                for sample in sample_fns:
                    sample(k, rows)
                n_samples += 1
                if added:
                    ev = Event(k, t, "info",
                               f"{int(added)} rule(s) added: {step_rows.n_rules} rules")
                    for rec in recorders:
                        rec.event(ev)
                if k == n_steps:
                    break
                if not all(map(isfinite, ctrl_tau.tolist())):  # NaN or inf in tau
                    raise _ControllerError(_nonfinite_message(t, ctrl_tau))
                if stop.is_set():
                    status, message = "interrupted", f"stopped at t = {t:.6g} s (sample {k})"
                    break
                if held_tau is None:
                    tau_in[:] = ctrl_tau
                else:  # jacobi: the plant gets the previous sample's tau
                    tau_in[:] = held_tau
                    held_tau[:] = ctrl_tau
                inputs[IN_CURRENT_SPEED] = speed
                inputs[IN_CURRENT_DIRECTION] = direction
                step(t, h)
                steps_done += 1
                k += 1
                stepped_into(k)
                if want_fast and fast is None and jit.is_compiled():  # compiled by now
                    fast = compiled_loop()
                    want_fast = fast is not None
                    block = fast.max_block if fast is not None else 0
        except (FMUError, _ControllerError) as exc:
            status, message = "failed", str(exc)
            ev = Event(k, t0 + k * h, "error", message)
            for rec in recorders:
                rec.event(ev)
        except KeyboardInterrupt:
            status, message = "interrupted", f"interrupted at t = {t0 + k * h:.6g} s (sample {k})"
        except BaseException as exc:
            for rec in recorders:
                with contextlib.suppress(Exception):
                    rec.finish("failed", f"{type(exc).__name__}: {exc}")
            raise
        loop_s = time.perf_counter() - t_loop
        jit.prepare(0)  # the run's announcement ends with it
        for rec in recorders:
            rec.finish(status, message)
        if progress is not None:
            progress(k, n_steps)
        return RunOutcome(status, message, n_samples, steps_done, compiled_samples, loop_s)


def _nonfinite_message(t: float, tau: np.ndarray) -> str:
    return (
        f"controller returned a non-finite tau at t = {t:.6g} s: "
        f"[{', '.join(f'{v:.6g}' for v in tau.tolist())}]"
    )


class _ControllerError(Exception):
    """The controller refused its inputs or produced a non-finite tau (ends the run)."""
