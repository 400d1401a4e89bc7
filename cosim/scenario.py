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
    coupling = "gauss-seidel" # gauss-seidel | jacobi: when the plant gets tau (below)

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

    [models]                  # which implementation runs each part (default: python)
    controller = "fmu"        # python | fmu: AUVController.fmu with [controller]'s options
    mission = "fmu"           # python | fmu: AUVMission.fmu with [trajectory] and [current]

``coupling``: "gauss-seidel" (default) steps the controller before the plant at each
communication point, so tau(t_k) acts over [t_k, t_k+1]; "jacobi" steps every part from the
values of t_k and exchanges afterwards, as OSP libcosim's fixed-step algorithm does, so the
plant gets tau(t_k-1) (0 over the first step). ``[models]``: "fmu" runs the controller
(mission) FMU of the plant's FMI version in place of the Python controller (reference and
current), with the scenario's own values as its parameters (:mod:`cosim.fmu_models`).

A pass-through value (geometry, current coefficients, controller options) is a number, a
string or a bool, a list of numbers or a matrix (equal-length lists of numbers).

What a run may cost is bounded before anything is allocated: its steps, its in-memory
recording, the FNN's rule storage, the path's lengths and waypoints (the bounds, their
values and why: :mod:`cosim.limits`); a scenario beyond one is refused in one line giving
the estimate and the limit. A scenario file is at most :data:`MAX_SCENARIO_BYTES`.

Checking a spec builds its object (the trajectory, the current model, a controller), and
that object is the run's: a trajectory and a current are immutable and shared by every run
of the spec; the controller goes to the first run, later runs get new ones. So a loaded
scenario that runs once builds each once. The ``[plant]`` table is :mod:`cosim.plant_spec`.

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
import tomli_w

from controllers import AdaptiveFNNController, PDController
from controllers.protocol import Controller
from cosim.channels import channels_for
from cosim.checks import (
    MAX_OPTION_DEPTH,
    error,
    integer,
    option_value,
    real,
    string,
    table,
    vec6,
)
from cosim.current import CurrentModel, make_current
from cosim.errors import ScenarioError
from cosim.limits import check_run_size
from cosim.plant_spec import PlantSpec, stability_limit
from cosim.trajectories import (
    CORNER_KINDS,
    CORNER_RADIUS,
    KNOT,
    PAPER_SPEED,
    TRAJECTORY_KINDS,
    Trajectory,
    geometry_keys,
    make_trajectory,
)

__all__ = [
    "CONTROLLER_CLASSES",
    "CONTROLLER_KINDS",
    "COUPLINGS",
    "KNOT",
    "MAX_SCENARIO_BYTES",
    "ControllerSpec",
    "CurrentSpec",
    "ModelsSpec",
    "PlantSpec",
    "Scenario",
    "StartSpec",
    "TrajectorySpec",
    "load_scenario",
    "scenario_from_dict",
    "scenario_to_toml",
    "toml_text",
]


__doc__ = (__doc__ or "") + "".join(
    f"\n    {kind:9s} " + ", ".join(f"{k} = {v!r}" for k, v in geometry_keys(kind).items())
    for kind in TRAJECTORY_KINDS
) + "\n"

CURRENT_MODELS = ("paper", "constant", "none")
#: How the master couples the controller and the plant (the top-level ``coupling`` key).
COUPLINGS = ("gauss-seidel", "jacobi")
#: What may run a part (``[models]`` ``controller`` / ``mission``).
MODEL_IMPLEMENTATIONS = ("python", "fmu")
_TRAJ_KEYS = ("kind", "corners", "radius", "speed", "laps", "geometry")
#: Largest scenario file [B]; a real one is about 1 kB.
MAX_SCENARIO_BYTES = 1 << 20


#: The controller class of each kind a scenario may name (its ``[controller] kind``).
CONTROLLER_CLASSES: dict[str, type[Controller]] = {
    "pd": PDController,
    "adaptive": AdaptiveFNNController,
}
CONTROLLER_KINDS = tuple(CONTROLLER_CLASSES)


@dataclass(frozen=True)
class TrajectorySpec:
    """The reference path (see :func:`cosim.trajectories.make_trajectory`).

    Attributes
    ----------
    kind : str
        One of :data:`cosim.trajectories.TRAJECTORY_KINDS`.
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
    corners: str = CORNER_KINDS[0]
    radius: float = CORNER_RADIUS
    speed: float = PAPER_SPEED
    laps: int | None = None
    geometry: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        string("trajectory.kind", self.kind, TRAJECTORY_KINDS)
        string("trajectory.corners", self.corners, CORNER_KINDS)
        real("trajectory.radius", self.radius, lo=0.0, lo_open=True)
        real("trajectory.speed", self.speed, lo=0.0, lo_open=True, hi=20.0)
        if self.laps is not None:
            integer("trajectory.laps", self.laps, lo=1)
        if not isinstance(self.geometry, Mapping):
            raise error("trajectory.geometry", "expected a table")
        for k, v in self.geometry.items():
            option_value(f"trajectory.geometry.{k}", v)
        object.__setattr__(self, "_trajectory", self._make())

    def _make(self) -> Trajectory:
        try:
            return make_trajectory(self.kind, corners=self.corners, radius=self.radius,
                                   speed=self.speed, laps=self.laps, **dict(self.geometry))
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

    def build(self) -> Trajectory:
        """Return the trajectory, built once when the spec was checked (errors name the key).

        A trajectory is immutable (but for a cached segment index, which it checks), so
        every run of the spec, in any thread, shares it.
        """
        return self._trajectory  # type: ignore[attr-defined]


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
        string("current.model", self.model, CURRENT_MODELS)
        if not isinstance(self.params, Mapping):
            raise error("current", "expected a table of coefficients")
        for k, v in self.params.items():
            option_value(f"current.{k}", v)
        try:
            current = make_current(self.model, **dict(self.params))
        except ScenarioError as exc:
            raise ScenarioError(f"current.{exc}") from None
        object.__setattr__(self, "_current", current)

    def build(self) -> CurrentModel:
        """Return the current model (``evaluate(t) -> (speed [m/s], direction [rad])``).

        Built once when the spec was checked; immutable, so shared by every run.
        """
        return self._current  # type: ignore[attr-defined]


@dataclass(frozen=True)
class ControllerSpec:
    """The controller: ``kind`` (:data:`CONTROLLER_KINDS`) and keyword ``options`` passed through.

    The options are checked by building the controller; a bad one names
    ``controller.options.<name>``.
    """

    kind: str = "adaptive"
    options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        string("controller.kind", self.kind, CONTROLLER_KINDS)
        if not isinstance(self.options, Mapping):
            raise error("controller.options", "expected a table")
        for k, v in self.options.items():
            option_value(f"controller.options.{k}", v)
        # the controller built to check the options is the first run's (see build)
        object.__setattr__(self, "_spare", [self._make()])

    def _make(self) -> Controller:
        cls = CONTROLLER_CLASSES[self.kind]
        try:
            opts: dict[str, Any] = {k: (np.asarray(v, float) if isinstance(v, list) else v)
                                    for k, v in self.options.items()}
            return cls(**opts)
        except (TypeError, ValueError) as exc:
            msg = str(exc)
            hit = re.search(r"option(?:\(s\))? \[?'(\w+)'", msg)
            key = f"controller.options.{hit.group(1)}" if hit else "controller.options"
            raise ScenarioError(f"{key}: {msg}") from None

    def build(self) -> Controller:
        """Return a controller of this spec, fresh for one run.

        The first call gives the one built when the spec was checked (so a scenario that
        runs once builds its controller once); every later call builds a new one.
        """
        try:
            return self.__dict__.get("_spare", []).pop()
        except IndexError:
            return self._make()

    def max_step(self, M: Any) -> float:
        """Return the controller's largest stable step h [s] for a plant inertia M (6, 6)."""
        spare = self.__dict__.get("_spare", [])[:1]
        return float((spare[0] if spare else self._make()).max_step(M))

    def __getstate__(self) -> dict[str, Any]:
        # a controller keeps views into its own buffers, which pickling would cut apart (a
        # study ships its scenarios to Dask workers): an unpickled spec builds anew
        return {k: v for k, v in self.__dict__.items() if k != "_spare"}


@dataclass(frozen=True)
class ModelsSpec:
    """Which implementation runs the controller and the mission (``[models]``).

    Attributes
    ----------
    controller : str
        "python" (the controller of ``[controller]``) or "fmu" (AUVController.fmu with the
        same kind and options as its parameters).
    mission : str
        "python" (the reference of ``[trajectory]`` and the current of ``[current]``) or
        "fmu" (AUVMission.fmu with them as its parameters).
    """

    controller: str = "python"
    mission: str = "python"

    def __post_init__(self) -> None:
        string("models.controller", self.controller, MODEL_IMPLEMENTATIONS)
        string("models.mission", self.mission, MODEL_IMPLEMENTATIONS)

    @property
    def is_default(self) -> bool:
        """Whether both parts run in Python (the table is then left out of the TOML)."""
        return self.controller == "python" and self.mission == "python"


@dataclass(frozen=True)
class StartSpec:
    """Initial state; None means "on the path at cruise" (the trajectory's start state)."""

    eta0: tuple[float, ...] | None = None
    nu0: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.eta0 is not None:
            eta0 = vec6("start.eta0", self.eta0)
            if abs(eta0[4]) >= math.pi / 2:
                raise error("start.eta0[4]", f"|theta| must be < pi/2 rad, got {eta0[4]:g}")
        if self.nu0 is not None:
            vec6("start.nu0", self.nu0)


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
    models : ModelsSpec
        Which parts run as FMUs (``[models]``).
    coupling : str
        One of :data:`COUPLINGS` (module docstring).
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
    models: ModelsSpec = field(default_factory=ModelsSpec)
    coupling: str = COUPLINGS[0]

    def __post_init__(self) -> None:
        name = string("name", self.name)
        if not name.strip():
            raise error("name", "must not be empty")
        for key, typ in (
            ("trajectory", TrajectorySpec),
            ("current", CurrentSpec),
            ("controller", ControllerSpec),
            ("start", StartSpec),
            ("plant", PlantSpec),
            ("models", ModelsSpec),
        ):
            if not isinstance(getattr(self, key), typ):
                raise error(key, f"expected a {typ.__name__}")
        if self.duration is not None:
            real("duration", self.duration, lo=0.0, lo_open=True, hi=1e6)
        h = real("h", self.h, lo=0.0, lo_open=True, hi=1.0)
        if self.output is not None:
            string("output", self.output)
        integer("seed", self.seed, lo=0)
        string("coupling", self.coupling, COUPLINGS)
        limit, lam_max = stability_limit(self.controller, self.plant)
        if h >= limit:
            vehicle = "the default vehicle" if not self.plant.parameters else "this vehicle"
            raise error(
                "h",
                f"{h:g} s is at or above the discrete-time stability bound {limit:.4g} s of "
                f"this controller on {vehicle}: h·λ_max(M⁻¹(K_d + (ρ/δ)I)) must be "
                f"< 2 with λ_max = {lam_max:.4g} 1/s (docs/design/controller.md §5); "
                "use a smaller h",
            )
        channels = channels_for(self.plant.outputs)
        if self.duration is not None:
            n = check_run_size("duration", float(self.duration), h, channels)
        else:  # the trajectory's own duration (inf for an absurdly slow path)
            n = check_run_size("h", self.trajectory.build().duration, h, channels)
        object.__setattr__(self, "_n_steps", n)

    @property
    def n_steps(self) -> int:
        """Steps of the run: duration / h, rounded (the trajectory's duration by default)."""
        return int(self._n_steps)  # type: ignore[attr-defined]

    @property
    def n_samples(self) -> int:
        """Samples a complete run records: :attr:`n_steps` + 1 (:mod:`cosim.observer`)."""
        return self.n_steps + 1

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
        # the defaults are left out, so a scenario's TOML (and its run_id) is as before
        if self.models.is_default:
            del d["models"]
        if self.coupling == COUPLINGS[0]:
            del d["coupling"]
        return d


# -- loading -----------------------------------------------------------------------------

_TOP_KEYS = ("name", "trajectory", "current", "controller", "start", "plant", "duration", "h",
             "output", "seed", "models", "coupling")
_MODELS_KEYS = ("controller", "mission")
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
    top = table("", data, _TOP_KEYS)
    if "trajectory" not in top:
        raise ScenarioError("trajectory: missing table [trajectory] (with at least kind)")
    traj = dict(table("trajectory", top["trajectory"], _TRAJ_KEYS))
    if "kind" not in traj:
        raise ScenarioError(f"trajectory.kind: missing (one of {', '.join(TRAJECTORY_KINDS)})")
    if "geometry" in traj:
        traj["geometry"] = dict(table("trajectory.geometry", traj["geometry"],
                                            tuple(traj["geometry"]) if isinstance(
                                                traj["geometry"], Mapping) else ()))
    cur_table = top.get("current", {})
    if not isinstance(cur_table, Mapping):
        raise error("current", f"expected a table, got {cur_table!r}")
    cur = {"model": cur_table.get("model", "paper"),
           "params": {k: v for k, v in cur_table.items() if k != "model"}}
    ctrl = dict(table("controller", top.get("controller", {}), _CTRL_KEYS))
    if "options" in ctrl:
        opts = ctrl["options"]
        if not isinstance(opts, Mapping):
            raise error("controller.options", "expected a table")
        ctrl["options"] = dict(opts)
    start = dict(table("start", top.get("start", {}), _START_KEYS))
    for key in ("eta0", "nu0"):
        if key in start:
            start[key] = vec6(f"start.{key}", start[key])
    plant = dict(table("plant", top.get("plant", {}), _PLANT_KEYS))
    if isinstance(plant.get("fmu"), str):
        plant["fmu"] = str((Path(base_dir or ".") / plant["fmu"]).resolve())
    for key in ("parameters", "variables"):
        if key in plant:
            plant[key] = dict(table(f"plant.{key}", plant[key], tuple(plant[key])
                                          if isinstance(plant[key], Mapping) else ()))
    models = dict(table("models", top.get("models", {}), _MODELS_KEYS))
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
            models=ModelsSpec(**models),
            coupling=top.get("coupling", COUPLINGS[0]),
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
    from cosim.files import read_bounded

    p = Path(path)
    try:
        raw = read_bounded(p, MAX_SCENARIO_BYTES)
    except FileNotFoundError:
        raise ScenarioError(f"scenario file {str(p)!r} not found") from None
    except ValueError as exc:  # not a regular file (/dev/zero, a FIFO), or too big
        raise ScenarioError(f"scenario file {str(p)!r} {exc}") from None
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


def toml_text(data: Mapping[str, Any]) -> str:
    """Return plain scenario data (:meth:`Scenario.to_dict`) as TOML text (tomli-w).

    Tables left empty are left out (``[plant.parameters]`` of a plant without any).
    """

    def without_empty(d: Mapping[str, Any]) -> dict[str, Any]:
        return {k: (without_empty(v) if isinstance(v, Mapping) else v) for k, v in d.items()
                if not (isinstance(v, Mapping) and not v)}

    return tomli_w.dumps(without_empty(data))


def scenario_to_toml(scenario: Scenario) -> str:
    """Return the scenario as TOML text that :func:`load_scenario` reads back unchanged."""
    return toml_text(scenario.to_dict())
