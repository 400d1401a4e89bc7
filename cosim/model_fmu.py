"""One instance of a model FMU other than the plant (the controller, the mission), FMI 2.0 or 3.0.

:class:`ModelFMU` is the small importer behind :mod:`cosim.fmu_models`: it unzips and loads
the archive (fmpy), sets the parameters by name with the setter of their type (Real, Integer,
String, Boolean: the controller's ``kind`` and the mission's ``trajectory.kind`` are
Strings), and moves fixed blocks of Real and Integer variables through preallocated ctypes
buffers with the loaded C functions called directly (fmpy's Python wrappers cost about
1 µs a call, a third of the controller FMU's step). A failing call becomes
:class:`cosim.errors.FMUError` with the FMU's last log lines.

The plant has its own importer (:mod:`cosim.plant_fmu`: its inputs, start values and
outputs are fixed by the plant contract); this one knows nothing about any model.
"""

from __future__ import annotations

import contextlib
import ctypes
import shutil
import tempfile
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import FMUError
from cosim.model_description import fmi_version_of

__all__ = ["ModelFMU", "VariableBlock"]

_LABELS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")

#: FMI type -> fmpy's setter method, per FMI version (parameters, set once per run)
_SETTERS = {
    "2.0": {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger",
            "Boolean": "setBoolean", "String": "setString"},
    "3.0": {"Float64": "setFloat64", "Int32": "setInt32", "Int64": "setInt64",
            "Enumeration": "setInt64", "Boolean": "setBoolean", "String": "setString"},
}
#: (Real block get, Real block set, Integer block get) C functions per FMI version
_BLOCK_FUNCTIONS = {
    "2.0": ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger"),
    "3.0": ("fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32"),
}


class VariableBlock:
    """A fixed list of variables of one type and its buffer (:attr:`values`, a numpy array)."""

    def __init__(self, refs: Sequence[int], ctype: Any) -> None:
        self.n = len(refs)
        self._vr = (ctypes.c_uint * self.n)(*refs)
        self._buf = (ctype * self.n)()
        #: the values (a numpy view of the ctypes buffer: fill it before a set, read it after a get)
        self.values = np.ctypeslib.as_array(self._buf) if self.n else np.zeros(0)
        self.vr_address = ctypes.addressof(self._vr)
        self.buf_address = ctypes.addressof(self._buf)


class ModelFMU:
    """One instance of a Co-Simulation FMU (FMI 2.0 or 3.0) as a context manager.

    Parameters
    ----------
    path : str or Path
        The ``.fmu`` file.
    parameters : mapping
        Parameter values by FMI name, set before every initialization.
    instance_name : str
        Instance name passed to the FMU.
    """

    def __init__(self, path: str | Path, parameters: Mapping[str, Any] | None = None, *,
                 instance_name: str = "model") -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise FMUError(f"FMU file {str(self.path)!r} does not exist")
        self.fmi_version = fmi_version_of(self.path)
        if self.fmi_version not in _SETTERS:
            raise FMUError(f"{self.path} is an FMI {self.fmi_version or '?'} FMU; FMI 2.0 and "
                           "3.0 are supported")
        self.parameters = dict(parameters or {})
        self.instance_name = instance_name
        self.log: deque[str] = deque(maxlen=50)
        self._unzip_dir: str | None = None
        self._fmu: Any = None
        self._initialized = False
        self.variables: dict[str, Any] = {}

    # -- opening and closing ----------------------------------------------------------------
    def __enter__(self) -> ModelFMU:
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _open(self) -> None:
        from fmpy import extract, read_model_description

        self._unzip_dir = tempfile.mkdtemp(prefix="auv_model_")
        try:
            # the sources and documentation are not needed to run (only binaries/, resources/)
            extract(str(self.path), self._unzip_dir,
                    include=lambda n: not n.startswith(("sources/", "documentation/")))
            md = read_model_description(self._unzip_dir)
        except Exception as exc:  # fmpy raises bare Exception for bad archives
            raise FMUError(f"cannot read {self.path}: {exc}") from exc
        if md.coSimulation is None:
            raise FMUError(f"{self.path} is not a Co-Simulation FMU")
        self.model_description = md
        self.variables = {v.name: v for v in md.modelVariables}
        setters = _SETTERS[self.fmi_version]
        for name in self.parameters:
            var = self.variables.get(name)
            if var is None or var.causality != "parameter":
                raise FMUError(f"{self.path.name} has no parameter {name!r}")
            if var.type not in setters:
                raise FMUError(f"parameter {name!r} of {self.path.name} is a {var.type}: "
                               f"only {', '.join(setters)} parameters can be set")
        try:
            if self.fmi_version == "2.0":
                from fmpy.fmi2 import FMU2Slave

                self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._unzip_dir,
                                      modelIdentifier=md.coSimulation.modelIdentifier,
                                      instanceName=self.instance_name)
            else:
                from fmpy.fmi3 import FMU3Slave

                self._fmu = FMU3Slave(guid=md.guid, unzipDirectory=self._unzip_dir,
                                      modelIdentifier=md.coSimulation.modelIdentifier,
                                      instanceName=self.instance_name)
        except Exception as exc:
            raise FMUError(f"cannot load {self.path}: {exc}") from exc
        self._bind()
        with self._fmi_error("instantiate"):
            if self.fmi_version == "2.0":
                self._fmu.instantiate(callbacks=self._callbacks)
            else:
                self._fmu.instantiate(logMessage=self._logger3)

    def _bind(self) -> None:
        fns = self._fmu._functions
        void_p, size_t, c_int = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int
        if self.fmi_version == "2.0":
            from fmpy import calloc, free
            from fmpy.fmi2 import (
                fmi2CallbackAllocateMemoryTYPE,
                fmi2CallbackFreeMemoryTYPE,
                fmi2CallbackFunctions,
                fmi2CallbackLoggerTYPE,
            )

            def logger2(env: object, inst: bytes, status: int, cat: bytes, msg: bytes) -> None:
                self._log_entry(status, msg)

            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(logger2)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            with contextlib.suppress(Exception):  # formats printf-style messages natively
                from fmpy.logging import addLoggerProxy

                addLoggerProxy(ctypes.byref(cb))
            self._callbacks, self._logger_ref = cb, logger2
            block = ctypes.CFUNCTYPE(c_int, void_p, void_p, size_t, void_p)
            do_step = ctypes.CFUNCTYPE(c_int, void_p, ctypes.c_double, ctypes.c_double, c_int)
        else:
            def logger3(env: object, status: int, cat: bytes, msg: bytes) -> None:
                self._log_entry(status, msg)

            self._logger3 = logger3
            block = ctypes.CFUNCTYPE(c_int, void_p, void_p, size_t, void_p, size_t)
            do_step = ctypes.CFUNCTYPE(c_int, void_p, ctypes.c_double, ctypes.c_double,
                                       ctypes.c_bool, void_p, void_p, void_p, void_p)
            self._flags = (ctypes.c_bool * 3)()
            self._last_time = ctypes.c_double()
            base = ctypes.addressof(self._flags)
            self._step_out = (base, base + 1, base + 2, ctypes.addressof(self._last_time))
        get_real, set_real, get_int = _BLOCK_FUNCTIONS[self.fmi_version]
        # fmpy loaded the functions with typed arguments; the same C functions are called here
        # through void* signatures with the buffers' addresses (plain integers convert fastest)
        self._c_get = block(_address(fns[get_real]))
        self._c_set = block(_address(fns[set_real]))
        self._c_get_int = block(_address(fns[get_int]))
        self._c_do_step = do_step(_address(fns[f"fmi{self.fmi_version[0]}DoStep"]))

    def close(self) -> None:
        """Terminate (if initialized), free the instance and remove the unzipped folder."""
        fmu = self._fmu
        if fmu is not None:
            if self._initialized:
                with contextlib.suppress(Exception):
                    fmu.terminate()
            with contextlib.suppress(Exception):
                fmu.freeInstance()
            self._fmu = None
            self._initialized = False
        if self._unzip_dir is not None:
            shutil.rmtree(self._unzip_dir, ignore_errors=True)
            self._unzip_dir = None

    # -- errors ------------------------------------------------------------------------------
    def _log_entry(self, status: int, msg: bytes | None) -> None:
        label = _LABELS[status] if 0 <= status < len(_LABELS) else str(status)
        self.log.append(f"[{label}] {(msg or b'').decode('utf-8', 'replace')}")

    def error(self, what: str, function: str, status: int) -> FMUError:
        """Return the :class:`FMUError` of ``function`` returning ``status`` during ``what``."""
        label = _LABELS[status].lower() if 0 <= status < len(_LABELS) else "illegal status"
        lines = [ln for ln in self.log if not ln.startswith("[OK]")][-3:]
        log = ("; FMU log: " + " | ".join(lines)) if lines else ""
        return FMUError(f"{self.path.name}: {what}: {function} returned {label} ({status}){log}")

    @contextlib.contextmanager
    def _fmi_error(self, what: str) -> Any:
        from fmpy.fmi1 import FMICallException

        try:
            yield
        except FMICallException as exc:
            raise self.error(what, exc.function, exc.status) from exc

    # -- experiment --------------------------------------------------------------------------
    def initialize(self, t0: float = 0.0) -> None:
        """Start an experiment at ``t0`` [s] with :attr:`parameters` (resets a used instance)."""
        fmu = self._fmu
        if fmu is None:
            raise FMUError(f"{self.path.name} used outside its `with` block")
        setters = _SETTERS[self.fmi_version]
        with self._fmi_error("initialization"):
            if self._initialized:
                fmu.reset()
                self._initialized = False
            self.log.clear()
            if self.fmi_version == "2.0":
                fmu.setupExperiment(startTime=t0)
                fmu.enterInitializationMode()
            else:
                fmu.enterInitializationMode(startTime=t0)
            for name, value in self.parameters.items():
                var = self.variables[name]
                getattr(fmu, setters[var.type])([var.valueReference], [value])
            fmu.exitInitializationMode()
        self._initialized = True

    def block(self, names: Sequence[str], integer: bool = False) -> VariableBlock:
        """Return a :class:`VariableBlock` of these Real (or ``integer``: Integer) variables."""
        missing = [n for n in names if n not in self.variables]
        if missing:
            raise FMUError(f"{self.path.name} lacks the variables {', '.join(missing)}")
        ctype: Any = ctypes.c_double
        if integer:
            ctype = ctypes.c_int if self.fmi_version == "2.0" else ctypes.c_int32
        return VariableBlock([self.variables[n].valueReference for n in names], ctype)

    def get(self, block: VariableBlock, integer: bool = False) -> np.ndarray:
        """Read the block's variables into ``block.values`` and return it (shared)."""
        fn = self._c_get_int if integer else self._c_get
        c = self._fmu.component
        if self.fmi_version == "2.0":
            status = fn(c, block.vr_address, block.n, block.buf_address)
        else:
            status = fn(c, block.vr_address, block.n, block.buf_address, block.n)
        if status > 1:
            raise self.error("reading outputs", _BLOCK_FUNCTIONS[self.fmi_version][2 if integer
                                                                                   else 0], status)
        return block.values

    def step_functions(self) -> tuple[Any, Any, Any, Any, int]:
        """Return (set Real, doStep, get Real, get Integer) C functions and the instance address.

        For a caller's own per-step path (:class:`cosim.fmu_models.FMUController`): FMI 2.0
        signatures ``set(c, vr*, n, values*)``, ``do_step(c, t, h, 1)``; FMI 3.0 adds
        ``nValues`` and :meth:`do_step`'s out-parameters (use :meth:`do_step` there).
        """
        c = self._fmu.component
        address = c.value if isinstance(c, ctypes.c_void_p) else c
        return self._c_set, self._c_do_step, self._c_get, self._c_get_int, int(address or 0)

    def set(self, block: VariableBlock) -> None:
        """Write ``block.values`` (Real) into the FMU."""
        c = self._fmu.component
        if self.fmi_version == "2.0":
            status = self._c_set(c, block.vr_address, block.n, block.buf_address)
        else:
            status = self._c_set(c, block.vr_address, block.n, block.buf_address, block.n)
        if status > 1:
            raise self.error("writing inputs", _BLOCK_FUNCTIONS[self.fmi_version][1], status)

    def do_step(self, t: float, h: float) -> None:
        """Step from the communication point ``t`` by ``h`` [s]."""
        c = self._fmu.component
        if self.fmi_version == "2.0":
            status = self._c_do_step(c, t, h, 1)
        else:
            status = self._c_do_step(c, t, h, True, *self._step_out)
            if status <= 1 and self._flags[1]:
                raise self.error(f"step at t = {t:.6g} s", "fmi3DoStep (terminateSimulation)",
                                 status)
        if status > 1:
            raise self.error(f"step at t = {t:.6g} s", f"fmi{self.fmi_version[0]}DoStep",
                             status)


def _address(fn: Any) -> int:
    address = ctypes.cast(fn, ctypes.c_void_p).value
    assert address is not None
    return address
