"""One instance of the AUV plant FMU behind preallocated buffers (the master's importer).

:class:`PlantFMU` owns one FMU instance (the unzipped folder, the shared library, the FMI
state machine) behind a context manager, looks value references up once and moves values
through preallocated ctypes buffers with the low-level ``fmi2GetReal`` / ``fmi2SetReal`` /
``fmi2DoStep`` functions fmpy loaded. Every failure (an fmpy ``FMICallException`` or an
error status) becomes :class:`cosim.errors.FMUError` in :meth:`PlantFMU._to_fmu_error`,
carrying the FMU's recent log lines.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import shutil
import tempfile
from collections import deque
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import FMUError

__all__ = ["INPUT_NAMES", "OUTPUT_NAMES", "START_NAMES", "PlantFMU"]

_DOF = ("X", "Y", "Z", "K", "M", "N")
_ETA = ("x", "y", "z", "phi", "theta", "psi")
_NU = ("u", "v", "w", "p", "q", "r")

#: Output variables read every step, in this order: eta (6), nu (6), nu_dot (6).
OUTPUT_NAMES = (
    tuple(f"eta.{n}" for n in _ETA)
    + tuple(f"nu.{n}" for n in _NU)
    + tuple(f"nu_dot.{n}" for n in _NU)
)
#: Input variables written every step, in this order: tau (6), current speed, direction.
INPUT_NAMES = tuple(f"tau.{n}" for n in _DOF) + ("current.speed", "current.direction")
#: Initial-state parameters, in the order (eta0, nu0).
START_NAMES = tuple(f"eta0.{n}" for n in _ETA) + tuple(f"nu0.{n}" for n in _NU)


@dataclass
class _FMIState:
    instantiated: bool = False
    initialized: bool = False  # between exitInitializationMode and terminate
    broken: bool = False  # an error status was returned: only reset/free are allowed
    log: deque[str] = field(default_factory=lambda: deque(maxlen=50))


class PlantFMU:
    """One instance of the AUV plant FMU, with its unzipped folder, as a context manager.

    ``with PlantFMU(path) as plant:`` extracts and loads the FMU and instantiates it;
    leaving the block terminates (when initialized), frees the instance and removes the
    unzipped folder, also when an exception is propagating. :meth:`initialize` starts a
    new experiment from a given state; a second call resets the same instance with
    ``fmi2Reset`` (cheaper than a fresh instantiate), falling back to a new instance if the
    reset is refused.

    Parameters
    ----------
    path : str or Path, optional
        The ``.fmu`` file; default :func:`cosim.fmu_path`.
    instance_name : str
        Instance name passed to ``fmi2Instantiate``.
    logging_on : bool
        Ask the FMU for debug logging. Error and warning messages are always collected.
    parameters : mapping, optional
        Parameter values by FMI name (``{"m": 7000.0, "I_o[3,3]": 14000.0}``), set before
        every initialization (an ``fmi2Reset`` brings back the start values).
    variables : mapping, optional
        This toolchain's variable name -> the FMU's (``{"tau.X": "Fx"}``) for a plant FMU
        whose names differ; unmapped names are looked up as they are.
    """

    def __init__(
        self,
        path: str | Path | None = None,
        *,
        instance_name: str = "auv",
        logging_on: bool = False,
        parameters: Mapping[str, float | int | bool] | None = None,
        variables: Mapping[str, str] | None = None,
    ) -> None:
        from cosim import fmu_path

        self.path = Path(path) if path is not None else fmu_path()
        if not self.path.is_file():
            raise FMUError(f"FMU file {str(self.path)!r} does not exist")
        self.instance_name = instance_name
        self.logging_on = logging_on
        self.parameters: dict[str, float | int | bool] = dict(parameters or {})
        self.variables: dict[str, str] = dict(variables or {})
        #: (FMI setter name, value references, values) per type, filled on open
        self._param_sets: list[tuple[str, Any, Any]] = []
        self._state = _FMIState()
        #: warning messages of the FMU not yet reported (the master turns them into events)
        self.warnings: list[str] = []
        self._unzip_dir: str | None = None
        self._fmu: Any = None
        self._callbacks: Any = None
        self.model_description: Any = None
        self.guid = ""
        #: SHA-256 of the .fmu file (recorded, so a replay can tell a different build)
        self.sha256 = ""
        self.model_description_xml = b""
        self._n_out = len(OUTPUT_NAMES)
        self._n_in = len(INPUT_NAMES)
        self._n_start = len(START_NAMES)
        self._vr_out = (ctypes.c_uint * self._n_out)()
        self._vr_in = (ctypes.c_uint * self._n_in)()
        self._vr_start = (ctypes.c_uint * self._n_start)()
        self._buf_out = (ctypes.c_double * self._n_out)()
        self._buf_in = (ctypes.c_double * self._n_in)()
        self._buf_start = (ctypes.c_double * self._n_start)()
        #: numpy views sharing memory with the ctypes buffers (no copies on the step path)
        self.outputs = np.ctypeslib.as_array(self._buf_out)
        self.inputs = np.ctypeslib.as_array(self._buf_in)
        self._start = np.ctypeslib.as_array(self._buf_start)

    # -- context manager ------------------------------------------------------------------
    def __enter__(self) -> PlantFMU:
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def log_lines(self) -> list[str]:
        """The FMU's most recent log messages (up to 50), oldest first."""
        return list(self._state.log)

    def _open(self) -> None:
        import zipfile

        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        try:
            self.model_description = read_model_description(str(self.path))
            with zipfile.ZipFile(self.path) as zf:
                self.model_description_xml = zf.read("modelDescription.xml")
        except Exception as exc:  # fmpy raises bare Exception for bad archives
            raise FMUError(f"cannot read {self.path}: {exc}") from exc
        md = self.model_description
        if md.coSimulation is None:
            raise FMUError(f"{self.path} does not support FMI 2.0 Co-Simulation")
        self.guid = md.guid
        self.sha256 = hashlib.sha256(self.path.read_bytes()).hexdigest()
        by_name = {v.name: v for v in md.modelVariables}
        vrs = {n: v.valueReference for n, v in by_name.items()}
        fmi_name = self.variables.get
        missing = [n for n in OUTPUT_NAMES + INPUT_NAMES + START_NAMES
                   if fmi_name(n, n) not in vrs]
        if missing:
            raise FMUError(f"{self.path} lacks the variables {', '.join(missing)} (plant.md §3); "
                           "map foreign names with `variables`")
        for buf, names in (
            (self._vr_out, OUTPUT_NAMES),
            (self._vr_in, INPUT_NAMES),
            (self._vr_start, START_NAMES),
        ):
            for i, n in enumerate(names):
                buf[i] = vrs[fmi_name(n, n)]
        self._param_sets = self._parameter_buffers(by_name)
        self._unzip_dir = tempfile.mkdtemp(prefix="auv6dof_")
        extract(str(self.path), self._unzip_dir)
        try:
            self._fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=self._unzip_dir,
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=self.instance_name,
            )
        except Exception as exc:
            raise FMUError(f"cannot load {self.path}: {exc}") from exc
        self._callbacks = self._make_callbacks()
        # the per-step path calls the FMU's functions directly (fmpy loaded them with their
        # argtypes); skipping its Python wrapper (_call) saves ~0.3 us per call: 4.5 -> 3.6 us
        # per set + doStep + get exchange on this machine
        self._c_get = self._fmu._functions["fmi2GetReal"]
        self._c_set = self._fmu._functions["fmi2SetReal"]
        self._c_do_step = self._fmu._functions["fmi2DoStep"]
        self._instantiate()

    def _parameter_buffers(self, by_name: Mapping[str, Any]) -> list[tuple[str, Any, Any]]:
        """Return (setter, value references, values) ctypes arrays per FMI type."""
        groups: dict[str, tuple[list[int], list[Any]]] = {}
        for name, value in self.parameters.items():
            var = by_name.get(name)
            if var is None or var.causality not in ("parameter", "calculatedParameter"):
                raise FMUError(f"{self.path.name} has no parameter {name!r}")
            if var.type not in ("Real", "Integer", "Enumeration", "Boolean"):
                raise FMUError(f"parameter {name!r} of {self.path.name} is a {var.type}: "
                               "only Real, Integer and Boolean parameters can be set")
            kind = "Integer" if var.type == "Enumeration" else var.type
            vr, values = groups.setdefault(kind, ([], []))
            vr.append(var.valueReference)
            values.append(value)
        ctype: dict[str, Any] = {"Real": ctypes.c_double, "Integer": ctypes.c_int,
                                 "Boolean": ctypes.c_int}
        out = []
        for kind, (vr, values) in groups.items():
            conv = float if kind == "Real" else int
            out.append((f"fmi2Set{kind}", (ctypes.c_uint * len(vr))(*vr),
                        (ctype[kind] * len(vr))(*[conv(v) for v in values])))
        return out

    def _make_callbacks(self) -> Any:
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        log = self._state.log
        labels = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")

        warnings = self.warnings

        def logger(env: object, instance: bytes, status: int, category: bytes, msg: bytes) -> None:
            label = labels[status] if 0 <= status < len(labels) else str(status)
            text = (msg or b"").decode("utf-8", "replace")
            log.append(f"[{label}] {(category or b'').decode('utf-8', 'replace')}: {text}")
            if status == 1:
                warnings.append(text)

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

    def _instantiate(self) -> None:
        with self._fmi_error("fmi2Instantiate"):
            try:
                self._fmu.instantiate(callbacks=self._callbacks, loggingOn=self.logging_on)
            except Exception as exc:
                if type(exc).__name__ == "FMICallException":
                    raise
                raise FMUError(f"fmi2Instantiate failed: {exc}{self._log_suffix()}") from exc
        self._state.instantiated = True
        self._state.initialized = False
        self._state.broken = False

    def close(self) -> None:
        """Terminate (if initialized), free the instance and remove the unzipped folder."""
        fmu = self._fmu
        st = self._state
        if fmu is not None:
            if st.initialized and not st.broken:
                with contextlib.suppress(Exception):
                    fmu.terminate()
            if st.instantiated:
                with contextlib.suppress(Exception):
                    fmu.freeInstance()  # also unloads the shared library
            else:
                with contextlib.suppress(Exception):
                    fmu.freeLibrary()
            st.instantiated = st.initialized = False
            self._fmu = None
        if self._unzip_dir is not None:
            shutil.rmtree(self._unzip_dir, ignore_errors=True)
            self._unzip_dir = None

    # -- the one place where FMI failures become FMUError ----------------------------------
    def _log_suffix(self) -> str:
        lines = [ln for ln in self._state.log if not ln.startswith("[OK]")][-5:]
        return ("; FMU log: " + " | ".join(lines)) if lines else ""

    def _to_fmu_error(self, what: str, function: str, status: int) -> FMUError:
        """Return the :class:`FMUError` of an FMI call that returned ``status`` > warning."""
        labels = ("ok", "warning", "discard", "error", "fatal", "pending")
        label = labels[status] if 0 <= status < len(labels) else "illegal status"
        self._state.broken = True
        return FMUError(f"{what}: {function} returned {label} ({status}){self._log_suffix()}")

    @contextlib.contextmanager
    def _fmi_error(self, what: str) -> Iterator[None]:
        """Turn fmpy's ``FMICallException`` raised inside the block into :class:`FMUError`."""
        from fmpy.fmi1 import FMICallException

        try:
            yield
        except FMICallException as exc:
            raise self._to_fmu_error(what, exc.function, exc.status) from exc

    # -- experiment -----------------------------------------------------------------------
    def initialize(self, t0: float, eta0: np.ndarray, nu0: np.ndarray) -> None:
        """Start an experiment at ``t0`` [s] from ``eta0`` (6,) [m, rad], ``nu0`` (6,) [m/s, rad/s].

        Resets the instance if it was used before. Inputs (tau, current) start at 0.
        """
        st = self._state
        fmu = self._fmu
        if fmu is None:
            raise FMUError("PlantFMU used outside its `with` block")
        if st.initialized or st.broken:
            try:
                with self._fmi_error("fmi2Reset"):
                    if st.initialized and not st.broken:
                        fmu.terminate()
                    st.initialized = False
                    fmu.reset()
                st.broken = False
            except FMUError:
                with contextlib.suppress(Exception):
                    fmu.fmi2FreeInstance(fmu.component)
                st.instantiated = False
                self._instantiate()
        st.log.clear()
        self.warnings.clear()
        self._start[:6] = eta0
        self._start[6:] = nu0
        self.inputs[:] = 0.0
        c = fmu.component
        with self._fmi_error("initialization"):
            for setter, vr, values in self._param_sets:
                getattr(fmu, setter)(c, vr, len(vr), values)
            fmu.fmi2SetReal(c, self._vr_start, self._n_start, self._buf_start)
            fmu.setupExperiment(startTime=float(t0))
            fmu.enterInitializationMode()
            fmu.fmi2SetReal(c, self._vr_in, self._n_in, self._buf_in)
            fmu.exitInitializationMode()
        st.initialized = True

    def read(self) -> np.ndarray:
        """Read eta, nu, nu_dot into :attr:`outputs` (18,) and return it (a shared view)."""
        status = self._c_get(self._fmu.component, self._vr_out, self._n_out, self._buf_out)
        if status > 1:
            raise self._to_fmu_error("reading the outputs", "fmi2GetReal", status)
        return self.outputs

    def exchange_and_step(self, t: float, h: float) -> np.ndarray:
        """Write :attr:`inputs`, step from ``t`` by ``h`` [s], read :attr:`outputs`.

        This is the per-step path: three calls of the FMU's own ``fmi2SetReal``,
        ``fmi2DoStep`` and ``fmi2GetReal`` (the ctypes functions fmpy loaded, called
        directly on the preallocated buffers, statuses checked here).
        """
        c = self._fmu.component
        status = self._c_set(c, self._vr_in, self._n_in, self._buf_in)
        if status > 1:
            raise self._to_fmu_error(f"step at t = {t:.6g} s", "fmi2SetReal", status)
        status = self._c_do_step(c, t, h, 1)
        if status > 1:
            raise self._to_fmu_error(f"step at t = {t:.6g} s", "fmi2DoStep", status)
        status = self._c_get(c, self._vr_out, self._n_out, self._buf_out)
        if status > 1:
            raise self._to_fmu_error(f"step at t = {t:.6g} s", "fmi2GetReal", status)
        return self.outputs
