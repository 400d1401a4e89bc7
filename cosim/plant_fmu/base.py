"""The FMI-version-neutral part of the plant importer: one FMU instance, buffers, errors.

:class:`PlantFMU` holds everything an FMI 2.0 and an FMI 3.0 plant share: the unzipped
folder and the loaded library behind a context manager, the value references looked up
once (every output the model description declares), the parameter setters, the FMI state
and log, and the one place where a failing call becomes :class:`cosim.errors.FMUError`.
The version variants (:mod:`cosim.plant_fmu.fmi2`, :mod:`cosim.plant_fmu.fmi3`) add the
FMI calls and register themselves for ``PlantFMU(path)``'s dispatch.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import errno
import hashlib
import shutil
import tempfile
import threading
from collections import deque
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from cosim.channels import INPUT_NAMES, MEASURED_OUTPUTS, START_NAMES, output_signals
from cosim.errors import BadFMUError, FMUError, FMUUnpackError
from cosim.fmu_archive import check_fmu_archive
from cosim.model_description import fmi_version_of

__all__ = ["PlantFMU", "fmi_version_of"]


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

    ``with PlantFMU(path) as plant:`` loads the FMU and instantiates it; leaving the block
    terminates (when initialized) and frees the instance, also when an exception is
    propagating. A process unpacks each FMU file version once and loads every instance from
    that folder, removed when the process exits (an FMU that may be instantiated only once
    per process gets a folder of its own, removed with the instance; see :func:`_unpacked`).
    :meth:`initialize` starts a new experiment from a given state; a second call resets the
    same instance with ``fmi2Reset``/``fmi3Reset`` (cheaper than a fresh instantiate),
    falling back to a new instance if the reset is refused.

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

    #: the variant of each FMI version (each registers itself: :meth:`__init_subclass__`)
    _VARIANTS: ClassVar[dict[str, type[PlantFMU]]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.fmi_version:
            PlantFMU._VARIANTS[cls.fmi_version] = cls

    def __new__(cls, path: str | Path | None = None, **kwargs: Any) -> PlantFMU:
        """Give the variant of the file's ``fmiVersion`` (``PlantFMU2``, ``PlantFMU3``)."""
        if cls is PlantFMU:  # dispatch on the file's fmiVersion
            variants = PlantFMU._VARIANTS
            cls = variants["2.0"]
            if path is not None and Path(path).is_file():
                version = _version_of(Path(path))
                if version not in variants:
                    raise BadFMUError(
                        f"{path} is an FMI {version or '?'} FMU; FMI "
                        f"{' and '.join(sorted(variants))} are supported"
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
        self._owns_dir = True  # False: the process's shared unpacked copy (_unpacked)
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
        try:
            unpacked = _unpacked(self.path, self.fmi_version)
        except FMUError:
            raise
        except Exception as exc:  # fmpy raises bare Exception for bad archives
            raise BadFMUError(f"cannot read {self.path}: {exc}") from exc
        self._unzip_dir = unpacked.directory
        self._owns_dir = not unpacked.shared
        self.model_description_xml = unpacked.xml
        self.model_description = unpacked.model_description
        self.sha256 = unpacked.sha256
        md = self.model_description
        if md.fmiVersion != self.fmi_version or md.coSimulation is None:
            raise BadFMUError(f"{self.path} is not an FMI {self.fmi_version} Co-Simulation FMU")
        self.guid = md.guid  # FMI 3.0: the instantiationToken
        by_name = {v.name: v for v in md.modelVariables}
        vrs = {n: v.valueReference for n, v in by_name.items()}
        fmi_name = self.variables.get
        missing = [n for n in MEASURED_OUTPUTS + INPUT_NAMES + START_NAMES
                   if fmi_name(n, n) not in vrs]
        if missing:
            raise BadFMUError(f"{self.path} lacks the variables {', '.join(missing)} "
                              "(plant.md §3); map foreign names with `variables`")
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
        except Exception as exc:  # no binary for this platform, a library that fails to load
            raise BadFMUError(f"cannot load {self.path}: {' '.join(str(exc).split())}") from exc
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
            if self._owns_dir:  # a shared folder stays for the process's next instance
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


# -- the unpacked FMU, once per process ---------------------------------------------------
#
# Opening a plant used to unzip the archive, parse modelDescription.xml and hash the file for
# every instance: 40 ms of the 77 ms a study's run spent outside its steps (cProfile in a
# worker; the rest was loading the library, 13 ms, and deleting the folder, 18 ms). A study
# opens the same FMU file for every run, so a process unpacks each file version once and
# every instance loads the library from that folder (one FMU library serving several
# instances is what FMI's canBeInstantiatedOnlyOncePerProcess="false", the default, allows;
# an FMU that sets it gets a folder of its own per instance, as before). The folders are
# removed when the process exits.


@dataclass(frozen=True)
class _Unpacked:
    """One FMU file version extracted for loading: folder, XML, parsed description, digest."""

    directory: str
    xml: bytes
    model_description: Any
    sha256: str
    #: the folder serves every instance of the process (else it belongs to one instance)
    shared: bool


_UNPACKED: dict[tuple[str, int, int, str], _Unpacked] = {}
_VERSIONS: dict[tuple[str, int, int], str] = {}
_cache_lock = threading.Lock()


def _file_key(path: Path) -> tuple[str, int, int]:
    st = path.stat()
    return str(path.resolve()), st.st_mtime_ns, st.st_size


def _version_of(path: Path) -> str:
    """:func:`fmi_version_of` once per file version."""
    key = _file_key(path)
    version = _VERSIONS.get(key)
    if version is None:
        version = _VERSIONS[key] = fmi_version_of(path)
    return version


def _unpacked(path: Path, fmi_version: str) -> _Unpacked:
    """Return the unpacked FMU of ``path`` (this process's shared copy when it may be shared)."""
    key = (*_file_key(path), fmi_version)
    with _cache_lock:
        hit = _UNPACKED.get(key)
        if hit is not None and Path(hit.directory).is_dir():
            return hit
        fresh = _unpack(path, fmi_version)
        cs = fresh.model_description.coSimulation
        if cs is not None and not cs.canBeInstantiatedOnlyOncePerProcess:
            if not _UNPACKED:
                atexit.register(_remove_unpacked)
            fresh = _Unpacked(fresh.directory, fresh.xml, fresh.model_description,
                              fresh.sha256, shared=True)
            _UNPACKED[key] = fresh
        return fresh


def _remove_unpacked() -> None:
    for u in _UNPACKED.values():
        shutil.rmtree(u.directory, ignore_errors=True)
    _UNPACKED.clear()


#: errno values of a write that failed for want of room (full disk, quota, file size limit)
_NO_ROOM = frozenset(getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EFBIG", "EROFS")
                     if hasattr(errno, n))


def _unpack(path: Path, fmi_version: str) -> _Unpacked:
    import fmpy
    from fmpy import extract, read_model_description

    # Extract what loading needs: modelDescription.xml, this platform's binaries/ folder
    # and whatever an FMU may read at run time (resources/, ...); not sources/,
    # documentation/ or the other platforms' binaries. For the bundled FMU that is 2 of
    # 267 files: 4 ms instead of 37 ms, and 8 ms less to delete (its sources/ holds 240
    # Eigen headers). Without a binary for this platform the whole archive is extracted,
    # as before (whatever builds or reports from sources/ finds them).
    platform = fmpy.platform if fmi_version == "2.0" else fmpy.platform_tuple
    own = f"binaries/{platform}/"
    not_loaded = ("sources/", "documentation/", "binaries/")
    found: list[str] = []

    def needed(name: str) -> bool:
        if name.startswith(own):
            found.append(name)
            return True
        return not name.startswith(not_loaded)

    check_fmu_archive(path)  # the bounds, before anything is unpacked
    directory = tempfile.mkdtemp(prefix="auv6dof_")
    try:
        extract(str(path), directory, include=needed)
        xml = Path(directory) / "modelDescription.xml"
        if not xml.is_file():
            raise BadFMUError(f"cannot read {path}: the archive has no modelDescription.xml")
        xml_bytes = xml.read_bytes()
        md = read_model_description(directory)
        if not found:
            extract(str(path), directory)
        with path.open("rb") as f:
            digest = hashlib.file_digest(f, "sha256").hexdigest()
    except OSError as exc:
        shutil.rmtree(directory, ignore_errors=True)
        if exc.errno in _NO_ROOM:  # the machine's trouble, not the FMU's: a run failure (exit 1)
            raise FMUUnpackError(f"cannot unpack {path} into {Path(directory).parent}: "
                           f"{exc.strerror or exc}") from None
        raise
    except BaseException:
        shutil.rmtree(directory, ignore_errors=True)
        raise
    return _Unpacked(directory, xml_bytes, md, digest, shared=False)
