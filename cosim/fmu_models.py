"""The controller and the mission FMUs in the master, in place of their Python twins.

``[models] controller = "fmu"`` (``auv-cosim run --controller fmu``) runs
``AUVController[-fmi3].fmu`` as the run's controller: :class:`FMUController` implements the
controller protocol (:class:`controllers.protocol.Controller`) on one FMU instance whose
parameters are the scenario's ``[controller]`` kind and options
(:func:`controller_parameters`). ``[models] mission = "fmu"`` runs ``AUVMission[-fmi3].fmu``
as the reference and the current: :class:`FMUMission` gives the master's trajectory and
current protocols (:attr:`FMUMission.trajectory`, :attr:`FMUMission.current`) on one instance
whose parameters are ``[trajectory]`` and ``[current]`` (:func:`mission_parameters`).

Timing (the FMUs' own pages, ``fmu_src/auvcontroller``, ``fmu_src/auvmission``):

- the controller samples its inputs at the start of ``DoStep(t_k, h)`` and outputs tau(t_k)
  after it, so ``step(t_k, ...)`` is set the 30 inputs, ``DoStep(t_k, h)``, get the outputs:
  the Python controller's ``step(t_k, ...)``;
- the mission's outputs are the mission at the start time after initialization and at
  t_0 + (k + 1)·h after ``DoStep(t_0 + k·h, h)``: the reference of sample k is read before the
  step from t_k, which is taken when sample k + 1 asks for its time.

Both FMUs are of the plant's FMI version (found by :func:`cosim.fmu_path` with ``model=``).
The master's compiled loop runs them too: the controller FMU (FMI 2.0) gives a loop step
kernel that calls the FMU's functions through their C pointers
(:meth:`FMUController.kernel_args`), and the mission evaluates blocks of times
(``evaluate_block``), so with the default coupling the runs are about as fast as the Python
ones and record the same samples and events. The start state (on the path at cruise) and the
planned path of the recording still come from the Python trajectory of the same
``[trajectory]``; the mission FMU agrees with it to 1e-12 (``tests/models/test_mission_fmu.py``).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from controllers.jit import is_compiled, kernel
from controllers.protocol import STEP_OK
from cosim.model_fmu import ModelFMU

__all__ = [
    "CONTROLLER_INPUTS",
    "CONTROLLER_INTEGERS",
    "CONTROLLER_REALS",
    "MISSION_OUTPUTS",
    "FMUController",
    "FMUMission",
    "controller_parameters",
    "mission_parameters",
    "open_fmu_models",
]

_E6 = ("x", "y", "z", "phi", "theta", "psi")
_T6 = ("X", "Y", "Z", "K", "M", "N")
#: the controller FMU's inputs, in the order of ``step(t, eta, nu, eta_d, eta_d_dot, eta_d_ddot)``
CONTROLLER_INPUTS = ([f"eta.{n}" for n in _E6] + [f"nu.{n}" for n in ("u", "v", "w", "p", "q", "r")]
                     + [f"{p}.{n}" for p in ("eta_d", "eta_d_dot", "eta_d_ddot") for n in _E6])
#: its Real outputs: the control row (tau, tau_pd, f_hat, alpha), then s, b_norm, ||w_k||
CONTROLLER_REALS = ([f"{p}.{n}" for p in ("tau", "tau_pd", "f_hat", "alpha") for n in _T6]
                    + [f"s.{n}" for n in _E6] + ["b_norm"] + [f"w_norm.{n}" for n in _T6])
#: its Integer outputs
CONTROLLER_INTEGERS = ("n_rules", "rules_added", "projection_active")
#: the mission FMU's outputs: eta_d, eta_d_dot, eta_d_ddot, then the current
MISSION_OUTPUTS = ([f"{p}.{n}" for p in ("eta_d", "eta_d_dot", "eta_d_ddot") for n in _E6]
                   + ["current.speed", "current.direction"])
_S, _B_NORM, _W_NORM = 24, 30, 31  # where s, b_norm and the weight norms sit in CONTROLLER_REALS
#: what the loop step kernel returns besides STEP_OK: the step added a rule (taken: Python
#: only reports it), or an FMU call failed (not taken: Python repeats it and names the error)
_RULE_ADDED, _FMU_FAILED = 1, 2


@kernel
def _controller_loop_step(t, eta, nu, eta_d, eta_d_dot, eta_d_ddot, args, ctrl, fnn, s):
    """Take one step of the controller FMU in the master's compiled loop (FMI 2.0).

    Copies the 30 inputs into the input buffer, calls fmi2SetReal, fmi2DoStep(t, h),
    fmi2GetReal and fmi2GetInteger through their C pointers, and fills the control and
    learning rows and s as :meth:`FMUController.write_parts` does.
    """
    (fset, fdo, fget, fgeti, comp, a_vr_in, a_in, x, h, a_vr_out, n_out, a_out, o,
     a_vr_int, a_int, ints, stepped) = args
    for i in range(6):
        x[i] = eta[i]
        x[6 + i] = nu[i]
        x[12 + i] = eta_d[i]
        x[18 + i] = eta_d_dot[i]
        x[24 + i] = eta_d_ddot[i]
    if fset(comp, a_vr_in, 30, a_in) > 1:
        return _FMU_FAILED
    if fdo(comp, t, h, 1) > 1:
        return _FMU_FAILED
    if fget(comp, a_vr_out, n_out, a_out) > 1 or fgeti(comp, a_vr_int, 3, a_int) > 1:
        return _FMU_FAILED
    stepped[0] = t
    for i in range(24):
        ctrl[i] = o[i]
    fnn[0] = ints[0]
    fnn[1] = o[_B_NORM]
    for i in range(6):
        fnn[2 + i] = o[_W_NORM + i]
        s[i] = o[_S + i]
    fnn[8] = ints[1]
    fnn[9] = ints[2]
    if ints[1] != 0:
        return _RULE_ADDED
    return STEP_OK


def controller_parameters(kind: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """Return the controller FMU's parameters for a scenario's ``[controller]`` kind and options.

    A vector option becomes its 1-based entries (``lam[1]`` ... ``lam[6]``; a number goes into
    every entry), ``K_d`` the full matrix ``K_d[i,j]`` (a number or 6 numbers on the
    diagonal), ``M`` and ``input_scale`` of None the FMU's 0 (its default); ``backend`` has no
    parameter (the FMU has one implementation). The other options keep their names.
    """
    values: dict[str, Any] = {"kind": kind}
    for name, value in options.items():
        if name == "backend" or value is None:
            continue
        if name in ("lam", "F_max", "M"):
            vec = np.broadcast_to(np.asarray(value, dtype=float), (6,))
            values.update({f"{name}[{i + 1}]": float(vec[i]) for i in range(6)})
        elif name == "K_d":
            arr = np.asarray(value, dtype=float)
            mat = np.diag(np.broadcast_to(arr, (6,))) if arr.ndim <= 1 else arr
            values.update({f"K_d[{i + 1},{j + 1}]": float(mat[i, j])
                           for i in range(6) for j in range(6)})
        elif name == "input_scale":
            values.update({f"input_scale[{i + 1}]": float(v)
                           for i, v in enumerate(np.asarray(value, dtype=float))})
        elif name in ("max_rules", "initial_capacity"):
            values[name] = int(value)
        elif isinstance(value, bool | str):
            values[name] = value
        else:
            values[name] = float(value)
    return values


def mission_parameters(trajectory: Any, current: Any) -> dict[str, Any]:
    """Return the mission FMU's parameters for a scenario's ``TrajectorySpec`` and ``CurrentSpec``.

    The FMU's names are the scenario's keys (``trajectory.radius``,
    ``trajectory.geometry.side``, ``current.speed_kn``, ...); ``laps`` of None is the FMU's 0
    (the kind's default).
    """
    values: dict[str, Any] = {
        "trajectory.kind": trajectory.kind, "trajectory.corners": trajectory.corners,
        "trajectory.radius": float(trajectory.radius), "trajectory.speed": float(trajectory.speed),
        "current.model": current.model,
    }
    if trajectory.laps is not None:
        values["trajectory.laps"] = int(trajectory.laps)
    for key, value in dict(trajectory.geometry).items():
        values[f"trajectory.geometry.{key}"] = int(value) if key == "legs" else float(value)
    for key, value in dict(current.params).items():
        values[f"current.{key}"] = float(value)
    return values


class FMUController:
    """The controller protocol on one instance of the controller FMU (module docstring).

    Use it inside ``with``: entering opens the FMU, leaving frees it. :meth:`reset`
    initializes (or resets) the instance at ``t0``; every :meth:`step` is one ``DoStep`` of
    ``h``.

    Parameters
    ----------
    spec : cosim.scenario.ControllerSpec
        The scenario's ``[controller]`` (kind, options; its stability bound is the Python
        controller's, which the FMU's step equals).
    h : float
        The communication step [s] of the run.
    path : str or Path
        The controller FMU file (FMI 2.0 or 3.0).
    t0 : float
        Start time of the run [s].
    """

    def __init__(self, spec: Any, h: float, path: str | Path, t0: float = 0.0) -> None:
        self.spec = spec
        self.h = float(h)
        self.t0 = float(t0)
        self.fmu = ModelFMU(path, controller_parameters(spec.kind, spec.options),
                            instance_name="controller")

    def __enter__(self) -> FMUController:
        fmu = self.fmu.__enter__()
        self._in = fmu.block(CONTROLLER_INPUTS)
        self._out = fmu.block(CONTROLLER_REALS)
        self._ints = fmu.block(CONTROLLER_INTEGERS, integer=True)
        self._tau = self._out.values[0:6]
        self._fmi3 = fmu.fmi_version == "3.0"
        self._src: tuple[Any, ...] = ()
        self._groups: list[tuple[int, int, int]] = []
        self._copy = False
        #: the time of the last step the loop step kernel took (its outputs are current)
        self._stepped = np.full(1, np.nan)
        self._kernel_args: tuple[Any, ...] | None = None
        return self

    def __exit__(self, *exc: object) -> None:
        self.fmu.close()

    def reset(self) -> None:
        """Initialize the instance at ``t0`` (a used one is reset): no rules, outputs 0."""
        self.fmu.initialize(self.t0)
        self._out.values[:] = 0.0
        self._ints.values[:] = 0
        self._set, self._do_step, self._get, self._get_int, self._c = self.fmu.step_functions()
        self._stepped[0] = np.nan
        self._kernel_args = None

    def kernel_args(self) -> tuple[Any, tuple[Any, ...]] | None:
        """Return the loop step kernel and its arguments, or None (FMI 3.0, not compiled).

        The kernel (:func:`_controller_loop_step`) calls the FMU's own functions through
        their C pointers on this object's buffers, so the master's compiled loop runs the
        controller FMU's ordinary steps with no Python in between. A step that adds a rule is
        taken by the kernel, which then hands it back: :meth:`step` at that time returns the
        outputs the kernel read (the FMU is not stepped twice), and the master records the
        rule's event as for the Python controllers.
        """
        if self._fmi3 or not is_compiled():
            return None
        if self._kernel_args is None:
            size_t, c_int, c_double = ctypes.c_size_t, ctypes.c_int, ctypes.c_double
            block = ctypes.CFUNCTYPE(c_int, size_t, size_t, size_t, size_t)
            do_step = ctypes.CFUNCTYPE(c_int, size_t, c_double, c_double, c_int)
            fset, fdo, fget, fgeti = (int(ctypes.cast(f, ctypes.c_void_p).value or 0) for f in
                                      (self._set, self._do_step, self._get, self._get_int))
            i, o, n = self._in, self._out, self._ints
            self._kernel_args = (
                block(fset), do_step(fdo), block(fget), block(fgeti), self._c,
                i.vr_address, i.buf_address, i.values, self.h, o.vr_address, o.n,
                o.buf_address, o.values, n.vr_address, n.buf_address, n.values,
                self._stepped)
        return globals()["_controller_loop_step"], self._kernel_args

    def sync_from_kernel(self) -> None:
        """Nothing to take over: the kernel works on this object's own buffers."""

    def _plan(self, arrays: tuple[np.ndarray, ...]) -> None:
        """How :meth:`step` hands these input arrays to the FMU (they are the same every step).

        The master passes the same views every step (eta and nu side by side in the plant's
        output buffer, the reference's three rows in one array): their memory goes to
        ``SetReal`` directly, one call per contiguous run, with no copy. Other arrays are
        copied into the input block first.
        """
        self._src = arrays
        direct = all(isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == (6,)
                     and a.flags.c_contiguous for a in arrays)
        self._copy = not direct
        if not direct:
            self._groups = [(self._in.vr_address, 30, self._in.buf_address)]
            return
        groups: list[list[int]] = []  # [vr address, n, data address]
        for i, a in enumerate(arrays):
            data = a.ctypes.data
            if groups and groups[-1][2] + 8 * groups[-1][1] == data:
                groups[-1][1] += 6
            else:  # value references are 4-byte unsigned ints
                groups.append([self._in.vr_address + 4 * 6 * i, 6, data])
        self._groups = [(vr, n, data) for vr, n, data in groups]

    def step(self, t: float, eta: np.ndarray, nu: np.ndarray, eta_d: np.ndarray,
             eta_d_dot: np.ndarray, eta_d_ddot: np.ndarray) -> np.ndarray:
        """Return tau (6,) at t [s]: set the inputs, ``DoStep(t, h)``, read the outputs.

        The FMU refuses a non-finite input or |theta| at 90 deg with a logged message: that is
        a ``ValueError`` here (the master ends the run naming it), as the Python controller's.
        """
        if t == self._stepped[0]:  # the loop step kernel took this step (a rule added)
            return self._tau
        src = self._src
        if not (src and eta is src[0] and nu is src[1] and eta_d is src[2]
                and eta_d_dot is src[3] and eta_d_ddot is src[4]):
            self._plan((eta, nu, eta_d, eta_d_dot, eta_d_ddot))
        if self._copy:
            x = self._in.values
            x[0:6], x[6:12], x[12:18], x[18:24], x[24:30] = (
                eta, nu, eta_d, eta_d_dot, eta_d_ddot)
        c = self._c
        out, ints = self._out, self._ints
        if self._fmi3:
            for vr, n, data in self._groups:
                if (st := self._set(c, vr, n, data, n)) > 1:
                    raise self._refused(t, "fmi3SetFloat64", st)
            try:
                self.fmu.do_step(t, self.h)
            except Exception as exc:
                raise ValueError(str(exc)) from None
            if (st := max(self._get(c, out.vr_address, out.n, out.buf_address, out.n),
                          self._get_int(c, ints.vr_address, ints.n, ints.buf_address,
                                        ints.n))) > 1:
                raise self._refused(t, "fmi3GetFloat64/fmi3GetInt32", st)
            return self._tau
        for vr, n, data in self._groups:
            if (st := self._set(c, vr, n, data)) > 1:
                raise self._refused(t, "fmi2SetReal", st)
        if (st := self._do_step(c, t, self.h, 1)) > 1:
            raise self._refused(t, "fmi2DoStep", st)
        if (st := max(self._get(c, out.vr_address, out.n, out.buf_address),
                      self._get_int(c, ints.vr_address, ints.n, ints.buf_address))) > 1:
            raise self._refused(t, "fmi2GetReal/fmi2GetInteger", st)
        return self._tau

    def _refused(self, t: float, function: str, status: int) -> ValueError:
        return ValueError(str(self.fmu.error(f"step at t = {t:.6g} s", function, status)))

    def write_parts(self, ctrl: np.ndarray, fnn: np.ndarray) -> tuple[float, int]:
        """Write the last step's parts into the master's control and learning rows.

        ``|s|`` is ``math.hypot`` of the FMU's ``s.*``, as for the Python controllers (the
        FMU's own ``s_norm`` is a plain root of the sum of squares, 1 ulp away at most).
        """
        o = self._out.values
        ctrl[:] = o[0:24]
        n_rules, added, projected = self._ints.values.tolist()
        fnn[0] = n_rules
        fnn[1] = o[_B_NORM]
        fnn[2:8] = o[_W_NORM : _W_NORM + 6]
        fnn[8] = added
        fnn[9] = projected
        return math.hypot(*o[_S : _S + 6].tolist()), int(added)

    def diagnostics(self) -> dict[str, Any]:
        """Return the parts of the last step (the keys of the Python controllers)."""
        o = self._out.values
        n_rules, added, projected = self._ints.values.tolist()
        return {
            "tau": o[0:6].copy(), "tau_pd": o[6:12].copy(), "f_hat": o[12:18].copy(),
            "alpha": o[18:24].copy(), "s": o[_S : _S + 6].copy(), "b_norm": float(o[_B_NORM]),
            "w_norms": o[_W_NORM : _W_NORM + 6].copy(), "n_rules": int(n_rules),
            "rules_added": int(added), "projection_active": int(projected),
        }

    def max_step(self, M: Any) -> float:
        """Return the Python controller's stability bound (the FMU's step is the same)."""
        return float(self.spec.max_step(M))


class _MissionTrajectory:
    """The master's trajectory protocol on the mission FMU (``evaluate``, ``evaluate_block``)."""

    def __init__(self, mission: FMUMission, duration: float) -> None:
        self._mission = mission
        self.duration = duration

    def evaluate(self, t: float, out: np.ndarray) -> np.ndarray:
        values = self._mission.at(t)
        out.reshape(18)[:] = values[0:18]
        return out

    def evaluate_block(self, times: np.ndarray, out: np.ndarray) -> np.ndarray:
        at = self._mission.at
        for i, t in enumerate(times.tolist()):
            out[i] = at(t)[0:18]
        return out


class _MissionCurrent:
    """The master's current protocol on the mission FMU (``evaluate``, ``evaluate_block``)."""

    def __init__(self, mission: FMUMission) -> None:
        self._mission = mission

    def evaluate(self, t: float) -> tuple[float, float]:
        values = self._mission.at(t)
        return float(values[18]), float(values[19])

    def evaluate_block(self, times: np.ndarray, out: np.ndarray) -> np.ndarray:
        at = self._mission.at
        for i, t in enumerate(times.tolist()):
            out[i] = at(t)[18:20]
        return out


#: Communication points of the mission kept for asking again (the compiled loop evaluates a
#: block of up to 1024 ahead and may hand a step back to the general loop)
MISSION_WINDOW = 4096


class FMUMission:
    """The reference and the current of a run from one instance of the mission FMU.

    Use it inside ``with``; :meth:`start` initializes the instance at ``t0``.
    :attr:`trajectory` and :attr:`current` are what the master evaluates: the outputs at a
    time t_k of the run's grid t0 + k·h. The FMU is stepped forward to the latest t_k asked
    for, and the outputs of the last :data:`MISSION_WINDOW` points are kept, so a time asked
    for again (the reference, then the current of a sample; a block the compiled loop
    evaluated ahead) is answered from them. The mission has no inputs, so stepping it ahead
    changes nothing.

    Parameters
    ----------
    trajectory, current : cosim.scenario.TrajectorySpec, CurrentSpec
        The scenario's ``[trajectory]`` and ``[current]``.
    h : float
        The communication step [s].
    path : str or Path
        The mission FMU file (FMI 2.0 or 3.0).
    duration : float
        The path's duration [s] (the Python trajectory's; the master reads it).
    """

    def __init__(self, trajectory: Any, current: Any, h: float, path: str | Path,
                 duration: float) -> None:
        self.h = float(h)
        self.fmu = ModelFMU(path, mission_parameters(trajectory, current),
                            instance_name="mission")
        self.trajectory = _MissionTrajectory(self, duration)
        self.current = _MissionCurrent(self)
        self._t0 = 0.0
        self._k = -1  # the grid index of the FMU's outputs
        self._times = np.full(MISSION_WINDOW, np.nan)
        self._rows = np.zeros((MISSION_WINDOW, len(MISSION_OUTPUTS)))

    def __enter__(self) -> FMUMission:
        self._out = self.fmu.__enter__().block(MISSION_OUTPUTS)
        return self

    def __exit__(self, *exc: object) -> None:
        self.fmu.close()

    def start(self, t0: float = 0.0) -> None:
        """Initialize the instance at ``t0`` and read the mission there."""
        self.fmu.initialize(t0)
        self._t0 = float(t0)
        self._times[:] = np.nan
        self._k = 0
        self._times[0] = self._t0
        self._rows[0] = self.fmu.get(self._out)

    def at(self, t: float) -> np.ndarray:
        """Return the outputs (20,) at the grid time ``t`` (t0 + k·h), stepping up to it."""
        k = round((t - self._t0) / self.h)
        n = MISSION_WINDOW
        if k > self._k:
            times, rows, h, t0 = self._times, self._rows, self.h, self._t0
            do_step, get, out = self.fmu.do_step, self.fmu.get, self._out
            while self._k < k:
                do_step(times[self._k % n], h)
                self._k += 1
                j = self._k % n
                times[j] = t if self._k == k else t0 + self._k * h
                rows[j] = get(out)
        j = k % n
        if not (k >= 0 and self._times[j] == t and k > self._k - n):
            raise ValueError(f"the mission FMU cannot give t = {t:.9g} s: not on its grid "
                             f"t0 + k·h or more than {n} steps back")
        return self._rows[j]


#: Steps from which a run with the controller FMU compiles the kernels at its start: numba's
#: start-up (0.4 s, controllers.jit) against the ~60 us a step saves in the compiled loop
#: (83 us per step of the general loop with both FMUs, 22 us compiled, this machine). The
#: controllers.jit policy cannot see it: it times the Python controllers' kernels only.
FMU_COMPILE_STEPS = 7000


def open_fmu_models(stack: contextlib.ExitStack, scenario: Any, fmi_version: str,
                    controller: Any, trajectory: Any, current: Any, *,
                    own_controller: bool = False, n_steps: int = 0) -> tuple[Any, Any, Any]:
    """Return the controller, trajectory and current of a run, FMUs where ``[models]`` says so.

    The FMUs are opened on ``stack`` (closed when it closes), of ``fmi_version`` (the plant's),
    at :func:`cosim.fmu_path` ``(fmi_version, model=...)``. The others are returned as given,
    and so is the controller when ``own_controller`` (the caller's, e.g. a test's). A run of
    ``n_steps`` >= :data:`FMU_COMPILE_STEPS` with the controller FMU compiles the kernels
    (unless ``AUV_COSIM_JIT=never``), so that its steps take the compiled loop.
    """
    from controllers import jit
    from cosim import fmu_path

    models = scenario.models
    if models.controller == "fmu" and not own_controller and n_steps >= FMU_COMPILE_STEPS:
        with contextlib.suppress(ImportError):  # without numba: the general loop
            jit.compile_kernels()
    if models.controller == "fmu" and not own_controller:
        controller = stack.enter_context(FMUController(
            scenario.controller, scenario.h, fmu_path(fmi_version, model="controller")))
    if models.mission == "fmu":
        mission = stack.enter_context(FMUMission(
            scenario.trajectory, scenario.current, scenario.h,
            fmu_path(fmi_version, model="mission"), trajectory.duration))
        mission.start(0.0)
        trajectory, current = mission.trajectory, mission.current
    return controller, trajectory, current
