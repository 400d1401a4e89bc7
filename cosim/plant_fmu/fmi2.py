"""The FMI 2.0 variant of the plant importer (fmpy's ``FMU2Slave``)."""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np

from cosim.plant_fmu.base import PlantFMU, _component_address, _function_address

__all__ = ["PlantFMU2"]


class PlantFMU2(PlantFMU):
    """The FMI 2.0 variant of :class:`PlantFMU` (fmpy's ``FMU2Slave``)."""

    fmi_version = "2.0"
    _PARAMETER_SETTERS = {
        "Real": ("fmi2SetReal", ctypes.c_double, float),
        "Integer": ("fmi2SetInteger", ctypes.c_int, int),
        "Enumeration": ("fmi2SetInteger", ctypes.c_int, int),
        "Boolean": ("fmi2SetBoolean", ctypes.c_int, int),
    }

    def _slave_class(self) -> Any:
        from fmpy.fmi2 import FMU2Slave

        return FMU2Slave

    def _make_callbacks(self) -> Any:
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        entry = self._logger_entry

        def logger(env: object, instance: bytes, status: int, category: bytes, msg: bytes) -> None:
            entry(status, category, msg)

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:  # a native proxy formats printf-style varargs before calling the Python logger
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(cb))
        except Exception:  # pragma: no cover - the proxy ships with every fmpy wheel
            pass
        self._logger_ref = logger  # keep the Python callable alive with the ctypes thunk
        return cb

    def _bind_step_functions(self) -> None:
        self._c_get = self._fmu._functions["fmi2GetReal"]
        self._c_set = self._fmu._functions["fmi2SetReal"]
        self._c_do_step = self._fmu._functions["fmi2DoStep"]

    def _call_instantiate(self) -> None:
        self._fmu.instantiate(callbacks=self._callbacks, loggingOn=self.logging_on)

    def _call_free_instance(self) -> None:
        self._fmu.freeInstance()

    def _call_free_instance_keep_library(self) -> None:
        self._fmu.fmi2FreeInstance(self._fmu.component)

    def _call_reset(self) -> None:
        self._fmu.reset()

    def _call_initialize(self, t0: float) -> None:
        fmu = self._fmu
        c = fmu.component
        for setter, vr, values in self._param_sets:
            getattr(fmu, setter)(c, vr, len(vr), values)
        fmu.fmi2SetReal(c, self._vr_start, self._n_start, self._buf_start)
        fmu.setupExperiment(startTime=t0)
        fmu.enterInitializationMode()
        fmu.fmi2SetReal(c, self._vr_in, self._n_in, self._buf_in)
        fmu.exitInitializationMode()

    def read(self) -> np.ndarray:
        """Read the outputs into :attr:`outputs` (n_outputs,) and return it (a shared view)."""
        status = self._c_get(self._fmu.component, self._vr_out, self._n_out, self._buf_out)
        if status > 1:
            raise self._to_fmu_error("reading the outputs", "fmi2GetReal", status)
        return self.outputs

    def exchange_and_step(self, t: float, h: float) -> np.ndarray:
        """Write :attr:`inputs`, step from ``t`` by ``h`` [s], read :attr:`outputs`.

        The per-step path: ``fmi2SetReal``, ``fmi2DoStep``, ``fmi2GetReal`` called directly.
        """
        c = self._fmu.component
        status = self._c_set(c, self._vr_in, self._n_in, self._buf_in)
        if status > 1:
            raise self.step_error(t, "fmi2SetReal", status)
        status = self._c_do_step(c, t, h, 1)
        if status > 1:
            raise self.step_error(t, "fmi2DoStep", status)
        status = self._c_get(c, self._vr_out, self._n_out, self._buf_out)
        if status > 1:
            raise self.step_error(t, "fmi2GetReal", status)
        return self.outputs

    #: the functions of :meth:`compiled_step_args` by the failure codes of cosim.compiled_loop
    STEP_FUNCTIONS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")

    def compiled_step_args(self) -> tuple[Any, ...]:
        """Return fmi2SetReal, fmi2DoStep, fmi2GetReal as C pointers and their arguments."""
        size_t, c_int, c_double = ctypes.c_size_t, ctypes.c_int, ctypes.c_double
        values = ctypes.CFUNCTYPE(c_int, size_t, size_t, size_t, size_t)
        do_step = ctypes.CFUNCTYPE(c_int, size_t, c_double, c_double, c_int)
        addr = _function_address
        fns = self._fmu._functions
        return (
            values(addr(fns["fmi2SetReal"])), do_step(addr(fns["fmi2DoStep"])),
            values(addr(fns["fmi2GetReal"])), _component_address(self._fmu.component),
            ctypes.addressof(self._vr_in), self._n_in, ctypes.addressof(self._buf_in),
            ctypes.addressof(self._vr_out), self._n_out, ctypes.addressof(self._buf_out),
        )
