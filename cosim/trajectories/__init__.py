"""Reference trajectories at constant speed along the path, with analytic derivatives.

Every path is a lap of waypoints in NED (x north, y east, z down, metres) flown at a
constant speed ``U`` along the path (the paper's 4 kn = 2.0578 m/s). The reference pose
is ``eta_d = [x, y, z, 0, 0, psi_d]`` with roll and pitch references 0 and ``psi_d`` the
horizontal path tangent, continuous (unwrapped): it gains 2π per clockwise lap.
:meth:`Trajectory.evaluate` returns ``eta_d``, ``eta_d_dot`` and ``eta_d_ddot``
analytically.

Corners
-------
``corners="sharp"``
    Straight legs from waypoint to waypoint: ``eta_d_dot`` jumps at a waypoint,
    ``eta_d_ddot = 0`` everywhere, ``psi_d`` jumps to the new leg's heading (on the
    continuous branch: a turn of θ ∈ (−π, π) adds θ).
``corners="rounded"``
    Each corner is replaced by a horizontal circular arc of ``radius`` R tangent to both
    legs (tangent length R·tan(|θ|/2) on each leg): ``eta_d_dot`` is continuous,
    ``|eta_d_ddot| = U²/R`` on the arc and ``psi_d_dot = ±U/R``.

Depth changes (the 3-D path) happen on straight legs only. With sharp corners the leg is
one straight 3-D line (constant slope). With rounded corners the leg's straight part is
a vertical-plane profile level → arc → constant slope → arc → level, the two arcs of
``vertical_radius`` tangent to the level and sloped lines, so ``eta_d_dot`` stays
continuous (``|eta_d_ddot| = U²/R_v`` on those arcs). Horizontal corner arcs always lie
at constant depth. The speed ``U`` is along the 3-D path.

After the end (``t ≥ duration``) the reference holds the end pose: ``eta_d`` = the
final point and heading, ``eta_d_dot = eta_d_ddot = 0``.

Size limits: every length (sides, legs, spacing, radii, depths) is at most
:data:`MAX_EXTENT_M` and a path has at most :data:`MAX_WAYPOINTS` waypoints over all its
laps; both are checked by the configuration before a waypoint is built, so an absurd
geometry is refused in microseconds instead of exhausting time or memory.

Notation follows Fossen: ``eta = [x, y, z, phi, theta, psi]`` in {n}, ``nu`` body-fixed.
"""

from __future__ import annotations

from typing import Any

from cosim.current import KNOT
from cosim.errors import ScenarioError
from cosim.trajectories.paths import (
    CORNER_KINDS,
    CORNER_RADIUS,
    MAX_EXTENT_M,
    MAX_WAYPOINTS,
    PAPER_SPEED,
    PATH_CONFIGS,
    TRAJECTORY_KINDS,
    CombConfig,
    Path3DConfig,
    PathConfig,
    RectangleConfig,
    TriangleConfig,
    config_class,
    geometry_keys,
)
from cosim.trajectories.trajectory import Trajectory

__all__ = [
    "CORNER_KINDS",
    "CORNER_RADIUS",
    "KNOT",
    "MAX_EXTENT_M",
    "MAX_WAYPOINTS",
    "PAPER_SPEED",
    "PATH_CONFIGS",
    "TRAJECTORY_KINDS",
    "CombConfig",
    "Path3DConfig",
    "PathConfig",
    "RectangleConfig",
    "Trajectory",
    "TriangleConfig",
    "geometry_keys",
    "make_trajectory",
]


def make_trajectory(
    kind: str,
    *,
    corners: str = CORNER_KINDS[0],
    radius: float = CORNER_RADIUS,
    speed: float = PAPER_SPEED,
    laps: int | None = None,
    depth: float = 10.0,
    **geometry: Any,
) -> Trajectory:
    """Build a reference trajectory of one of :data:`TRAJECTORY_KINDS`.

    Parameters
    ----------
    kind : {"triangle", "rectangle", "comb", "3d"}
        Path shape.
    corners : {"rounded", "sharp"}
        Corner handling (see the module docstring).
    radius : float
        Corner arc radius R [m] for rounded corners.
    speed : float
        Speed U along the path [m/s] (default 4 kn).
    laps : int, optional
        Number of laps; default 2 for the closed paths, 1 for the (open) comb.
    depth : float
        Depth of the path [m] (the shallow depth of the 3-D path).
    **geometry
        Shape parameters of the kind's configuration class: ``side`` (triangle);
        ``length``, ``width`` (rectangle, 3d); ``legs``, ``leg_length``, ``spacing``
        (comb); ``depth_max``, ``vertical_radius`` (3d).

    Returns
    -------
    Trajectory

    Raises
    ------
    ScenarioError
        Unknown kind, corners or geometry key; non-positive sizes or speed; a radius
        too large for a leg. The message names the parameter.
    """
    cls = config_class(kind)
    allowed = set(geometry_keys(kind))
    for key in geometry:
        if key not in allowed:
            raise ScenarioError(
                f"{key}: unknown parameter for a {kind} path (allowed: "
                f"{', '.join(sorted(allowed))})"
            )
    kwargs = dict(geometry, corners=corners, radius=radius, speed=speed, depth=depth)
    if laps is not None:
        kwargs["laps"] = laps
    return Trajectory(cls(**kwargs))
