"""A thin test harness over fmpy's ``FMU2Slave`` that keeps FMI status codes and log messages.

fmpy's Pythonic methods raise on an error status and print log messages; the tests need the exact
status code of every call and the messages the FMU logged, so this harness calls fmpy's C-shaped
methods (``fmi2DoStep(c, ...)`` ...) and turns :class:`fmpy.fmi1.FMICallException` back into the
status code, and installs its own logger callback (through fmpy's native proxy that formats the
message as an importer's printf would).

Used in-process by the tests and by the subprocess probes (``bad_call_probe.py``).
"""

from __future__ import annotations

import ctypes
import itertools
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import calloc, free, read_model_description
from fmpy.fmi1 import FMICallException, printLogMessage
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2CoSimulation,
    fmi2FMUstate,
    fmi2Integer,
    fmi2Real,
    fmi2Status,
    fmi2String,
    fmi2ValueReference,
)
from fmpy.logging import addLoggerProxy

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}

# fmi2StatusKind
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED = 0, 1, 2, 3

ETA = [f"eta.{n}" for n in ("x", "y", "z", "phi", "theta", "psi")]
NU = [f"nu.{n}" for n in ("u", "v", "w", "p", "q", "r")]
NU_DOT = [f"nu_dot.{n}" for n in ("u", "v", "w", "p", "q", "r")]
OUTPUTS = ETA + NU + NU_DOT
TAU = [f"tau.{n}" for n in ("X", "Y", "Z", "K", "M", "N")]
CURRENT = ["current.speed", "current.direction"]
INPUTS = TAU + CURRENT

#: The 34 functions of the FMI 2.0 Co-Simulation API: exactly what AUV6DOF.so must export.
FMI2_CS_FUNCTIONS = frozenset({
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus",
})
ETA0 = [f"eta0.{n}" for n in ("x", "y", "z", "phi", "theta", "psi")]
NU0 = [f"nu0.{n}" for n in ("u", "v", "w", "p", "q", "r")]


@dataclass(frozen=True)
class Roles:
    """A model's variable names by role, read from its modelDescription.xml (either version), so
    that the probes of what every FMU of the project must do (freed handles, the fuzz) run on any
    of them: the plant, the controller and the mission."""

    real_inputs: list[str]
    real_outputs: list[str]
    real_parameters: list[str]
    booleans: list[str]

    @classmethod
    def of(cls, md: Any) -> Roles:
        def names(causality: str | None, types: tuple[str, ...]) -> list[str]:
            return [v.name for v in md.modelVariables if v.type in types
                    and (causality is None or v.causality == causality)]

        real = ("Real", "Float64")
        return cls(names("input", real), names("output", real), names("parameter", real),
                   names(None, ("Boolean",)))

    def some_real(self) -> str:
        """A Real variable that can be set before initialization (an input, else a parameter)."""
        return (self.real_inputs or self.real_parameters)[0]


@dataclass(frozen=True)
class LogRecord:
    """One message the FMU passed to the logger callback."""

    instance: str
    status: int
    category: str
    message: str


ALL_RECORDS: list[LogRecord] = []
_LOGS: dict[int, list[LogRecord]] = {}
_ENV_IDS = itertools.count(1)


def _on_log(env: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
    record = LogRecord(
        instance=(instance or b"").decode("utf-8", "replace"), status=int(status),
        category=(category or b"").decode("utf-8", "replace"),
        message=(message or b"").decode("utf-8", "replace"))
    ALL_RECORDS.append(record)
    target = _LOGS.get(int(env or 0))
    if target is not None:
        target.append(record)


_LOGGER = fmi2CallbackLoggerTYPE(_on_log)
# fmpy's native proxy keeps ONE target logger per process: while a Slave lives, FMU messages of
# every fmpy instance come here; when the last Slave is freed, fmpy's printing logger is put back
# so that other code in the same process (the master's tests) sees fmpy's usual behaviour.
_PRINT_LOGGER = fmi2CallbackLoggerTYPE(printLogMessage)
_RESTORE_CALLBACKS = fmi2CallbackFunctions()
_LIVE = [0]


def _restore_fmpy_logger() -> None:
    _RESTORE_CALLBACKS.logger = _PRINT_LOGGER
    addLoggerProxy(ctypes.byref(_RESTORE_CALLBACKS))


def status_of(call: Callable[..., Any], *args: Any) -> int:
    """Call one of fmpy's C-shaped ``fmi2...`` methods and return its fmi2Status."""
    try:
        result = call(*args)
    except FMICallException as exc:
        return int(exc.status)
    return int(result)


def set_by_type(slave: Any, values: Mapping[str, Any]) -> int:
    """Set variables of any type by name (either version's slave): one call per type, in the
    order Real, Integer, Boolean, String; the worst status."""
    setters = {"Real": slave.set_real, "Float64": slave.set_real, "Integer": slave.set_integer,
               "Int32": slave.set_integer, "Boolean": slave.set_boolean, "String": slave.set_string}
    groups: dict[str, dict[str, Any]] = {}
    for name, value in values.items():
        groups.setdefault(slave.kind[name], {})[name] = value
    status = OK
    for kind in ("Real", "Float64", "Integer", "Int32", "Boolean", "String"):
        if kind in groups:
            group = groups[kind]
            status = max(status, setters[kind](list(group), list(group.values())))
    return status


class Slave:
    """One FMU instance driven through fmpy's low-level API.

    Parameters
    ----------
    unzip_dir : Path
        Folder of the extracted FMU.
    instance_name : str
        Name passed to fmi2Instantiate (also tags the log records).
    memory_callbacks : bool
        Pass calloc/free as allocateMemory/freeMemory (False: NULL pointers).
    """

    def __init__(self, unzip_dir: Path | str, instance_name: str = "auv",
                 memory_callbacks: bool = True):
        self.unzip_dir = str(unzip_dir)
        self.md = read_model_description(self.unzip_dir)
        self.name = instance_name
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.kind = {v.name: v.type for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self.log: list[LogRecord] = []
        self.c: int | None = None
        self._env_id = next(_ENV_IDS)
        _LOGS[self._env_id] = self.log
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _LOGGER
        if memory_callbacks:  # else NULL: canNotUseMemoryManagementFunctions must allow it
            self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks.componentEnvironment = self._env_id
        # fmpy's native proxy formats the message (printf semantics) and then calls _on_log;
        # it keeps one Python logger per process, hence one logger that dispatches on the
        # componentEnvironment each instance was given.
        addLoggerProxy(ctypes.byref(self._callbacks))
        _LIVE[0] += 1
        self._freed = False

    # -- logging

    def messages_since(self, n: int) -> list[str]:
        """Messages logged after the first ``n`` records."""
        return [r.message for r in self.log[n:]]

    # -- life cycle

    def instantiate(self, guid: str | None = None, logging_on: bool = True) -> bool:
        """fmi2Instantiate (Co-Simulation); return True when a component was created."""
        resource = Path(self.unzip_dir, "resources").as_uri()
        self.c = self.fmu.fmi2Instantiate(
            self.name.encode(), fmi2CoSimulation, (guid or self.md.guid).encode(),
            resource.encode(), ctypes.byref(self._callbacks), 0, 1 if logging_on else 0)
        return bool(self.c)

    def setup(self, start: float = 0.0, stop: float | None = None) -> int:
        return status_of(self.fmu.fmi2SetupExperiment, self.c, 0, 0.0, start,
                         0 if stop is None else 1, 0.0 if stop is None else stop)

    def enter_init(self) -> int:
        return status_of(self.fmu.fmi2EnterInitializationMode, self.c)

    def exit_init(self) -> int:
        return status_of(self.fmu.fmi2ExitInitializationMode, self.c)

    def initialize(self, values: Mapping[str, float | bool] | None = None, start: float = 0.0,
                   stop: float | None = None) -> None:
        """Instantiate (if needed), set up, set ``values`` in Initialization Mode, exit it."""
        if self.c is None and not self.instantiate():
            raise RuntimeError(f"fmi2Instantiate failed: {self.messages_since(0)}")
        for what, status in (("setup", self.setup(start, stop)),
                             ("enter", self.enter_init()),
                             ("set", self.set(values or {})),
                             ("exit", self.exit_init())):
            if status != OK:
                raise RuntimeError(f"initialization ({what}) returned {STATUS_NAMES[status]}: "
                                   f"{self.messages_since(0)}")

    def terminate(self) -> int:
        return status_of(self.fmu.fmi2Terminate, self.c)

    def reset(self) -> int:
        return status_of(self.fmu.fmi2Reset, self.c)

    def free_instance(self) -> Any:
        """fmi2FreeInstance only (the library stays loaded); return the handle, now stale."""
        handle, self.c = self.c, None
        if handle is not None:
            self.fmu.fmi2FreeInstance(handle)
        return handle

    def free(self) -> None:
        """fmi2FreeInstance and unload the library (once)."""
        if self._freed:
            return
        if self.c is not None:
            self.fmu.fmi2FreeInstance(self.c)
            self.c = None
        self.fmu.freeLibrary()
        self._freed = True
        _LIVE[0] -= 1
        if _LIVE[0] == 0:
            _restore_fmpy_logger()

    def __enter__(self) -> Slave:
        return self

    def __exit__(self, *exc: object) -> None:
        self.free()

    # -- values

    def refs(self, names: Iterable[str | int]) -> list[int]:
        return [n if isinstance(n, int) else self.vr[n] for n in names]

    def set_real(self, names: Sequence[str | int], values: Sequence[float]) -> int:
        vr = self.refs(names)
        vra = (fmi2ValueReference * len(vr))(*vr)
        va = (fmi2Real * len(vr))(*[float(v) for v in values])
        return status_of(self.fmu.fmi2SetReal, self.c, vra, len(vr), va)

    def set_boolean(self, names: Sequence[str | int], values: Sequence[bool]) -> int:
        vr = self.refs(names)
        vra = (fmi2ValueReference * len(vr))(*vr)
        va = (fmi2Boolean * len(vr))(*[1 if v else 0 for v in values])
        return status_of(self.fmu.fmi2SetBoolean, self.c, vra, len(vr), va)

    def set_integer(self, names: Sequence[str | int], values: Sequence[int]) -> int:
        vr = self.refs(names)
        vra = (fmi2ValueReference * len(vr))(*vr)
        va = (fmi2Integer * len(vr))(*[int(v) for v in values])
        return status_of(self.fmu.fmi2SetInteger, self.c, vra, len(vr), va)

    def set_string(self, names: Sequence[str | int], values: Sequence[str | bytes | None]) -> int:
        """fmi2SetString; None passes a NULL pointer, bytes go as they are."""
        vr = self.refs(names)
        vra = (fmi2ValueReference * len(vr))(*vr)
        va = (fmi2String * len(vr))(*[v.encode() if isinstance(v, str) else v for v in values])
        return status_of(self.fmu.fmi2SetString, self.c, vra, len(vr), va)

    def set(self, values: Mapping[str, Any]) -> int:
        """Set variables of any type by name, one call per type; the worst status."""
        return set_by_type(self, values)

    def get_real_status(self, names: Sequence[str | int]) -> tuple[int, np.ndarray]:
        vr = self.refs(names)
        vra = (fmi2ValueReference * len(vr))(*vr)
        va = (fmi2Real * len(vr))()
        status = status_of(self.fmu.fmi2GetReal, self.c, vra, len(vr), va)
        return status, np.array(va[:], dtype=float)

    def get_real(self, names: Sequence[str | int]) -> np.ndarray:
        """fmi2GetReal; raise if it does not return fmi2OK."""
        status, values = self.get_real_status(names)
        if status != OK:
            raise RuntimeError(f"fmi2GetReal returned {STATUS_NAMES[status]}: {self.log[-3:]}")
        return values

    def get_boolean(self, names: Sequence[str]) -> list[bool]:
        vr = self.refs(names)
        vra = (fmi2ValueReference * len(vr))(*vr)
        va = (fmi2Boolean * len(vr))()
        status = status_of(self.fmu.fmi2GetBoolean, self.c, vra, len(vr), va)
        if status != OK:
            raise RuntimeError(f"fmi2GetBoolean returned {STATUS_NAMES[status]}")
        return [bool(x) for x in va]

    def get_integer(self, names: Sequence[str | int]) -> list[int]:
        vr = self.refs(names)
        vra = (fmi2ValueReference * len(vr))(*vr)
        va = (fmi2Integer * len(vr))()
        status = status_of(self.fmu.fmi2GetInteger, self.c, vra, len(vr), va)
        if status != OK:
            raise RuntimeError(f"fmi2GetInteger returned {STATUS_NAMES[status]}")
        return list(va)

    def get_string(self, names: Sequence[str | int]) -> list[str]:
        vr = self.refs(names)
        vra = (fmi2ValueReference * len(vr))(*vr)
        va = (fmi2String * len(vr))()
        status = status_of(self.fmu.fmi2GetString, self.c, vra, len(vr), va)
        if status != OK:
            raise RuntimeError(f"fmi2GetString returned {STATUS_NAMES[status]}")
        return [v.decode() for v in va]

    def outputs(self) -> np.ndarray:
        """[eta (6), nu (6), nu_dot (6)], (18,)."""
        return self.get_real(OUTPUTS)

    # -- stepping

    def do_step(self, t: float, h: float) -> int:
        return status_of(self.fmu.fmi2DoStep, self.c, t, h, 1)

    def set_inputs(self, tau: Sequence[float], speed: float = 0.0, direction: float = 0.0) -> int:
        return self.set_real(INPUTS, [*tau, speed, direction])

    def last_successful_time(self) -> tuple[int, float]:
        value = fmi2Real(0.0)
        status = status_of(self.fmu.fmi2GetRealStatus, self.c, LAST_SUCCESSFUL_TIME,
                           ctypes.byref(value))
        return status, value.value

    def terminated(self) -> tuple[int, bool]:
        value = fmi2Boolean(0)
        status = status_of(self.fmu.fmi2GetBooleanStatus, self.c, TERMINATED,
                           ctypes.byref(value))
        return status, bool(value.value)

    # -- FMU state

    def get_state(self, state: fmi2FMUstate | None = None) -> tuple[int, fmi2FMUstate]:
        """fmi2GetFMUstate into a new state, or into ``state`` (which it then updates)."""
        state = fmi2FMUstate() if state is None else state
        return status_of(self.fmu.fmi2GetFMUstate, self.c, ctypes.byref(state)), state

    def set_state(self, state: fmi2FMUstate) -> int:
        return status_of(self.fmu.fmi2SetFMUstate, self.c, state)

    def free_state(self, state: fmi2FMUstate) -> int:
        return status_of(self.fmu.fmi2FreeFMUstate, self.c, ctypes.byref(state))

    def serialize(self, state: fmi2FMUstate) -> bytes:
        size = ctypes.c_size_t()
        status = status_of(self.fmu.fmi2SerializedFMUstateSize, self.c, state, ctypes.byref(size))
        if status != OK:
            raise RuntimeError(f"fmi2SerializedFMUstateSize returned {STATUS_NAMES[status]}")
        buf = ctypes.create_string_buffer(size.value)
        status = status_of(self.fmu.fmi2SerializeFMUstate, self.c, state, buf, size)
        if status != OK:
            raise RuntimeError(f"fmi2SerializeFMUstate returned {STATUS_NAMES[status]}")
        return buf.raw

    def snapshot(self) -> bytes:
        """Serialized current state (get, serialize, free)."""
        status, state = self.get_state()
        if status != OK:
            raise RuntimeError(f"fmi2GetFMUstate returned {STATUS_NAMES[status]}")
        try:
            return self.serialize(state)
        finally:
            self.free_state(state)

    def deserialize(self, blob: bytes) -> tuple[int, fmi2FMUstate]:
        state = fmi2FMUstate()
        buf = ctypes.create_string_buffer(blob, len(blob))
        status = status_of(self.fmu.fmi2DeSerializeFMUstate, self.c, buf, len(blob),
                           ctypes.byref(state))
        return status, state

    def restore(self, blob: bytes) -> int:
        """Deserialize ``blob`` and set it as the current state; worst status."""
        status, state = self.deserialize(blob)
        if status != OK:
            return status
        try:
            return self.set_state(state)
        finally:
            self.free_state(state)

    # -- unsupported functions (plant.md section 3)

    def call_unsupported(self, name: str) -> int:
        """Call one of the functions the plant does not support, with well-formed arguments."""
        vr = (fmi2ValueReference * 1)(self.vr[TAU[0]])
        order = (fmi2Integer * 1)(1)
        value = (fmi2Real * 1)(0.0)
        fmu = self.fmu
        if name == "fmi2GetDirectionalDerivative":
            unknown = (fmi2ValueReference * 1)(self.vr[ETA[0]])
            return status_of(fmu.fmi2GetDirectionalDerivative, self.c, unknown, 1, vr, 1,
                             value, (fmi2Real * 1)())
        if name == "fmi2SetRealInputDerivatives":
            return status_of(fmu.fmi2SetRealInputDerivatives, self.c, vr, 1, order, value)
        if name == "fmi2GetRealOutputDerivatives":
            out = (fmi2ValueReference * 1)(self.vr[ETA[0]])
            return status_of(fmu.fmi2GetRealOutputDerivatives, self.c, out, 1, order, value)
        if name == "fmi2CancelStep":
            return status_of(fmu.fmi2CancelStep, self.c)
        if name == "fmi2GetStatus":
            st = fmi2Status(0)
            return status_of(fmu.fmi2GetStatus, self.c, DO_STEP_STATUS, ctypes.byref(st))
        if name == "fmi2GetIntegerStatus":
            iv = fmi2Integer(0)
            return status_of(fmu.fmi2GetIntegerStatus, self.c, DO_STEP_STATUS, ctypes.byref(iv))
        if name == "fmi2GetStringStatus":
            sv = fmi2String(b"")
            return status_of(fmu.fmi2GetStringStatus, self.c, PENDING_STATUS, ctypes.byref(sv))
        raise ValueError(f"not an unsupported function: {name}")


def run_open_loop(slave: Slave, steps: Sequence[tuple[float, Sequence[float], float, float]],
                  t0: float = 0.0) -> dict[str, np.ndarray]:
    """Step an initialized slave through ``steps`` = [(h, tau (6,), speed, direction), ...].

    The communication points are t_k = t0 + sum of the previous h, accumulated as an importer
    would. Returns ``{"t": (N+1,), "eta": (N+1, 6), "nu": (N+1, 6), "nu_dot": (N, 6)}`` with the
    outputs before the first step and after every step.
    """
    n = len(steps)
    t = np.empty(n + 1)
    y = np.empty((n + 1, 18))
    t[0] = t0
    y[0] = slave.outputs()
    for k, (h, tau, speed, direction) in enumerate(steps):
        if slave.set_inputs(tau, speed, direction) != OK:
            raise RuntimeError(f"setting inputs failed at step {k}: {slave.log[-3:]}")
        status = slave.do_step(t[k], h)
        if status != OK:
            raise RuntimeError(f"fmi2DoStep({t[k]}, {h}) returned {STATUS_NAMES[status]}: "
                               f"{[r.message for r in slave.log[-3:]]}")
        t[k + 1] = t[k] + h
        y[k + 1] = slave.outputs()
    return {"t": t, "eta": y[:, :6], "nu": y[:, 6:12], "nu_dot": y[1:, 12:]}
