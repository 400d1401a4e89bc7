"""One instance of the AUV plant FMU behind preallocated buffers (the master's importer).

:class:`PlantFMU` owns one FMU instance (the unzipped folder, the shared library, the FMI
state machine) behind a context manager, looks value references up once and moves values
through preallocated ctypes buffers with the low-level functions fmpy loaded. It opens an
FMI 2.0 or an FMI 3.0 Co-Simulation FMU: ``PlantFMU(path)`` reads ``fmiVersion`` from the
file's modelDescription.xml and gives a :class:`PlantFMU2` (``fmi2SetReal`` /
``fmi2DoStep`` / ``fmi2GetReal``) or a :class:`PlantFMU3` (``fmi3SetFloat64`` /
``fmi3DoStep`` / ``fmi3GetFloat64``); the base class holds everything else. Every failure
(an fmpy ``FMICallException`` or an error status) becomes :class:`cosim.errors.FMUError` in
:meth:`PlantFMU._to_fmu_error`, carrying the FMU's recent log lines.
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
from typing import Any, ClassVar

import numpy as np

from cosim.channels import INPUT_NAMES, MEASURED_OUTPUTS, START_NAMES, output_signals
from cosim.errors import FMUError
from cosim.model_description import fmi_version_of

__all__ = ["PlantFMU", "PlantFMU2", "PlantFMU3", "fmi_version_of"]


@dataclass
class _FMIState:
    instantiated: bool = False
    initialized: bool = False  # between exitInitializationMode and terminate
    broken: bool = False  # an error status was returned: only reset/free are allowed
    log: deque[str] = field(default_factory=lambda: deque(maxlen=50))


class PlantFMU:
    """One instance of the AUV plant FMU, with its unzipped folder, as a context manager.

    ``PlantFMU(path)`` opens an FMI 2.0 or an FMI 3.0 Co-Simulation FMU: it reads the
    file's ``fmiVersion`` and constructs a :class:`PlantFMU2` or a :class:`PlantFMU3`
    (the variants differ only in the FMI calls; the per-step path of both calls the loaded
    C functions directly on the same preallocated buffers).

    ``with PlantFMU(path) as plant:`` extracts and loads the FMU and instantiates it;
    leaving the block terminates (when initialized), frees the instance and removes the
    unzipped folder, also when an exception is propagating. :meth:`initialize` starts a
    new experiment from a given state; a second call resets the same instance with
    ``fmi2Reset``/``fmi3Reset`` (cheaper than a fresh instantiate), falling back to a new
    instance if the reset is refused.

    Parameters
    ----------
    path : str or Path, optional
        The ``.fmu`` file (FMI 2.0 or 3.0); default :func:`cosim.fmu_path` (FMI 2.0).
    instance_name : str
        Instance name passed to the FMU's instantiate function.
    logging_on : bool
        Ask the FMU for debug logging. Error and warning messages are always collected.
    parameters : mapping, optional
        Parameter values by FMI name (``{"m": 7000.0, "I_o[3,3]": 14000.0}``), set before
        every initialization (a reset brings back the start values), by the setter of
        their FMI type (``fmi2SetReal``, ``fmi3SetFloat64``, ``fmi3SetBoolean``, ...).
    variables : mapping, optional
        This toolchain's variable name -> the FMU's (``{"tau.X": "Fx"}``) for a plant FMU
        whose names differ; unmapped names are looked up as they are.
    """

    #: the FMI version this class drives ("2.0" or "3.0")
    fmi_version = ""

    def __new__(cls, path: str | Path | None = None, **kwargs: Any) -> PlantFMU:
        """Give a :class:`PlantFMU2` or :class:`PlantFMU3` by the file's ``fmiVersion``."""
        if cls is PlantFMU:  # dispatch on the file's fmiVersion
            cls = PlantFMU2
            if path is not None and Path(path).is_file():
                version = fmi_version_of(path)
                variants: dict[str, type[PlantFMU]] = {"2.0": PlantFMU2, "3.0": PlantFMU3}
                if version not in variants:
                    raise FMUError(
                        f"{path} is an FMI {version or '?'} FMU; FMI 2.0 and 3.0 are supported"
                    )
                cls = variants[version]
        return super().__new__(cls)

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
        #: warnings the FMU has logged since it was opened (the compiled loop reads it)
        self.warning_count = np.zeros(1, dtype=np.int64)
        self._unzip_dir: str | None = None
        self._fmu: Any = None
        self._callbacks: Any = None
        self.model_description: Any = None
        self.guid = ""
        #: SHA-256 of the .fmu file (recorded, so a replay can tell a different build)
        self.sha256 = ""
        self.model_description_xml = b""
        #: the outputs read at every step, by this toolchain's signal name (mapped names
        #: translated): :data:`cosim.channels.MEASURED_OUTPUTS` first, then every other
        #: output of the model description (known once the FMU is open)
        self.output_names: tuple[str, ...] = ()
        self._n_in = len(INPUT_NAMES)
        self._n_start = len(START_NAMES)
        self._vr_in = (ctypes.c_uint * self._n_in)()
        self._vr_start = (ctypes.c_uint * self._n_start)()
        self._buf_in = (ctypes.c_double * self._n_in)()
        self._buf_start = (ctypes.c_double * self._n_start)()
        self._allocate_outputs(0)
        #: numpy views sharing memory with the ctypes buffers (no copies on the step path)
        self.inputs = np.ctypeslib.as_array(self._buf_in)
        self._start = np.ctypeslib.as_array(self._buf_start)

    def _allocate_outputs(self, n: int) -> None:
        self._n_out = n
        self._vr_out = (ctypes.c_uint * n)()
        self._buf_out = (ctypes.c_double * n)()
        #: the output buffer (a numpy view of the ctypes one), in :attr:`output_names` order
        self.outputs = np.ctypeslib.as_array(self._buf_out) if n else np.zeros(0)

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
        import fmpy
        from fmpy import extract, read_model_description

        # Extract what loading needs: modelDescription.xml, this platform's binaries/ folder
        # and whatever an FMU may read at run time (resources/, ...); not sources/,
        # documentation/ or the other platforms' binaries. For the bundled FMU that is 2 of
        # 267 files: 4 ms instead of 37 ms, and 8 ms less to delete (its sources/ holds 240
        # Eigen headers). Without a binary for this platform the whole archive is extracted,
        # as before (whatever builds or reports from sources/ finds them).
        platform = fmpy.platform if self.fmi_version == "2.0" else fmpy.platform_tuple
        own = f"binaries/{platform}/"
        not_loaded = ("sources/", "documentation/", "binaries/")
        found: list[str] = []

        def needed(name: str) -> bool:
            if name.startswith(own):
                found.append(name)
                return True
            return not name.startswith(not_loaded)

        self._unzip_dir = tempfile.mkdtemp(prefix="auv6dof_")
        unzip = Path(self._unzip_dir)
        try:
            extract(str(self.path), self._unzip_dir, include=needed)
            xml = unzip / "modelDescription.xml"
            if not xml.is_file():
                raise FMUError(f"cannot read {self.path}: the archive has no modelDescription.xml")
            self.model_description_xml = xml.read_bytes()
            self.model_description = read_model_description(self._unzip_dir)
            if not found:
                extract(str(self.path), self._unzip_dir)
        except FMUError:
            raise
        except Exception as exc:  # fmpy raises bare Exception for bad archives
            raise FMUError(f"cannot read {self.path}: {exc}") from exc
        md = self.model_description
        if md.fmiVersion != self.fmi_version or md.coSimulation is None:
            raise FMUError(f"{self.path} is not an FMI {self.fmi_version} Co-Simulation FMU")
        self.guid = md.guid  # FMI 3.0: the instantiationToken
        self.sha256 = hashlib.sha256(self.path.read_bytes()).hexdigest()
        by_name = {v.name: v for v in md.modelVariables}
        vrs = {n: v.valueReference for n, v in by_name.items()}
        fmi_name = self.variables.get
        missing = [n for n in MEASURED_OUTPUTS + INPUT_NAMES + START_NAMES
                   if fmi_name(n, n) not in vrs]
        if missing:
            raise FMUError(f"{self.path} lacks the variables {', '.join(missing)} (plant.md §3); "
                           "map foreign names with `variables`")
        # every output the model description declares is read (and recorded)
        self.output_names = output_signals(md.modelVariables, self.variables)
        self._allocate_outputs(len(self.output_names))
        for buf, names in (
            (self._vr_out, self.output_names),
            (self._vr_in, INPUT_NAMES),
            (self._vr_start, START_NAMES),
        ):
            for i, n in enumerate(names):
                buf[i] = vrs[fmi_name(n, n)]
        self._param_sets = self._parameter_buffers(by_name)
        try:
            self._fmu = self._slave_class()(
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
        self._bind_step_functions()
        self._instantiate()

    #: FMI type of a settable parameter -> (setter, ctypes element, Python conversion);
    #: filled by the version variants (Enumeration is set as the integer type it maps to)
    _PARAMETER_SETTERS: ClassVar[dict[str, tuple[str, Any, Any]]] = {}

    def _parameter_buffers(self, by_name: Mapping[str, Any]) -> list[tuple[str, Any, Any]]:
        """Return (setter, value references, values) ctypes arrays per FMI type."""
        groups: dict[str, tuple[list[int], list[Any]]] = {}
        setters = self._PARAMETER_SETTERS
        for name, value in self.parameters.items():
            var = by_name.get(name)
            if var is None or var.causality not in ("parameter", "calculatedParameter"):
                raise FMUError(f"{self.path.name} has no parameter {name!r}")
            if var.type not in setters:
                raise FMUError(f"parameter {name!r} of {self.path.name} is a {var.type}: "
                               f"only {', '.join(sorted(setters))} parameters can be set")
            setter = setters[var.type][0]
            vr, values = groups.setdefault(setter, ([], []))
            vr.append(var.valueReference)
            values.append(value)
        kinds = {setter: (ctype, conv) for setter, ctype, conv in setters.values()}
        out = []
        for setter, (vr, values) in groups.items():
            ctype, conv = kinds[setter]
            out.append((setter, (ctypes.c_uint * len(vr))(*vr),
                        (ctype * len(vr))(*[conv(v) for v in values])))
        return out

    # -- the FMI-version-specific part (PlantFMU2, PlantFMU3) ------------------------------
    def _slave_class(self) -> Any:
        """Return the fmpy class of the FMU (``FMU2Slave``, ``FMU3Slave``)."""
        raise NotImplementedError

    def _make_callbacks(self) -> Any:
        """Return the logger callback (kept alive by self) that fills the log and warnings."""
        raise NotImplementedError

    def _bind_step_functions(self) -> None:
        """Look up the loaded C functions of the per-step path."""
        raise NotImplementedError

    def _call_instantiate(self) -> None:
        raise NotImplementedError

    def _call_free_instance(self) -> None:
        raise NotImplementedError

    def _call_reset(self) -> None:
        raise NotImplementedError

    def _call_initialize(self, t0: float) -> None:
        """Set the start values, enter Initialization Mode at t0, set the inputs, leave it."""
        raise NotImplementedError

    def read(self) -> np.ndarray:
        """Read the outputs into :attr:`outputs` (n_outputs,) and return it (a shared view)."""
        raise NotImplementedError

    def exchange_and_step(self, t: float, h: float) -> np.ndarray:
        """Write :attr:`inputs`, step from ``t`` by ``h`` [s], read :attr:`outputs`.

        This is the per-step path: three calls of the FMU's own set, doStep and get
        functions (the ctypes functions fmpy loaded, called directly on the preallocated
        buffers, statuses checked here).
        """
        raise NotImplementedError

    #: the set, doStep and get functions of the step, as named in the FMI standard
    STEP_FUNCTIONS: ClassVar[tuple[str, str, str]] = ("", "", "")

    def compiled_step_args(self) -> tuple[Any, ...]:
        """Return the set, doStep and get functions and their arguments, for the compiled loop.

        :mod:`cosim.compiled_loop` calls the three functions through their C pointers on
        :attr:`inputs` and :attr:`outputs`; :meth:`step_error` turns a failed call into the
        error :meth:`exchange_and_step` raises.
        """
        raise NotImplementedError

    def step_error(self, t: float, function: str, status: int) -> FMUError:
        """Return the :class:`FMUError` of a step from ``t`` [s] whose ``function`` failed."""
        return self._to_fmu_error(f"step at t = {t:.6g} s", function, status)

    def _logger_entry(self, status: int, category: bytes | None, msg: bytes | None) -> None:
        label = _LABELS[status] if 0 <= status < len(_LABELS) else str(status)
        text = (msg or b"").decode("utf-8", "replace")
        self._state.log.append(f"[{label}] {(category or b'').decode('utf-8', 'replace')}: {text}")
        if status == 1:
            self.warnings.append(text)
            self.warning_count[0] += 1

    def _instantiate(self) -> None:
        fn = "fmi2Instantiate" if self.fmi_version == "2.0" else "fmi3InstantiateCoSimulation"
        with self._fmi_error(fn):
            try:
                self._call_instantiate()
            except Exception as exc:
                if type(exc).__name__ == "FMICallException":
                    raise
                raise FMUError(f"{fn} failed: {exc}{self._log_suffix()}") from exc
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
                    self._call_free_instance()  # also unloads the shared library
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
                with self._fmi_error("reset"):
                    if st.initialized and not st.broken:
                        fmu.terminate()
                    st.initialized = False
                    self._call_reset()
                st.broken = False
            except FMUError:
                with contextlib.suppress(Exception):
                    self._call_free_instance_keep_library()
                st.instantiated = False
                self._instantiate()
        st.log.clear()
        self.warnings.clear()
        self._start[:6] = eta0
        self._start[6:] = nu0
        self.inputs[:] = 0.0
        with self._fmi_error("initialization"):
            self._call_initialize(float(t0))
        st.initialized = True

    def _call_free_instance_keep_library(self) -> None:
        raise NotImplementedError


_LABELS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")


def _function_address(fn: Any) -> int:
    """Return the C address of a ctypes function fmpy loaded."""
    address = ctypes.cast(fn, ctypes.c_void_p).value
    assert address is not None  # fmpy loaded it
    return address


def _component_address(component: Any) -> int:
    """Return the FMU instance pointer (fmpy keeps it as a c_void_p or an int) as an int."""
    value = component.value if isinstance(component, ctypes.c_void_p) else component
    return int(value or 0)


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
