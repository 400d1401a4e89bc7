"""The FMI 3.0 twin of :class:`fmi_harness.Slave`: one instance of ``AUV6DOF-fmi3.fmu`` through
fmpy's C-shaped ``fmi3...`` functions, keeping every status code and log message.

Same method names and meanings as the FMI 2.0 harness (``setup`` stores the experiment that
``enter_init`` passes to ``fmi3EnterInitializationMode``), so ``run_open_loop`` and the
version-independent tests (fuzz, step limits) drive either one.
"""

from __future__ import annotations

import ctypes
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import fmpy
import numpy as np
from fmi_harness import INPUTS, OK, OUTPUTS, STATUS_NAMES, LogRecord, set_by_type, status_of
from fmpy import read_model_description
from fmpy.fmi3 import (
    FMU3Slave,
    fmi3Boolean,
    fmi3Float64,
    fmi3FMUState,
    fmi3InstanceEnvironment,
    fmi3Int32,
    fmi3IntermediateUpdateCallback,
    fmi3LogMessageCallback,
    fmi3String,
    fmi3ValueReference,
)

#: the functions of fmi3Functions.h (fmpy's copy of the FMI 3.0 headers): what an FMI 3.0 binary
#: exports, no more, no less
FMI3_CS_FUNCTIONS = frozenset(re.findall(
    r"^FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+);",
    (Path(fmpy.__file__).with_name("c-code") / "fmi3Functions.h").read_text(), re.M))
assert len(FMI3_CS_FUNCTIONS) == 75, "fmpy's fmi3Functions.h should declare 75 functions"


class Slave3:
    """One FMI 3.0 Co-Simulation instance driven through fmpy's low-level API."""

    fmi_version = "3.0"

    def __init__(self, unzip_dir: Path | str, instance_name: str = "auv"):
        self.unzip_dir = str(unzip_dir)
        self.md = read_model_description(self.unzip_dir)
        self.name = instance_name
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.kind = {v.name: v.type for v in self.md.modelVariables}
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self.log: list[LogRecord] = []
        self.c: Any = None
        self._start, self._stop = 0.0, None
        self._freed = False

        def on_log(env: Any, status: int, category: bytes, message: bytes) -> None:
            self.log.append(LogRecord(instance=self.name, status=int(status),
                                      category=(category or b"").decode("utf-8", "replace"),
                                      message=(message or b"").decode("utf-8", "replace")))

        self._logger = fmi3LogMessageCallback(on_log)
        self._no_update = fmi3IntermediateUpdateCallback()

    def messages_since(self, n: int) -> list[str]:
        return [r.message for r in self.log[n:]]

    # -- life cycle

    def instantiate(self, guid: str | None = None, logging_on: bool = True) -> bool:
        resource = str(Path(self.unzip_dir, "resources")) + "/"
        self.c = self.fmu.fmi3InstantiateCoSimulation(
            self.name.encode(), (guid or self.md.guid).encode(), resource.encode(),
            fmi3Boolean(False), fmi3Boolean(logging_on), fmi3Boolean(False), fmi3Boolean(False),
            (fmi3ValueReference * 0)(), 0, fmi3InstanceEnvironment(), self._logger, self._no_update)
        return bool(self.c)

    def setup(self, start: float = 0.0, stop: float | None = None) -> int:
        self._start, self._stop = start, stop
        return OK

    def enter_init(self) -> int:
        stop = self._stop
        return status_of(self.fmu.fmi3EnterInitializationMode, self.c, fmi3Boolean(False), 0.0,
                         self._start, fmi3Boolean(stop is not None), 0.0 if stop is None else stop)

    def exit_init(self) -> int:
        return status_of(self.fmu.fmi3ExitInitializationMode, self.c)

    def initialize(self, values: Mapping[str, float | bool] | None = None, start: float = 0.0,
                   stop: float | None = None) -> None:
        if self.c is None and not self.instantiate():
            raise RuntimeError(f"fmi3InstantiateCoSimulation failed: {self.messages_since(0)}")
        for what, status in (("setup", self.setup(start, stop)),
                             ("enter", self.enter_init()),
                             ("set", self.set(values or {})),
                             ("exit", self.exit_init())):
            if status != OK:
                raise RuntimeError(f"initialization ({what}) returned {STATUS_NAMES[status]}: "
                                   f"{self.messages_since(0)}")

    def terminate(self) -> int:
        return status_of(self.fmu.fmi3Terminate, self.c)

    def reset(self) -> int:
        return status_of(self.fmu.fmi3Reset, self.c)

    def free_instance(self) -> Any:
        """fmi3FreeInstance only (the library stays loaded); return the handle, now stale."""
        handle, self.c = self.c, None
        if handle is not None:
            self.fmu.fmi3FreeInstance(handle)
        return handle

    def free(self) -> None:
        if self._freed:
            return
        if self.c is not None:
            self.fmu.fmi3FreeInstance(self.c)
            self.c = None
        self.fmu.freeLibrary()
        self._freed = True

    def __enter__(self) -> Slave3:
        return self

    def __exit__(self, *exc: object) -> None:
        self.free()

    # -- values

    def refs(self, names: Iterable[str | int]) -> list[int]:
        return [n if isinstance(n, int) else self.vr[n] for n in names]

    def set_real(self, names: Sequence[str | int], values: Sequence[float]) -> int:
        vr = self.refs(names)
        vra = (fmi3ValueReference * len(vr))(*vr)
        va = (fmi3Float64 * len(vr))(*[float(v) for v in values])
        return status_of(self.fmu.fmi3SetFloat64, self.c, vra, len(vr), va, len(vr))

    def set_boolean(self, names: Sequence[str | int], values: Sequence[bool]) -> int:
        vr = self.refs(names)
        vra = (fmi3ValueReference * len(vr))(*vr)
        va = (fmi3Boolean * len(vr))(*[bool(v) for v in values])
        return status_of(self.fmu.fmi3SetBoolean, self.c, vra, len(vr), va, len(vr))

    def set_integer(self, names: Sequence[str | int], values: Sequence[int]) -> int:
        vr = self.refs(names)
        vra = (fmi3ValueReference * len(vr))(*vr)
        va = (fmi3Int32 * len(vr))(*[int(v) for v in values])
        return status_of(self.fmu.fmi3SetInt32, self.c, vra, len(vr), va, len(vr))

    def set_string(self, names: Sequence[str | int], values: Sequence[str | bytes | None]) -> int:
        """fmi3SetString; None passes a NULL pointer, bytes go as they are."""
        vr = self.refs(names)
        vra = (fmi3ValueReference * len(vr))(*vr)
        va = (fmi3String * len(vr))(*[v.encode() if isinstance(v, str) else v for v in values])
        return status_of(self.fmu.fmi3SetString, self.c, vra, len(vr), va, len(vr))

    def set(self, values: Mapping[str, Any]) -> int:
        """Set variables of any type by name, one call per type; the worst status."""
        return set_by_type(self, values)

    def get_real_status(self, names: Sequence[str | int]) -> tuple[int, np.ndarray]:
        vr = self.refs(names)
        vra = (fmi3ValueReference * len(vr))(*vr)
        va = (fmi3Float64 * len(vr))()
        status = status_of(self.fmu.fmi3GetFloat64, self.c, vra, len(vr), va, len(vr))
        return status, np.array(va[:], dtype=float)

    def get_real(self, names: Sequence[str | int]) -> np.ndarray:
        status, values = self.get_real_status(names)
        if status != OK:
            raise RuntimeError(f"fmi3GetFloat64 returned {STATUS_NAMES[status]}: {self.log[-3:]}")
        return values

    def get_integer(self, names: Sequence[str | int]) -> list[int]:
        vr = self.refs(names)
        vra = (fmi3ValueReference * len(vr))(*vr)
        va = (fmi3Int32 * len(vr))()
        status = status_of(self.fmu.fmi3GetInt32, self.c, vra, len(vr), va, len(vr))
        if status != OK:
            raise RuntimeError(f"fmi3GetInt32 returned {STATUS_NAMES[status]}")
        return list(va)

    def get_string(self, names: Sequence[str | int]) -> list[str]:
        vr = self.refs(names)
        vra = (fmi3ValueReference * len(vr))(*vr)
        va = (fmi3String * len(vr))()
        status = status_of(self.fmu.fmi3GetString, self.c, vra, len(vr), va, len(vr))
        if status != OK:
            raise RuntimeError(f"fmi3GetString returned {STATUS_NAMES[status]}")
        return [v.decode() for v in va]

    def outputs(self) -> np.ndarray:
        return self.get_real(OUTPUTS)

    # -- stepping

    def do_step(self, t: float, h: float) -> int:
        event, terminate, early = fmi3Boolean(), fmi3Boolean(), fmi3Boolean()
        last = fmi3Float64()
        status = status_of(self.fmu.fmi3DoStep, self.c, t, h, fmi3Boolean(True),
                           ctypes.byref(event), ctypes.byref(terminate), ctypes.byref(early),
                           ctypes.byref(last))
        self.last_time = last.value
        return status

    def set_inputs(self, tau: Sequence[float], speed: float = 0.0, direction: float = 0.0) -> int:
        return self.set_real(INPUTS, [*tau, speed, direction])

    # -- FMU state

    def get_state(self, state: Any = None) -> tuple[int, Any]:
        state = fmi3FMUState() if state is None else state
        return status_of(self.fmu.fmi3GetFMUState, self.c, ctypes.byref(state)), state

    def set_state(self, state: Any) -> int:
        return status_of(self.fmu.fmi3SetFMUState, self.c, state)

    def free_state(self, state: Any) -> int:
        return status_of(self.fmu.fmi3FreeFMUState, self.c, ctypes.byref(state))

    def serialize(self, state: Any) -> bytes:
        size = ctypes.c_size_t()
        status = status_of(self.fmu.fmi3SerializedFMUStateSize, self.c, state, ctypes.byref(size))
        if status != OK:
            raise RuntimeError(f"fmi3SerializedFMUStateSize returned {STATUS_NAMES[status]}")
        buf = (ctypes.c_uint8 * size.value)()
        status = status_of(self.fmu.fmi3SerializeFMUState, self.c, state, buf, size)
        if status != OK:
            raise RuntimeError(f"fmi3SerializeFMUState returned {STATUS_NAMES[status]}")
        return bytes(buf)

    def snapshot(self) -> bytes:
        status, state = self.get_state()
        if status != OK:
            raise RuntimeError(f"fmi3GetFMUState returned {STATUS_NAMES[status]}")
        try:
            return self.serialize(state)
        finally:
            self.free_state(state)

    def deserialize(self, blob: bytes) -> tuple[int, Any]:
        state = fmi3FMUState()
        buf = (ctypes.c_uint8 * len(blob)).from_buffer_copy(blob)
        status = status_of(self.fmu.fmi3DeserializeFMUState, self.c, buf, len(blob),
                           ctypes.byref(state))
        return status, state

    def restore(self, blob: bytes) -> int:
        status, state = self.deserialize(blob)
        if status != OK:
            return status
        try:
            return self.set_state(state)
        finally:
            self.free_state(state)
