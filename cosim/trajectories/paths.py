"""The path kinds: one validated configuration class each, their waypoints, and the registry.

A configuration holds a path's geometry (sizes [m], corner handling, speed along the path
[m/s], laps) and checks it on construction: every length is at most :data:`MAX_EXTENT_M`
and a path has at most :data:`MAX_WAYPOINTS` waypoints over all its laps, so an absurd
geometry is refused in microseconds. A new path kind is one more class here, listed in
:data:`PATH_CONFIGS` (``cosim/TRAJECTORIES.md`` documents each).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.current import KNOT
from cosim.errors import ScenarioError

__all__ = [
    "CORNER_KINDS",
    "CORNER_RADIUS",
    "MAX_EXTENT_M",
    "MAX_WAYPOINTS",
    "PAPER_SPEED",
    "PATH_CONFIGS",
    "TRAJECTORY_KINDS",
    "CombConfig",
    "Path3DConfig",
    "PathConfig",
    "RectangleConfig",
    "TriangleConfig",
    "config_class",
    "geometry_keys",
]

#: The paper's vehicle speed along the path, 4 kn [m/s].
PAPER_SPEED = 4.0 * KNOT

#: Corner handling, the default first.
CORNER_KINDS = ("rounded", "sharp")
#: Default radius of the corner arcs [m] (the paper runs' 50 m arcs, controller.md §6).
CORNER_RADIUS = 50.0

#: Largest length of a path's geometry [m] (10 000 km: a quarter of the Earth's meridian; a
#: flat NED frame means nothing beyond that, and the reference times stay far from overflow).
MAX_EXTENT_M = 1e7
#: Most waypoints of a path over all its laps (a comb of 10 000 legs, a triangle of 6 666
#: laps); building one costs ~35 µs per waypoint, so the limit keeps a build under a second.
MAX_WAYPOINTS = 20_000


# --------------------------------------------------------------------------- validation
def _check_positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ScenarioError(f"{name}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise ScenarioError(f"{name}: must be a finite number > 0, got {value!r}")
    if v > MAX_EXTENT_M:
        raise ScenarioError(f"{name}: must be <= {MAX_EXTENT_M:g} (MAX_EXTENT_M), got {v:g}")
    return v


def _check_nonnegative(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ScenarioError(f"{name}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0.0:
        raise ScenarioError(f"{name}: must be a finite number >= 0, got {value!r}")
    if v > MAX_EXTENT_M:
        raise ScenarioError(f"{name}: must be <= {MAX_EXTENT_M:g} (MAX_EXTENT_M), got {v:g}")
    return v


def _check_count(name: str, value: Any, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ScenarioError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    if int(value) < minimum:
        raise ScenarioError(f"{name}: must be an integer >= {minimum}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class _Common:
    """Fields shared by every path configuration (validated in ``__post_init__``)."""

    corners: str = CORNER_KINDS[0]
    radius: float = CORNER_RADIUS
    speed: float = PAPER_SPEED
    depth: float = 10.0

    def _validate_common(self) -> None:
        if not isinstance(self.corners, str) or self.corners not in CORNER_KINDS:
            raise ScenarioError(
                f"corners: expected one of {', '.join(CORNER_KINDS)}, got {self.corners!r}"
            )
        object.__setattr__(self, "radius", _check_positive("radius", self.radius))
        object.__setattr__(self, "speed", _check_positive("speed", self.speed))
        object.__setattr__(self, "depth", _check_nonnegative("depth", self.depth))

    def _check_waypoints(self, key: str, per_lap: int, laps: int) -> None:
        """Refuse a path of more than :data:`MAX_WAYPOINTS` waypoints (blaming ``key``)."""
        total = per_lap * laps
        if total > MAX_WAYPOINTS:
            raise ScenarioError(
                f"{key}: {per_lap} waypoints x {laps} lap(s) = {total:.3g} waypoints; the limit "
                f"is {MAX_WAYPOINTS} (MAX_WAYPOINTS)"
            )


@dataclass(frozen=True)
class TriangleConfig(_Common):
    """Equilateral triangle, flown clockwise seen from above, first leg due north.

    Waypoints (x north, y east) [m]: (0, 0), (a, 0), (a/2, a·√3/2) at depth ``depth``.

    Attributes
    ----------
    side : float
        Side length a [m] (default 600).
    laps : int
        Number of laps (default 2).
    """

    side: float = 600.0
    laps: int = 2
    kind: str = field(default="triangle", init=False)

    def __post_init__(self) -> None:
        self._validate_common()
        object.__setattr__(self, "side", _check_positive("side", self.side))
        object.__setattr__(self, "laps", _check_count("laps", self.laps))
        self._check_waypoints("laps", 3, self.laps)

    closed = True

    def waypoints(self) -> np.ndarray:
        """Return the lap's waypoints, (3, 3) NED [m]."""
        a = self.side
        return np.array(
            [
                [0.0, 0.0, self.depth],
                [a, 0.0, self.depth],
                [0.5 * a, 0.5 * math.sqrt(3) * a, self.depth],
            ]
        )


@dataclass(frozen=True)
class RectangleConfig(_Common):
    """Rectangle flown clockwise seen from above, first (long) leg due north.

    Waypoints (x north, y east) [m]: (0, 0), (L, 0), (L, W), (0, W) at depth ``depth``.

    Attributes
    ----------
    length : float
        North-south side L [m] (default 800).
    width : float
        East-west side W [m] (default 400).
    laps : int
        Number of laps (default 2).
    """

    length: float = 800.0
    width: float = 400.0
    laps: int = 2
    kind: str = field(default="rectangle", init=False)

    def __post_init__(self) -> None:
        self._validate_common()
        object.__setattr__(self, "length", _check_positive("length", self.length))
        object.__setattr__(self, "width", _check_positive("width", self.width))
        object.__setattr__(self, "laps", _check_count("laps", self.laps))
        self._check_waypoints("laps", 4, self.laps)

    closed = True

    def waypoints(self) -> np.ndarray:
        """Return the lap's waypoints, (4, 3) NED [m]."""
        L, W, z = self.length, self.width, self.depth
        return np.array([[0.0, 0.0, z], [L, 0.0, z], [L, W, z], [0.0, W, z]])


@dataclass(frozen=True)
class CombConfig(_Common):
    """Comb (lawn-mower) pattern: ``legs`` parallel north-south legs stepping east.

    Leg i (i = 0 … legs−1) lies at y = i·spacing; even legs run north, odd legs south;
    consecutive legs are joined by an eastward connector of length ``spacing``. The
    comb is an open path and is run once (``laps`` must be 1).

    Attributes
    ----------
    legs : int
        Number of parallel legs (default 5).
    leg_length : float
        Length of each parallel leg [m] (default 500).
    spacing : float
        Distance between neighbouring legs [m] (default 100).
    laps : int
        Must be 1 (the comb is open).
    """

    legs: int = 5
    leg_length: float = 500.0
    spacing: float = 100.0
    laps: int = 1
    kind: str = field(default="comb", init=False)

    def __post_init__(self) -> None:
        self._validate_common()
        object.__setattr__(self, "legs", _check_count("legs", self.legs))
        object.__setattr__(self, "leg_length", _check_positive("leg_length", self.leg_length))
        object.__setattr__(self, "spacing", _check_positive("spacing", self.spacing))
        laps = _check_count("laps", self.laps)
        if laps != 1:
            raise ScenarioError(f"laps: the comb is an open path and runs once; got {laps}")
        object.__setattr__(self, "laps", laps)
        self._check_waypoints("legs", 2 * self.legs, 1)
        width = (self.legs - 1) * self.spacing
        if width > MAX_EXTENT_M:
            raise ScenarioError(
                f"spacing: (legs - 1) x spacing = {width:.3g} m wide; the limit is "
                f"{MAX_EXTENT_M:g} m (MAX_EXTENT_M)"
            )

    closed = False

    def waypoints(self) -> np.ndarray:
        """Return the waypoints, (2·legs, 3) NED [m]."""
        pts = []
        for i in range(self.legs):
            y = i * self.spacing
            a, b = (0.0, self.leg_length) if i % 2 == 0 else (self.leg_length, 0.0)
            pts.append([a, y, self.depth])
            pts.append([b, y, self.depth])
        return np.array(pts)


@dataclass(frozen=True)
class Path3DConfig(_Common):
    """The rectangle with depth changes: down on the first long leg, up on the third.

    Waypoints (x, y, z) [m]: (0, 0, d), (L, 0, d_max), (L, W, d_max), (0, W, d): the
    first (northward) leg descends from ``depth`` to ``depth_max``, the eastward leg
    is level at ``depth_max``, the southward leg climbs back to ``depth``, the westward
    leg is level at ``depth``.

    Attributes
    ----------
    length, width : float
        Rectangle sides [m] (defaults 800, 400).
    depth_max : float
        Depth of the deep side [m] (default 50); ``depth`` (default 10) is the shallow one.
    vertical_radius : float
        Radius of the vertical-plane arcs that start and end a depth change with rounded
        corners [m] (default 200; unused with sharp corners).
    laps : int
        Number of laps (default 2).
    """

    length: float = 800.0
    width: float = 400.0
    depth_max: float = 50.0
    vertical_radius: float = 200.0
    laps: int = 2
    kind: str = field(default="3d", init=False)

    def __post_init__(self) -> None:
        self._validate_common()
        object.__setattr__(self, "length", _check_positive("length", self.length))
        object.__setattr__(self, "width", _check_positive("width", self.width))
        object.__setattr__(self, "depth_max", _check_nonnegative("depth_max", self.depth_max))
        object.__setattr__(
            self, "vertical_radius", _check_positive("vertical_radius", self.vertical_radius)
        )
        object.__setattr__(self, "laps", _check_count("laps", self.laps))
        self._check_waypoints("laps", 4, self.laps)

    closed = True

    def waypoints(self) -> np.ndarray:
        """Return the lap's waypoints, (4, 3) NED [m]."""
        L, W, d, dm = self.length, self.width, self.depth, self.depth_max
        return np.array([[0.0, 0.0, d], [L, 0.0, dm], [L, W, dm], [0.0, W, d]])


PathConfig = TriangleConfig | RectangleConfig | CombConfig | Path3DConfig

#: Every path kind's configuration class; its ``kind`` names it in a scenario.
PATH_CONFIGS: tuple[type[PathConfig], ...] = (TriangleConfig, RectangleConfig, CombConfig,
                                              Path3DConfig)
#: The path kinds, in the order of :data:`PATH_CONFIGS`.
TRAJECTORY_KINDS: tuple[str, ...] = tuple(cls.kind for cls in PATH_CONFIGS)
_CONFIGS = dict(zip(TRAJECTORY_KINDS, PATH_CONFIGS, strict=True))


def config_class(kind: str) -> type[PathConfig]:
    """Return the configuration class of a path kind.

    Raises
    ------
    ScenarioError
        If ``kind`` is none of :data:`TRAJECTORY_KINDS` (the message names ``kind``).
    """
    if not isinstance(kind, str) or kind not in _CONFIGS:
        raise ScenarioError(f"kind: expected one of {', '.join(TRAJECTORY_KINDS)}, got {kind!r}")
    return _CONFIGS[kind]


def geometry_keys(kind: str) -> dict[str, Any]:
    """Return the shape parameters of a path kind and their defaults (``{"side": 600.0}``).

    These are the keys ``make_trajectory(kind, **geometry)`` (and a scenario's
    ``[trajectory.geometry]`` table) accept; the common ones (corners, radius, speed,
    depth, laps) are not included.
    """
    fields = _CONFIGS[kind].__dataclass_fields__
    return {
        name: f.default
        for name, f in fields.items()
        if f.init and name not in ("corners", "radius", "speed", "depth", "laps")
    }
