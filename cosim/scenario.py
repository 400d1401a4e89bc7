"""Scenarios: a scripted run as data (TOML file or frozen dataclasses), validated on load.

A scenario names the trajectory (kind, corners, geometry, speed, laps), the start state
(default: on the path at cruise), the ocean-current model, the controller and its options,
the duration (default: the trajectory's), the communication step h, an output path and a
seed. Every problem is reported as :class:`cosim.errors.ScenarioError` whose message starts
with the dotted key (``trajectory.radius: ...``).

An optional ``[plant]`` table chooses the plant FMU (``fmu``, relative to the scenario
file; default the bundled AUV6DOF.fmu), sets its parameters by FMI name
(``[plant.parameters]``: ``m = 7000.0``, ``"I_o[3,3]" = 14000.0``) and maps this
toolchain's signals to a foreign FMU's variable names (``[plant.variables]``:
``"tau.X" = "Fx"``). Every name is checked against the FMU's modelDescription.xml on load
(existence, causality, variability, type, min/max; a signal the FMU lacks must be mapped),
and the stability bound on h uses this vehicle's mass matrix (m, r_g, I_o, M_A as set).

TOML layout (every table but ``[trajectory]`` is optional)::

    name = "triangle_adaptive"
    h = 0.01                  # communication step [s]
    duration = 120.0          # [s]; default: the trajectory's duration
    seed = 0
    output = "run.mcap"       # optional; the CLI's --out wins

    [trajectory]
    kind = "triangle"         # triangle | rectangle | comb | 3d
    corners = "rounded"       # rounded | sharp
    radius = 50.0             # corner arc radius [m]
    speed = 2.0578            # along-path speed [m/s] (4 kn)
    laps = 2
    [trajectory.geometry]     # the kind's sizes [m]: the keys per kind are listed below
    side = 600.0

    [start]                   # default: on the path at cruise
    eta0 = [0, 0, 0, 0, 0, 0] # [m, m, m, rad, rad, rad]
    nu0 = [2.0578, 0, 0, 0, 0, 0]

    [current]
    model = "paper"           # paper | constant | none; the other keys: its coefficients
    speed_kn = 0.5            # paper: speed_kn + speed_amplitude_kn sin(speed_frequency t) [kn]
    speed_amplitude_kn = 0.1
    speed_frequency = 0.01    # [rad/s]
    direction_deg = 50.0      # towards, clockwise from north; + amplitude sin(freq t) [deg]
    direction_amplitude_deg = 10.0
    direction_frequency = 0.01

    [controller]
    kind = "adaptive"         # pd | adaptive
    [controller.options]      # passed through to the controller's constructor
    gamma_w = 1000.0

A pass-through value (geometry, current coefficients, controller options) is a number, a
string or a bool, a list of numbers or a matrix (equal-length lists of numbers).

What a run may cost is bounded before anything is allocated: its steps, its in-memory
recording, the FNN's rule storage, the path's lengths and waypoints (the bounds, their
values and why: :mod:`cosim.limits`); a scenario beyond one is refused in one line giving
the estimate and the limit. A scenario file is at most :data:`MAX_SCENARIO_BYTES`.

Geometry keys of each trajectory kind, with their defaults (generated from
:func:`cosim.trajectories.geometry_keys`; ``cosim/TRAJECTORIES.md`` explains the shapes):
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.channels import INPUT_NAMES, MEASURED_OUTPUTS, START_NAMES, bundled_outputs
from cosim.errors import ScenarioError
from cosim.model_description import INTEGER_TYPES, REAL_TYPES, fmu_variables
from cosim.trajectories import KNOT, PAPER_SPEED, TRAJECTORY_KINDS, geometry_keys

__all__ = [
    "KNOT",
    "ControllerSpec",
    "CurrentSpec",
    "PlantSpec",
    "Scenario",
    "StartSpec",
    "TrajectorySpec",
    "build_controller",
    "build_current",
    "build_trajectory",
    "load_scenario",
    "scenario_from_dict",
    "stability_limit",
    "vehicle_mass_matrix",
]


__doc__ = (__doc__ or "") + "".join(
    f"\n    {kind:9s} " + ", ".join(f"{k} = {v!r}" for k, v in geometry_keys(kind).items())
    for kind in TRAJECTORY_KINDS
) + "\n"

CONTROLLER_KINDS = ("pd", "adaptive")
CURRENT_MODELS = ("paper", "constant", "none")
_TRAJ_KEYS = ("kind", "corners", "radius", "speed", "laps", "geometry")
CORNERS = ("rounded", "sharp")


def _err(key: str, msg: str) -> ScenarioError:
    return ScenarioError(f"{key}: {msg}")


def _real(key: str, value: Any, *, lo: float | None = None, lo_open: bool = False,
          hi: float | None = None) -> float:
    """Validate a finite real (ints accepted, bools refused) within [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _err(key, f"expected a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise _err(key, f"must be finite, got {v}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise _err(key, f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
    if hi is not None and v > hi:
        raise _err(key, f"must be <= {hi:g}, got {v:g}")
    return v


def _int(key: str, value: Any, *, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _err(key, f"expected an integer, got {type(value).__name__} {value!r}")
    if value < lo:
        raise _err(key, f"must be >= {lo}, got {value}")
    return int(value)


def _str(key: str, value: Any, choices: tuple[str, ...] | None = None) -> str:
    if not isinstance(value, str):
        raise _err(key, f"expected a string, got {type(value).__name__} {value!r}")
    if choices is not None and value not in choices:
        raise _err(key, f"must be one of {', '.join(choices)}; got {value!r}")
    return value


def _vec6(key: str, value: Any) -> tuple[float, ...]:
    if not isinstance(value, list | tuple | np.ndarray) or len(value) != 6:
        raise _err(key, f"expected a list of 6 numbers, got {value!r}")
    return tuple(_real(f"{key}[{i}]", v) for i, v in enumerate(value))


def _check_keys(key: str, table: Any, allowed: tuple[str, ...]) -> Mapping[str, Any]:
    if not isinstance(table, Mapping):
        raise _err(key, f"expected a table, got {type(table).__name__} {table!r}")
    for k in table:
        if k not in allowed:
            where = f"{key}.{k}" if key else str(k)
            raise ScenarioError(f"{where}: unknown key (allowed: {', '.join(allowed)})")
    return table


#: Deepest list nesting of a pass-through option: a list of numbers (1) or a matrix (2, K_d).
MAX_OPTION_DEPTH = 2
#: Largest scenario file [B]; a real one is about 1 kB.
MAX_SCENARIO_BYTES = 1 << 20
_OPTION_KINDS = "a number, string or bool, a list of numbers, or a matrix (equal-length lists)"


def _option_value(key: str, value: Any, depth: int = 0) -> Any:
    """Validate a pass-through option (:data:`_OPTION_KINDS`); lists come back as lists.

    The structure is checked here, before a controller or numpy sees the value: at most
    :data:`MAX_OPTION_DEPTH` levels of lists, numbers only inside lists, and the rows of a
    matrix of equal length.
    """
    if isinstance(value, bool | str):
        if depth:
            raise _err(key, f"expected a number inside a list, got {type(value).__name__} "
                            f"{value!r}")
        return value
    if isinstance(value, int | float):
        return _real(key, value)
    if isinstance(value, list | tuple):
        if depth >= MAX_OPTION_DEPTH:
            raise _err(key, f"lists nested deeper than {MAX_OPTION_DEPTH} levels; an option is "
                            f"{_OPTION_KINDS}")
        items = [_option_value(f"{key}[{i}]", v, depth + 1) for i, v in enumerate(value)]
        rows = [isinstance(v, list) for v in items]
        if any(rows) and not all(rows):
            raise _err(key, f"mixes numbers and lists; an option is {_OPTION_KINDS}")
        if all(rows) and len({len(v) for v in items}) > 1:
            raise _err(key, "a matrix needs rows of equal length, got lengths "
                            f"{[len(v) for v in items]}")
        return items
    raise _err(key, f"unsupported value type {type(value).__name__}; an option is "
                    f"{_OPTION_KINDS}")


@dataclass(frozen=True)
class TrajectorySpec:
    """The reference path (see :func:`cosim.trajectories.make_trajectory`).

    Attributes
    ----------
    kind : str
        "triangle", "rectangle", "comb" or "3d".
    corners : str
        "rounded" (arcs of ``radius``, continuous eta_d_dot) or "sharp".
    radius : float
        Corner arc radius [m].
    speed : float
        Constant speed along the path [m/s].
    laps : int or None
        Laps of a closed path; None: the trajectory's default (2 for closed paths, 1 for
        the open comb).
    geometry : dict
        Kind-specific sizes [m] passed through (validated by the trajectory itself).
    """

    kind: str
    corners: str = "rounded"
    radius: float = 50.0
    speed: float = PAPER_SPEED
    laps: int | None = None
    geometry: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _str("trajectory.kind", self.kind, tuple(TRAJECTORY_KINDS))
        _str("trajectory.corners", self.corners, CORNERS)
        _real("trajectory.radius", self.radius, lo=0.0, lo_open=True)
        _real("trajectory.speed", self.speed, lo=0.0, lo_open=True, hi=20.0)
        if self.laps is not None:
            _int("trajectory.laps", self.laps, lo=1)
        if not isinstance(self.geometry, Mapping):
            raise _err("trajectory.geometry", "expected a table")
        for k, v in self.geometry.items():
            _option_value(f"trajectory.geometry.{k}", v)
        build_trajectory(self)


@dataclass(frozen=True)
class CurrentSpec:
    """The ocean current (horizontal, uniform; direction = where the water flows towards).

    Attributes
    ----------
    model : str
        "paper" (speed_kn + speed_amplitude_kn·sin(speed_frequency·t) [kn] towards
        direction_deg + direction_amplitude_deg·sin(direction_frequency·t) [deg]),
        "constant" (speed_kn towards direction_deg) or "none" (still water).
    params : dict
        The model's coefficients (see :mod:`cosim.current`); defaults: the paper's.
    """

    model: str = "paper"
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _str("current.model", self.model, CURRENT_MODELS)
        if not isinstance(self.params, Mapping):
            raise _err("current", "expected a table of coefficients")
        for k, v in self.params.items():
            _option_value(f"current.{k}", v)
        build_current(self)


@dataclass(frozen=True)
class ControllerSpec:
    """The controller: ``kind`` "pd" or "adaptive" and keyword ``options`` passed through."""

    kind: str = "adaptive"
    options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _str("controller.kind", self.kind, CONTROLLER_KINDS)
        if not isinstance(self.options, Mapping):
            raise _err("controller.options", "expected a table")
        for k, v in self.options.items():
            _option_value(f"controller.options.{k}", v)
        build_controller(self)


@dataclass(frozen=True)
class StartSpec:
    """Initial state; None means "on the path at cruise" (the trajectory's start state)."""

    eta0: tuple[float, ...] | None = None
    nu0: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.eta0 is not None:
            eta0 = _vec6("start.eta0", self.eta0)
            if abs(eta0[4]) >= math.pi / 2:
                raise _err("start.eta0[4]", f"|theta| must be < pi/2 rad, got {eta0[4]:g}")
        if self.nu0 is not None:
            _vec6("start.nu0", self.nu0)


# -- the plant: FMU, parameters, variable names (checked against modelDescription.xml) ------


def _did_you_mean(name: str, names: Any) -> str:
    import difflib

    close = difflib.get_close_matches(name, list(names), n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _check_parameter(key: str, name: str, value: Any, var: Any, file: str) -> Any:
    if var.causality != "parameter" or var.variability not in ("fixed", "tunable"):
        raise _err(key, f"{name!r} in {file} is a {var.variability} {var.causality}, "
                        "not a fixed or tunable parameter")
    if var.type == "Boolean":
        if not isinstance(value, bool):
            raise _err(key, f"expected true or false (a Boolean parameter), got {value!r}")
        return value
    if var.type in INTEGER_TYPES:
        v: float = _int(key, value, lo=-(2**31))
    elif var.type in REAL_TYPES:
        v = _real(key, value)
    else:
        raise _err(key, f"{name!r} in {file} is a {var.type} parameter; only Real, Integer "
                        "and Boolean parameters can be set")
    lo = float(var.min) if getattr(var, "min", None) is not None else None
    hi = float(var.max) if getattr(var, "max", None) is not None else None
    if lo is not None and v < lo:
        raise _err(key, f"must be >= {lo:g} (min of {name!r} in {file}), got {v:g}")
    if hi is not None and v > hi:
        raise _err(key, f"must be <= {hi:g} (max of {name!r} in {file}), got {v:g}")
    return value


def _signal_causality(signal: str) -> str | None:
    if signal in INPUT_NAMES:
        return "input"
    if signal in bundled_outputs():
        return "output"
    return "parameter" if signal in START_NAMES else None


@dataclass(frozen=True)
class PlantSpec:
    """The plant FMU and its settings (the ``[plant]`` table).

    Attributes
    ----------
    fmu : str or None
        Path of the ``.fmu`` (absolute once loaded from a file); None: :func:`cosim.fmu_path`.
    parameters : dict
        FMI parameter name -> value, set before every initialization.
    variables : dict
        This toolchain's signal (``tau.X``, ``eta.x``, ``eta0.x``, ...) -> the FMU's variable
        name, for a plant FMU whose names differ; unmapped signals keep their names.
    """

    fmu: str | None = None
    parameters: dict[str, Any] = field(default_factory=dict)
    variables: dict[str, str] = field(default_factory=dict)

    @property
    def path(self) -> Path:
        """The FMU file."""
        from cosim import fmu_path

        return Path(self.fmu) if self.fmu is not None else fmu_path()

    @property
    def is_default(self) -> bool:
        """Whether this is the bundled FMU with its start values and names."""
        return self.fmu is None and not self.parameters and not self.variables

    def __post_init__(self) -> None:
        from cosim.errors import FMUError

        if self.fmu is not None:
            _str("plant.fmu", self.fmu)
            if not Path(self.fmu).is_file():
                raise _err("plant.fmu", f"file {self.fmu!r} not found")
        for key in ("parameters", "variables"):
            if not isinstance(getattr(self, key), Mapping):
                raise _err(f"plant.{key}", "expected a table")
        try:
            path = self.path
        except FMUError as exc:
            raise _err("plant.fmu", str(exc)) from None
        variables = fmu_variables(path)
        file = path.name
        for name, value in self.parameters.items():
            key = f"plant.parameters.{name}"
            var = variables.get(name)
            if var is None:
                params = [n for n, v in variables.items() if v.causality == "parameter"]
                raise _err(key, f"no parameter {name!r} in {file}{_did_you_mean(name, params)}")
            _check_parameter(key, name, value, var, file)
        # the signals a plant must have (its other outputs are recorded as they are named)
        signals = MEASURED_OUTPUTS + INPUT_NAMES + START_NAMES
        known = bundled_outputs() + INPUT_NAMES + START_NAMES
        for signal, target in self.variables.items():
            key = f"plant.variables.{signal}"
            if _signal_causality(signal) is None:
                raise _err(key, f"not a signal of this toolchain{_did_you_mean(signal, known)}"
                                " (fmu_src/VARIABLES.md lists them)")
            _str(key, target)
        for signal in signals + tuple(n for n in self.variables if n not in signals):
            name = self.variables.get(signal, signal)
            key = f"plant.variables.{signal}"
            var = variables.get(name)
            want = _signal_causality(signal)
            if var is None:
                if signal in self.variables:
                    raise _err(key, f"no variable {name!r} in {file}"
                                    f"{_did_you_mean(name, variables)}")
                raise _err(key, f"{file} has no variable {signal!r}: map it to the FMU's name "
                                "in [plant.variables]")
            if var.causality != want or var.type not in REAL_TYPES:
                raise _err(key, f"{name!r} in {file} is a {var.type} {var.causality}; "
                                f"{signal} needs a Real {want}")


@dataclass(frozen=True)
class Scenario:
    """A scripted run; validated on construction (see the module docstring for the TOML).

    Attributes
    ----------
    name : str
    trajectory : TrajectorySpec
    current : CurrentSpec
    controller : ControllerSpec
    start : StartSpec
    duration : float or None
        Simulated time [s]; None: the trajectory's duration.
    h : float
        Communication step [s]; must satisfy the discrete-time bound of :func:`stability_limit`.
    output : str or None
        Recording path (MCAP), relative to the working directory.
    seed : int
        Recorded with the run (the loop itself is deterministic).
    """

    name: str
    trajectory: TrajectorySpec
    current: CurrentSpec = field(default_factory=CurrentSpec)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    start: StartSpec = field(default_factory=StartSpec)
    plant: PlantSpec = field(default_factory=PlantSpec)
    duration: float | None = None
    h: float = 0.01
    output: str | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        name = _str("name", self.name)
        if not name.strip():
            raise _err("name", "must not be empty")
        for key, typ in (
            ("trajectory", TrajectorySpec),
            ("current", CurrentSpec),
            ("controller", ControllerSpec),
            ("start", StartSpec),
            ("plant", PlantSpec),
        ):
            if not isinstance(getattr(self, key), typ):
                raise _err(key, f"expected a {typ.__name__}")
        if self.duration is not None:
            _real("duration", self.duration, lo=0.0, lo_open=True, hi=1e6)
        h = _real("h", self.h, lo=0.0, lo_open=True, hi=1.0)
        if self.output is not None:
            _str("output", self.output)
        _int("seed", self.seed, lo=0)
        limit, lam_max = stability_limit(self.controller, self.plant)
        if h >= limit:
            vehicle = "the default vehicle" if not self.plant.parameters else "this vehicle"
            raise _err(
                "h",
                f"{h:g} s is at or above the discrete-time stability bound {limit:.4g} s of "
                f"this controller on {vehicle}: h·λ_max(M⁻¹(K_d + (ρ/δ)I)) must be "
                f"< 2 with λ_max = {lam_max:.4g} 1/s (docs/design/controller.md §5); "
                "use a smaller h",
            )
        from cosim.limits import check_run_size

        if self.duration is not None:
            check_run_size("duration", float(self.duration), h)
        else:  # the trajectory's own duration (inf for an absurdly slow path)
            check_run_size("h", build_trajectory(self.trajectory).duration, h)

    def replace(self, **changes: Any) -> Scenario:
        """Return a copy with fields replaced (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Return the scenario as plain data (the TOML layout, None entries dropped)."""

        def clean(d: Any) -> Any:
            if isinstance(d, dict):
                return {k: clean(v) for k, v in d.items() if v is not None}
            if isinstance(d, tuple | list):
                return [clean(v) for v in d]
            return d

        d = clean(dataclasses.asdict(self))
        d["current"] = {"model": self.current.model, **clean(dict(self.current.params))}
        if self.plant.is_default:
            del d["plant"]
        return d


# -- building the run's objects ---------------------------------------------------------


def build_trajectory(spec: TrajectorySpec) -> Any:
    """Return the trajectory object of ``spec`` (errors name ``trajectory.<param>``)."""
    from cosim.trajectories import make_trajectory

    try:
        return make_trajectory(
            spec.kind,
            corners=spec.corners,
            radius=spec.radius,
            speed=spec.speed,
            laps=spec.laps,
            **dict(spec.geometry),
        )
    except ScenarioError as exc:
        msg = str(exc)
        head = msg.split(":", 1)[0].strip()
        if head in _TRAJ_KEYS:
            msg = f"trajectory.{msg}"
        elif head.isidentifier():
            msg = f"trajectory.geometry.{msg}"
        else:
            msg = f"trajectory: {msg}"
        raise ScenarioError(msg) from None
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"trajectory.geometry: {exc}") from None


def build_current(spec: CurrentSpec) -> Any:
    """Return the current model of ``spec`` (``evaluate(t) -> (speed [m/s], direction [rad])``)."""
    from cosim.current import make_current

    try:
        return make_current(spec.model, **dict(spec.params))
    except ScenarioError as exc:
        raise ScenarioError(f"current.{exc}") from None


def build_controller(spec: ControllerSpec) -> Any:
    """Return a fresh controller of ``spec`` (bad options name ``controller.options.<name>``)."""
    import controllers

    cls = controllers.PDController if spec.kind == "pd" else controllers.AdaptiveFNNController
    try:
        opts: dict[str, Any] = {k: (np.asarray(v, float) if isinstance(v, list) else v)
                                for k, v in spec.options.items()}
        return cls(**opts)
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        hit = re.search(r"option(?:\(s\))? \[?'(\w+)'", msg)
        key = f"controller.options.{hit.group(1)}" if hit else "controller.options"
        raise ScenarioError(f"{key}: {msg}") from None


# -- the discrete-time stability bound (controller.md §5) --------------------------------


def vehicle_mass_matrix(fmu: str | Path | None = None,
                        parameters: Mapping[str, Any] | None = None) -> np.ndarray:
    """Return M = M_RB + M_A (6, 6) [kg, kg·m, kg·m²] of a vehicle.

    The FMU's modelDescription.xml start values are the vehicle's coefficients, overridden
    by ``parameters`` (a scenario's ``[plant.parameters]``): m, r_g, I_o and M_A.
    """
    from cosim import fmu_path

    variables = fmu_variables(fmu if fmu is not None else fmu_path())
    p = {n: float(v.start) for n, v in variables.items()
         if v.start is not None and v.type in REAL_TYPES}
    p.update({k: float(v) for k, v in (parameters or {}).items() if k in p})
    needed = ["m", "r_g.x", "r_g.y", "r_g.z"] + [f"I_o[{i},{j}]" for i in range(1, 4)
                                                 for j in range(1, 4)]
    needed += [f"M_A[{i},{j}]" for i in range(1, 7) for j in range(1, 7)]
    lacking = [n for n in needed if n not in p]
    if lacking:
        raise ScenarioError(f"plant.fmu: the stability bound on h needs the Real parameters "
                            f"{', '.join(lacking[:3])}{', ...' if len(lacking) > 3 else ''}, "
                            "which the FMU lacks")
    m = p["m"]
    r_g = np.array([p["r_g.x"], p["r_g.y"], p["r_g.z"]])
    I_o = np.array([[p[f"I_o[{i},{j}]"] for j in range(1, 4)] for i in range(1, 4)])
    M_A = np.array([[p[f"M_A[{i},{j}]"] for j in range(1, 7)] for i in range(1, 7)])
    S = np.array([[0.0, -r_g[2], r_g[1]], [r_g[2], 0.0, -r_g[0]], [-r_g[1], r_g[0], 0.0]])
    M_RB = np.block([[m * np.eye(3), -m * S], [m * S, I_o]])
    return M_RB + M_A


def stability_limit(spec: ControllerSpec,
                    plant: PlantSpec | None = None) -> tuple[float, float]:
    """Return (h_max [s], λ_max [1/s]) of the bound h·λ_max(M⁻¹(K_d + (ρ/δ)I)) < 2.

    The controller holds tau over a step; on the default vehicle λ_max ≈ 79 1/s (roll,
    (3e5 + ρ/δ) / M_44) so h < 25 ms for the adaptive controller (controller.md §5). The PD
    controller has no boundary-layer gain ρ/δ. M comes from the FMU
    (:func:`vehicle_mass_matrix`, with ``plant``'s parameters), the gains from the controller
    built from ``spec``.
    """
    plant = plant if plant is not None else PlantSpec()
    M = vehicle_mass_matrix(plant.path, plant.parameters)
    h_max = float(build_controller(spec).max_step(M))
    return h_max, (2.0 / h_max if h_max > 0.0 else math.inf)


# -- loading -----------------------------------------------------------------------------

_TOP_KEYS = ("name", "trajectory", "current", "controller", "start", "plant", "duration", "h",
             "output", "seed")
_PLANT_KEYS = ("fmu", "parameters", "variables")
_CTRL_KEYS = ("kind", "options")
_START_KEYS = ("eta0", "nu0")


def scenario_from_dict(data: Mapping[str, Any], *, default_name: str = "scenario",
                       base_dir: str | Path | None = None) -> Scenario:
    """Build and validate a :class:`Scenario` from plain data (the TOML layout).

    A relative ``plant.fmu`` is taken relative to ``base_dir`` (default: the working
    directory) and stored absolute.

    Raises
    ------
    ScenarioError
        Unknown keys, wrong types, non-finite or out-of-range values (message starts with
        the dotted key), a missing ``[trajectory]`` table, or an h above the stability bound.
    """
    top = _check_keys("", data, _TOP_KEYS)
    if "trajectory" not in top:
        raise ScenarioError("trajectory: missing table [trajectory] (with at least kind)")
    traj = dict(_check_keys("trajectory", top["trajectory"], _TRAJ_KEYS))
    if "kind" not in traj:
        raise ScenarioError("trajectory.kind: missing (one of triangle, rectangle, comb, 3d)")
    if "geometry" in traj:
        traj["geometry"] = dict(_check_keys("trajectory.geometry", traj["geometry"],
                                            tuple(traj["geometry"]) if isinstance(
                                                traj["geometry"], Mapping) else ()))
    cur_table = top.get("current", {})
    if not isinstance(cur_table, Mapping):
        raise _err("current", f"expected a table, got {cur_table!r}")
    cur = {"model": cur_table.get("model", "paper"),
           "params": {k: v for k, v in cur_table.items() if k != "model"}}
    ctrl = dict(_check_keys("controller", top.get("controller", {}), _CTRL_KEYS))
    if "options" in ctrl:
        opts = ctrl["options"]
        if not isinstance(opts, Mapping):
            raise _err("controller.options", "expected a table")
        ctrl["options"] = dict(opts)
    start = dict(_check_keys("start", top.get("start", {}), _START_KEYS))
    for key in ("eta0", "nu0"):
        if key in start:
            start[key] = _vec6(f"start.{key}", start[key])
    plant = dict(_check_keys("plant", top.get("plant", {}), _PLANT_KEYS))
    if isinstance(plant.get("fmu"), str):
        plant["fmu"] = str((Path(base_dir or ".") / plant["fmu"]).resolve())
    for key in ("parameters", "variables"):
        if key in plant:
            plant[key] = dict(_check_keys(f"plant.{key}", plant[key], tuple(plant[key])
                                          if isinstance(plant[key], Mapping) else ()))
    try:
        return Scenario(
            name=top.get("name", default_name),
            trajectory=TrajectorySpec(**traj),
            current=CurrentSpec(**cur),
            controller=ControllerSpec(**ctrl),
            start=StartSpec(**start),
            plant=PlantSpec(**plant),
            duration=top.get("duration"),
            h=top.get("h", 0.01),
            output=top.get("output"),
            seed=top.get("seed", 0),
        )
    except TypeError as exc:  # a dataclass refused an argument: should not pass the key check
        raise ScenarioError(f"scenario: {exc}") from None


def load_scenario(path: str | Path, *, duration: float | None = None) -> Scenario:
    """Read and validate a scenario TOML file.

    The dataclasses build the trajectory, the current model and the controller once, so
    geometry, coefficients and controller options are checked at load time. ``duration``
    [s], if given, replaces the file's (the CLI's ``--duration``) before validation, so that
    the run-size check (:mod:`cosim.limits`) sees the run that will happen.

    Raises
    ------
    ScenarioError
        A missing or unreadable file, invalid TOML, or any invalid value (see
        :func:`scenario_from_dict`).
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_SCENARIO_BYTES:
            raise ScenarioError(f"scenario file {str(p)!r} is {size} bytes; the limit is "
                                f"{MAX_SCENARIO_BYTES} (MAX_SCENARIO_BYTES)")
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ScenarioError(f"scenario file {str(p)!r} not found") from None
    except OSError as exc:
        raise ScenarioError(f"scenario file {str(p)!r}: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"scenario file {str(p)!r} is not valid TOML: {exc}") from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise ScenarioError(f"scenario file {str(p)!r}: arrays or tables nested too deeply "
                            f"for the TOML parser (an option nests at most "
                            f"{MAX_OPTION_DEPTH} levels)") from None
    if duration is not None:
        data["duration"] = duration
    return scenario_from_dict(data, default_name=p.stem, base_dir=p.parent)



# -- writing -----------------------------------------------------------------------------


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple | np.ndarray):
        return "[" + ", ".join(_toml_value(x) for x in list(v)) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_value(k)


def _toml_table(prefix: str, table: Mapping[str, Any], lines: list[str]) -> None:
    subtables = []
    for k, v in table.items():
        if isinstance(v, Mapping):
            subtables.append((k, v))
        else:
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in subtables:
        if not v:
            continue
        name = f"{prefix}.{k}" if prefix else k
        lines.append("")
        lines.append(f"[{name}]")
        _toml_table(name, v, lines)


def scenario_to_toml(scenario: Scenario) -> str:
    """Return the scenario as TOML text that :func:`load_scenario` reads back unchanged."""
    lines: list[str] = []
    _toml_table("", scenario.to_dict(), lines)
    return "\n".join(lines) + "\n"
