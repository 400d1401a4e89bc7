"""The FMI 3.0 variant of the plant importer (fmpy's ``FMU3Slave``)."""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np

from cosim.errors import FMUError
from cosim.plant_fmu.base import PlantFMU, _component_address, _function_address

__all__ = ["PlantFMU3"]


class PlantFMU3(PlantFMU):
    """The FMI 3.0 variant of :class:`PlantFMU` (fmpy's ``FMU3Slave``).

    Instantiated without event mode, early return or intermediate variables; ``fmi3DoStep``'s
    four out-parameters are preallocated once, and a ``terminateSimulation`` the FMU sets is
    an :class:`FMUError`.
    """

    fmi_version = "3.0"
    _PARAMETER_SETTERS = {
        "Float64": ("fmi3SetFloat64", ctypes.c_double, float),
        "Float32": ("fmi3SetFloat32", ctypes.c_float, float),
        "Int8": ("fmi3SetInt8", ctypes.c_int8, int),
        "UInt8": ("fmi3SetUInt8", ctypes.c_uint8, int),
        "Int16": ("fmi3SetInt16", ctypes.c_int16, int),
        "UInt16": ("fmi3SetUInt16", ctypes.c_uint16, int),
        "Int32": ("fmi3SetInt32", ctypes.c_int32, int),
        "UInt32": ("fmi3SetUInt32", ctypes.c_uint32, int),
        "Int64": ("fmi3SetInt64", ctypes.c_int64, int),
        "UInt64": ("fmi3SetUInt64", ctypes.c_uint64, int),
        "Enumeration": ("fmi3SetInt64", ctypes.c_int64, int),
        "Boolean": ("fmi3SetBoolean", ctypes.c_bool, bool),
    }

    def _slave_class(self) -> Any:
        from fmpy.fmi3 import FMU3Slave

        return FMU3Slave

    def _make_callbacks(self) -> Any:
        # fmpy's FMU3Slave.instantiate wraps (and keeps) the Python callable itself
        entry = self._logger_entry

        def logger(env: object, status: int, category: bytes, msg: bytes) -> None:
            entry(status, category, msg)

        self._logger_ref = logger
        return logger

    def _bind_step_functions(self) -> None:
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64

        self._event = fmi3Boolean()
        self._terminate = fmi3Boolean()
        self._early = fmi3Boolean()
        self._last_time = fmi3Float64()
        # The three functions again, with every pointer typed as void* and passed as the
        # address of its preallocated buffer: ctypes then converts plain integers instead of
        # checking pointer objects (fmi3DoStep has four out-parameters), so the FMI 3.0 step
        # costs about what the FMI 2.0 one does (fmi3DoStep alone: 1.4 instead of 2.8 us).
        void_p, size_t = ctypes.c_void_p, ctypes.c_size_t
        values = ctypes.CFUNCTYPE(ctypes.c_int, void_p, void_p, size_t, void_p, size_t)
        do_step = ctypes.CFUNCTYPE(
            ctypes.c_int, void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool,
            void_p, void_p, void_p, void_p,
        )

        fns = self._fmu._functions
        self._c_get = values(_function_address(fns["fmi3GetFloat64"]))
        self._c_set = values(_function_address(fns["fmi3SetFloat64"]))
        self._c_do_step = do_step(_function_address(fns["fmi3DoStep"]))
        self._out_addresses = tuple(
            ctypes.addressof(x)
            for x in (self._event, self._terminate, self._early, self._last_time)
        )
        address = ctypes.addressof
        self._a_vr_in, self._a_buf_in = address(self._vr_in), address(self._buf_in)
        self._a_vr_out, self._a_buf_out = address(self._vr_out), address(self._buf_out)

    def _call_instantiate(self) -> None:
        # fmpy keeps its own reference to the callback it is given
        self._fmu.instantiate(loggingOn=self.logging_on, logMessage=self._logger_ref)

    def _call_free_instance(self) -> None:
        self._fmu.freeInstance()

    def _call_free_instance_keep_library(self) -> None:
        self._fmu.fmi3FreeInstance(self._fmu.component)

    def _call_reset(self) -> None:
        self._fmu.reset()

    def _call_initialize(self, t0: float) -> None:
        fmu = self._fmu
        c = fmu.component
        for setter, vr, values in self._param_sets:  # scalars: nValues = nvr
            getattr(fmu, setter)(c, vr, len(vr), values, len(values))
        fmu.fmi3SetFloat64(c, self._vr_start, self._n_start, self._buf_start, self._n_start)
        fmu.enterInitializationMode(startTime=t0)
        fmu.fmi3SetFloat64(c, self._vr_in, self._n_in, self._buf_in, self._n_in)
        fmu.exitInitializationMode()

    def read(self) -> np.ndarray:
        """Read the outputs into :attr:`outputs` (n_outputs,) and return it (a shared view)."""
        n = self._n_out
        status = self._c_get(self._fmu.component, self._a_vr_out, n, self._a_buf_out, n)
        if status > 1:
            raise self._to_fmu_error("reading the outputs", "fmi3GetFloat64", status)
        return self.outputs

    def exchange_and_step(self, t: float, h: float) -> np.ndarray:
        """Write :attr:`inputs`, step from ``t`` by ``h`` [s], read :attr:`outputs`.

        The per-step path: ``fmi3SetFloat64``, ``fmi3DoStep``, ``fmi3GetFloat64`` called directly.
        """
        c = self._fmu.component
        status = self._c_set(c, self._a_vr_in, self._n_in, self._a_buf_in, self._n_in)
        if status > 1:
            raise self.step_error(t, "fmi3SetFloat64", status)
        event, terminate, early, last_time = self._out_addresses
        status = self._c_do_step(c, t, h, True, event, terminate, early, last_time)
        if status > 1:
            raise self.step_error(t, "fmi3DoStep", status)
        if self._terminate.value:
            raise self.step_error(t, "terminateSimulation", 0)
        status = self._c_get(c, self._a_vr_out, self._n_out, self._a_buf_out, self._n_out)
        if status > 1:
            raise self.step_error(t, "fmi3GetFloat64", status)
        return self.outputs

    STEP_FUNCTIONS = ("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64")

    def step_error(self, t: float, function: str, status: int) -> FMUError:
        """Return the error of a failed step (also of a terminateSimulation the FMU set)."""
        if function == "terminateSimulation":  # fmi3DoStep set terminateSimulation
            self._state.broken = True
            return FMUError(
                f"step at t = {t:.6g} s: the FMU asked to terminate the simulation"
                f"{self._log_suffix()}"
            )
        return super().step_error(t, function, status)

    def compiled_step_args(self) -> tuple[Any, ...]:
        """Return fmi3SetFloat64, fmi3DoStep, fmi3GetFloat64 as C pointers and their arguments."""
        size_t, c_int, c_double = ctypes.c_size_t, ctypes.c_int, ctypes.c_double
        values = ctypes.CFUNCTYPE(c_int, size_t, size_t, size_t, size_t, size_t)
        do_step = ctypes.CFUNCTYPE(c_int, size_t, c_double, c_double, ctypes.c_bool,
                                   size_t, size_t, size_t, size_t)
        addr = _function_address
        fns = self._fmu._functions
        # doStep's out-parameters: event, terminate, early return (bools), last time
        self._loop_flags = np.zeros(3, dtype=np.uint8)
        self._loop_last = np.zeros(1)
        return (
            values(addr(fns["fmi3SetFloat64"])), do_step(addr(fns["fmi3DoStep"])),
            values(addr(fns["fmi3GetFloat64"])), _component_address(self._fmu.component),
            self._a_vr_in, self._n_in, self._a_buf_in, self._a_vr_out, self._n_out,
            self._a_buf_out, self._loop_flags.ctypes.data, self._loop_flags,
            self._loop_last.ctypes.data,
        )
