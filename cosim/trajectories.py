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

import math
from bisect import bisect_right
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.jit import kernel
from cosim.current import KNOT
from cosim.errors import ScenarioError

__all__ = [
    "CORNER_KINDS",
    "CORNER_RADIUS",
    "KNOT",
    "MAX_EXTENT_M",
    "MAX_WAYPOINTS",
    "PAPER_SPEED",
    "TRAJECTORY_KINDS",
    "CombConfig",
    "Path3DConfig",
    "RectangleConfig",
    "Trajectory",
    "TriangleConfig",
    "geometry_keys",
    "make_trajectory",
]

#: The paper's vehicle speed along the path, 4 kn [m/s].
PAPER_SPEED = 4.0 * KNOT

TRAJECTORY_KINDS = ("triangle", "rectangle", "comb", "3d")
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

_LINE, _HARC, _VARC = 0, 1, 2
_TOL = 1e-9  # [m] geometric tolerance for "fits exactly"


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

_CONFIGS: dict[str, type[PathConfig]] = {
    "triangle": TriangleConfig,
    "rectangle": RectangleConfig,
    "comb": CombConfig,
    "3d": Path3DConfig,
}


# --------------------------------------------------------------------------- geometry
def _wrap(a: float) -> float:
    """Wrap an angle to [−π, π)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _vertical_profile(H: float, dz: float, Rv: float) -> tuple[float, float]:
    """Flight-path angle and sloped-line length of a level→arc→line→arc→level profile.

    Solves 2·Rv·sin γ + l·cos γ = H and 2·Rv·(1 − cos γ) + l·sin γ = |dz| for γ ∈ (0, π/2)
    and l ≥ 0: H·sin γ + (2Rv − |dz|)·cos γ = 2Rv.

    Raises
    ------
    ScenarioError
        If the arcs do not fit (naming ``vertical_radius``).
    """
    D = abs(dz)
    A = math.hypot(H, 2.0 * Rv - D)
    if 2.0 * Rv > A * (1.0 + 1e-12):
        raise ScenarioError(
            f"vertical_radius: {Rv:g} m is too large for a depth change of {D:g} m over "
            f"{H:g} m of straight leg"
        )
    gamma = math.asin(min(1.0, 2.0 * Rv / A)) - math.atan2(2.0 * Rv - D, H)
    line = (H - 2.0 * Rv * math.sin(gamma)) / math.cos(gamma)
    if not (0.0 < gamma < 0.5 * math.pi) or line < -_TOL:
        raise ScenarioError(
            f"vertical_radius: {Rv:g} m is too large for a depth change of {D:g} m over "
            f"{H:g} m of straight leg"
        )
    return gamma, max(line, 0.0)


class _Builder:
    """Accumulates segments of one lap, tracking the unwrapped heading."""

    def __init__(self) -> None:
        self.segs: list[tuple] = []

    # Each segment tuple: (kind, length, params...) with params per kind:
    #   line: (x0, y0, z0, dx, dy, dz, psi)                       unit direction d
    #   harc: (cx, cy, z, R, k, psi0)                             k = ±1 (right = +1)
    #   varc: (x0, y0, z0, psi_h, gamma0, Rv, k)                  k = ±1 (down = +1)
    def line(self, p0: np.ndarray, p1: np.ndarray, psi: float) -> None:
        d = p1 - p0
        length = float(np.linalg.norm(d))
        if length <= _TOL:
            return
        d = d / length
        self.segs.append((_LINE, length, *map(float, p0), *map(float, d), psi))

    def harc(self, p0: np.ndarray, psi0: float, theta: float, R: float) -> None:
        k = 1.0 if theta > 0 else -1.0
        cx = float(p0[0]) - R * k * math.sin(psi0)
        cy = float(p0[1]) + R * k * math.cos(psi0)
        self.segs.append((_HARC, R * abs(theta), cx, cy, float(p0[2]), R, k, psi0))

    def varc(self, p0: np.ndarray, psi_h: float, gamma0: float, dgamma: float, Rv: float) -> None:
        k = 1.0 if dgamma > 0 else -1.0
        self.segs.append((_VARC, Rv * abs(dgamma), *map(float, p0), psi_h, gamma0, Rv, k))


def _segment_end(seg: tuple) -> tuple[np.ndarray, float]:
    """Return the end position (3,) [m] and heading [rad] of a segment tuple."""
    out = np.empty((3, 6))
    _eval_segment(seg, seg[1], 1.0, out)
    return out[0, :3].copy(), float(out[0, 5])


def _build_lap(cfg: PathConfig, W: np.ndarray) -> tuple[list[tuple], float]:
    """Build one lap's segments; return them and the lap's net heading change [rad]."""
    closed = cfg.closed
    n = len(W)
    n_legs = n if closed else n - 1
    legs = [(W[i], W[(i + 1) % n]) for i in range(n_legs)]
    psi_leg = []
    for i, (a, b) in enumerate(legs):
        dxy = b[:2] - a[:2]
        if math.hypot(*dxy) <= _TOL:
            raise ScenarioError(f"waypoints: leg {i} has no horizontal length")
        psi_leg.append(math.atan2(dxy[1], dxy[0]))
    # Turn angle at the start of leg i (corner i), θ_i ∈ [−π, π).
    theta = [0.0] * n_legs
    for i in range(n_legs):
        if i > 0 or closed:
            theta[i] = _wrap(psi_leg[i] - psi_leg[i - 1])
    # Unwrapped leg headings, starting from the first leg's heading.
    psi_u = [psi_leg[0]]
    for i in range(1, n_legs):
        psi_u.append(psi_u[-1] + theta[i])
    lap_turn = psi_u[-1] - psi_u[0] + (theta[0] if closed else 0.0)

    b = _Builder()
    if cfg.corners == "sharp":
        for i, (a, c) in enumerate(legs):
            b.line(a, c, psi_u[i])
        return b.segs, lap_turn

    R = cfg.radius
    vr = getattr(cfg, "vertical_radius", None)
    tan_len = []
    for i in range(n_legs):
        if abs(theta[i]) >= math.pi - 1e-9:
            raise ScenarioError(f"waypoints: corner {i} reverses the path; it cannot be rounded")
        tan_len.append(R * math.tan(0.5 * abs(theta[i])))
    for i, (a, c) in enumerate(legs):
        t_start = tan_len[i]
        t_end = tan_len[(i + 1) % n_legs] if (closed or i + 1 < n_legs) else 0.0
        L = float(np.hypot(*(c[:2] - a[:2])))
        if t_start + t_end > L + _TOL:
            raise ScenarioError(
                f"radius: {R:g} m is too large: the corner arcs need {t_start + t_end:g} m of "
                f"the {L:g} m leg {i}"
            )
        u = np.array([math.cos(psi_leg[i]), math.sin(psi_leg[i]), 0.0])
        p0 = np.array([a[0], a[1], a[2]]) + t_start * u
        p1 = np.array([c[0], c[1], c[2]]) - t_end * u
        H = max(L - t_start - t_end, 0.0)
        dz = float(c[2] - a[2])
        if abs(dz) <= _TOL:
            b.line(p0, np.array([p1[0], p1[1], a[2]]), psi_u[i])
        else:
            if H <= _TOL or vr is None:
                raise ScenarioError(
                    f"radius: no straight part left on leg {i} for its depth change"
                )
            gamma, line = _vertical_profile(H, dz, vr)
            sgn = 1.0 if dz > 0 else -1.0
            b.varc(p0, psi_u[i], 0.0, sgn * gamma, vr)
            q0, _ = _segment_end(b.segs[-1])
            q1 = q0 + line * np.array(
                [math.cos(gamma) * u[0], math.cos(gamma) * u[1], sgn * math.sin(gamma)]
            )
            b.line(q0, q1, psi_u[i])
            b.varc(q1, psi_u[i], sgn * gamma, -sgn * gamma, vr)
            q2, _ = _segment_end(b.segs[-1])
            if float(np.max(np.abs(q2 - np.array([p1[0], p1[1], c[2]])))) > 1e-6:
                raise ScenarioError(f"vertical_radius: depth profile of leg {i} does not close")
        j = (i + 1) % n_legs
        if (closed or i + 1 < n_legs) and abs(theta[j]) > 0.0:
            corner = np.array([p1[0], p1[1], c[2]])
            b.harc(corner, psi_u[i], theta[j], R)
    return b.segs, lap_turn


def _eval_segment(seg: tuple, sigma: float, U: float, out: np.ndarray) -> None:
    """Fill ``out`` (3, 6) for arc length ``sigma`` [m] into ``seg`` at speed ``U``."""
    kind = seg[0]
    if kind == _LINE:
        _, _, x0, y0, z0, dx, dy, dz, psi = seg
        out.fill(0.0)
        out[0, 0] = x0 + dx * sigma
        out[0, 1] = y0 + dy * sigma
        out[0, 2] = z0 + dz * sigma
        out[0, 5] = psi
        out[1, 0] = U * dx
        out[1, 1] = U * dy
        out[1, 2] = U * dz
    elif kind == _HARC:
        _, _, cx, cy, z, R, k, psi0 = seg
        psi = psi0 + k * sigma / R
        s, c = math.sin(psi), math.cos(psi)
        a = k * U * U / R
        out.fill(0.0)
        out[0, 0] = cx + R * k * s
        out[0, 1] = cy - R * k * c
        out[0, 2] = z
        out[0, 5] = psi
        out[1, 0] = U * c
        out[1, 1] = U * s
        out[1, 5] = k * U / R
        out[2, 0] = -a * s
        out[2, 1] = a * c
    else:
        _, _, x0, y0, z0, psi_h, g0, Rv, k = seg
        g = g0 + k * sigma / Rv
        sg, cg = math.sin(g), math.cos(g)
        ch, sh = math.cos(psi_h), math.sin(psi_h)
        along = k * Rv * (sg - math.sin(g0))
        a = k * U * U / Rv
        out.fill(0.0)
        out[0, 0] = x0 + along * ch
        out[0, 1] = y0 + along * sh
        out[0, 2] = z0 - k * Rv * (cg - math.cos(g0))
        out[0, 5] = psi_h
        out[1, 0] = U * cg * ch
        out[1, 1] = U * cg * sh
        out[1, 2] = U * sg
        out[2, 0] = -a * sg * ch
        out[2, 1] = -a * sg * sh
        out[2, 2] = a * cg


@kernel
def _evaluate_times(times, U, length, s0, kinds, params, end, out):
    """Kernel of :meth:`Trajectory.evaluate_block`: row j of ``out`` (m, 18) = evaluate(times[j]).

    The segment is found as :meth:`Trajectory.evaluate` finds it (the last start <= s) and
    evaluated with :func:`_eval_segment`'s expressions in the same order, so each value
    equals the scalar path's bit for bit (tests/integration).
    """
    n_seg = s0.shape[0]
    for j in range(times.shape[0]):
        s = times[j] * U
        o = out[j]
        for c in range(18):
            o[c] = 0.0
        if s >= length:
            o[0] = end[0]
            o[1] = end[1]
            o[2] = end[2]
            o[5] = end[3]
            continue
        lo, hi = 0, n_seg  # bisect_right(s0, s) - 1
        while lo < hi:
            mid = (lo + hi) // 2
            if s < s0[mid]:
                hi = mid
            else:
                lo = mid + 1
        i = lo - 1
        sigma = s - s0[i]
        p = params[i]
        kind = kinds[i]
        if kind == 0:  # _LINE: x0, y0, z0, dx, dy, dz, psi
            o[0] = p[0] + p[3] * sigma
            o[1] = p[1] + p[4] * sigma
            o[2] = p[2] + p[5] * sigma
            o[5] = p[6]
            o[6] = U * p[3]
            o[7] = U * p[4]
            o[8] = U * p[5]
        elif kind == 1:  # _HARC: cx, cy, z, R, k, psi0
            R, k = p[3], p[4]
            psi = p[5] + k * sigma / R
            sn, cs = math.sin(psi), math.cos(psi)
            a = k * U * U / R
            o[0] = p[0] + R * k * sn
            o[1] = p[1] - R * k * cs
            o[2] = p[2]
            o[5] = psi
            o[6] = U * cs
            o[7] = U * sn
            o[11] = k * U / R
            o[12] = -a * sn
            o[13] = a * cs
        else:  # _VARC: x0, y0, z0, psi_h, gamma0, Rv, k
            psi_h, g0, Rv, k = p[3], p[4], p[5], p[6]
            g = g0 + k * sigma / Rv
            sg, cg = math.sin(g), math.cos(g)
            ch, sh = math.cos(psi_h), math.sin(psi_h)
            along = k * Rv * (sg - math.sin(g0))
            a = k * U * U / Rv
            o[0] = p[0] + along * ch
            o[1] = p[1] + along * sh
            o[2] = p[2] - k * Rv * (cg - math.cos(g0))
            o[5] = psi_h
            o[6] = U * cg * ch
            o[7] = U * cg * sh
            o[8] = U * sg
            o[12] = -a * sg * ch
            o[13] = -a * sg * sh
            o[14] = a * cg


# --------------------------------------------------------------------------- trajectory
class Trajectory:
    """A reference path flown at constant speed, evaluated analytically.

    Build one with :func:`make_trajectory` or from a configuration
    (``Trajectory(RectangleConfig(...))``).

    Parameters
    ----------
    config : TriangleConfig | RectangleConfig | CombConfig | Path3DConfig
        Validated path configuration.

    Attributes
    ----------
    config : the configuration
    kind : str
        One of :data:`TRAJECTORY_KINDS`.
    speed : float
        U [m/s], along the path.
    lap_length, length : float
        Path length of one lap and of all laps [m].
    duration : float
        Time to fly all laps, ``length / speed`` [s]; afterwards the reference holds
        the end pose with zero velocity.
    """

    def __init__(self, config: PathConfig) -> None:
        self.config = config
        self.kind = config.kind
        self.speed = float(config.speed)
        W = config.waypoints()
        lap, lap_turn = _build_lap(config, W)
        segs: list[tuple] = []
        starts: list[float] = []
        s = 0.0
        for k in range(config.laps):
            for seg in lap:
                seg_k = _shift_heading(seg, k * lap_turn)
                segs.append(seg_k)
                starts.append(s)
                s += seg_k[1]
        self.lap_length = float(sum(seg[1] for seg in lap))
        self.length = s
        self.duration = s / self.speed
        if not math.isfinite(self.duration):
            raise ScenarioError(
                f"speed: {self.speed:g} m/s along {s:g} m takes longer than a float can count"
            )
        self._segs = segs
        self._s0 = starts
        self._s1 = starts[1:] + [s]
        self._i = 0
        # End pose, held after the end.
        end_p, end_psi = _segment_end(segs[-1])
        self._end = (float(end_p[0]), float(end_p[1]), float(end_p[2]), end_psi)
        self._end_arr = np.array(self._end)
        # Vectorized tables.
        n = len(segs)
        self._kind_arr = np.array([seg[0] for seg in segs], dtype=np.int64)
        self._s0_arr = np.array(starts)
        params = np.zeros((n, 7))
        for i, seg in enumerate(segs):
            p = seg[2:]
            params[i, : len(p)] = p
        self._params = params

    def __repr__(self) -> str:
        return (
            f"Trajectory({self.config!r}; length={self.length:.1f} m, "
            f"duration={self.duration:.1f} s)"
        )

    # ----------------------------------------------------------------- evaluation
    def evaluate(self, t: float, out: np.ndarray) -> np.ndarray:
        """Fill ``out`` with the reference at time ``t``.

        Parameters
        ----------
        t : float
            Time since the start of the path [s], ``t >= 0``.
        out : (3, 6) ndarray of float64
            Filled with rows ``eta_d`` [m, m, m, rad, rad, rad], ``eta_d_dot``
            [m/s, …, rad/s] and ``eta_d_ddot`` [m/s², …, rad/s²] (NED, Euler ZYX rates).

        Returns
        -------
        out : (3, 6) ndarray
        """
        if not t >= 0.0:
            raise ValueError(f"t: must be a finite time >= 0 s, got {t!r}")
        s = t * self.speed
        i = self._i
        if not (self._s0[i] <= s < self._s1[i]):
            if s >= self.length:
                if s == math.inf:
                    raise ValueError(f"t: must be a finite time >= 0 s, got {t!r}")
                x, y, z, psi = self._end
                out.fill(0.0)
                out[0, 0] = x
                out[0, 1] = y
                out[0, 2] = z
                out[0, 5] = psi
                return out
            i = bisect_right(self._s0, s) - 1
            self._i = i
        _eval_segment(self._segs[i], s - self._s0[i], self.speed, out)
        return out

    def evaluate_block(self, times: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Fill ``out`` (m, 18) with :meth:`evaluate` at each of ``times`` (m,), bit for bit.

        Row j is ``[eta_d, eta_d_dot, eta_d_ddot]`` at ``times[j]`` flattened, the reference
        row of a sample; the master's compiled loop evaluates a block of steps at once.

        Raises
        ------
        ValueError
            If a time is not finite or negative, or the arrays do not fit.
        """
        if not (isinstance(times, np.ndarray) and times.ndim == 1 and times.dtype == np.float64):
            raise ValueError("times: expected a 1-D float64 array")
        if not (
            isinstance(out, np.ndarray) and out.dtype == np.float64
            and out.shape == (times.size, 18) and out.flags.c_contiguous
        ):
            raise ValueError(f"out: expected a C-contiguous float64 array ({times.size}, 18)")
        if not (np.all(np.isfinite(times)) and np.all(times >= 0.0)):
            raise ValueError("t: every time must be finite and >= 0 s")
        _evaluate_times(
            times, self.speed, self.length, self._s0_arr, self._kind_arr, self._params,
            self._end_arr, out,
        )
        return out

    def evaluate_many(self, t: np.ndarray) -> np.ndarray:
        """Vectorized :meth:`evaluate`.

        Parameters
        ----------
        t : (n,) array_like
            Times [s], each finite and ``>= 0``.

        Returns
        -------
        (n, 3, 6) ndarray
            ``[eta_d, eta_d_dot, eta_d_ddot]`` per time.
        """
        t = np.asarray(t, dtype=float)
        if t.ndim != 1:
            raise ValueError(f"t: expected a 1-D array of times, got shape {t.shape}")
        if not np.all(np.isfinite(t)) or np.any(t < 0.0):
            raise ValueError("t: every time must be finite and >= 0 s")
        U = self.speed
        s = t * U
        out = np.zeros((t.size, 3, 6))
        idx = np.searchsorted(self._s0_arr, s, side="right") - 1
        idx = np.clip(idx, 0, len(self._segs) - 1)
        sigma = s - self._s0_arr[idx]
        kind = self._kind_arr[idx]
        P = self._params[idx]
        ended = s >= self.length

        m = (kind == _LINE) & ~ended
        if np.any(m):
            p, sg = P[m], sigma[m]
            out[m, 0, 0] = p[:, 0] + p[:, 3] * sg
            out[m, 0, 1] = p[:, 1] + p[:, 4] * sg
            out[m, 0, 2] = p[:, 2] + p[:, 5] * sg
            out[m, 0, 5] = p[:, 6]
            out[m, 1, 0:3] = U * p[:, 3:6]
        m = (kind == _HARC) & ~ended
        if np.any(m):
            p, sg = P[m], sigma[m]
            cx, cy, z, R, k, psi0 = (p[:, j] for j in range(6))
            psi = psi0 + k * sg / R
            sn, cs = np.sin(psi), np.cos(psi)
            a = k * U * U / R
            out[m, 0, 0] = cx + R * k * sn
            out[m, 0, 1] = cy - R * k * cs
            out[m, 0, 2] = z
            out[m, 0, 5] = psi
            out[m, 1, 0] = U * cs
            out[m, 1, 1] = U * sn
            out[m, 1, 5] = k * U / R
            out[m, 2, 0] = -a * sn
            out[m, 2, 1] = a * cs
        m = (kind == _VARC) & ~ended
        if np.any(m):
            p, sg = P[m], sigma[m]
            x0, y0, z0, psi_h, g0, Rv, k = (p[:, j] for j in range(7))
            g = g0 + k * sg / Rv
            sgm, cgm = np.sin(g), np.cos(g)
            ch, sh = np.cos(psi_h), np.sin(psi_h)
            along = k * Rv * (sgm - np.sin(g0))
            a = k * U * U / Rv
            out[m, 0, 0] = x0 + along * ch
            out[m, 0, 1] = y0 + along * sh
            out[m, 0, 2] = z0 - k * Rv * (cgm - np.cos(g0))
            out[m, 0, 5] = psi_h
            out[m, 1, 0] = U * cgm * ch
            out[m, 1, 1] = U * cgm * sh
            out[m, 1, 2] = U * sgm
            out[m, 2, 0] = -a * sgm * ch
            out[m, 2, 1] = -a * sgm * sh
            out[m, 2, 2] = a * cgm
        if np.any(ended):
            out[ended, 0, 0:3] = self._end[:3]
            out[ended, 0, 5] = self._end[3]
        return out

    @property
    def segment_times(self) -> np.ndarray:
        """Times [s] at which the path's segments (legs, arcs) start, and the end time.

        Returns
        -------
        (n_segments + 1,) ndarray
            Increasing; the first is 0, the last is :attr:`duration`. With sharp corners
            ``eta_d_dot`` jumps at some of these; between them the reference is smooth.
        """
        return np.array([*self._s0, self.length]) / self.speed

    # ----------------------------------------------------------------- helpers
    def path_points(self, max_points: int = 2000) -> np.ndarray:
        """Return a polyline of one lap of the planned path for display.

        Every segment end is a vertex (so sharp corners are exact); the remaining points
        are spread over the arcs in proportion to their length. All laps of a closed
        path repeat this geometry.

        Parameters
        ----------
        max_points : int
            Upper bound on the number of points (at least the number of segments + 1).

        Returns
        -------
        (N, 3) ndarray
            Points [x, y, z] in NED [m], in path order, N <= max_points.
        """
        n_lap = len(self._segs) // self.config.laps
        needed = n_lap + 1
        if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)):
            raise ValueError(f"max_points: expected an integer, got {max_points!r}")
        if max_points < needed:
            raise ValueError(f"max_points: this path needs at least {needed}, got {max_points}")
        s0 = self._s0[:n_lap]
        lengths = [self._segs[i][1] for i in range(n_lap)]
        curved = [i for i in range(n_lap) if self._segs[i][0] != _LINE]
        spare = max_points - needed
        curved_len = sum(lengths[i] for i in curved)
        extra = dict.fromkeys(range(n_lap), 0)
        if curved and spare > 0:
            for i in curved:
                extra[i] = int(spare * lengths[i] / curved_len)
        s_list = []
        for i in range(n_lap):
            m = extra[i]
            s_list.extend(s0[i] + lengths[i] * np.arange(m + 1) / (m + 1))
        s_list.append(min(self.lap_length, self.length) * (1.0 - 1e-15))
        pts = self.evaluate_many(np.asarray(s_list) / self.speed)[:, 0, :3]
        return np.ascontiguousarray(pts)

    def start_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the initial state on the path at cruise speed.

        Returns
        -------
        eta0 : (6,) ndarray
            ``eta_d(0)`` [m, m, m, rad, rad, rad] (roll = pitch = 0).
        nu0 : (6,) ndarray
            Body-fixed velocity ``[R(psi)ᵀ·eta_d_dot[:3], 0, 0, psi_d_dot(0)]``
            [m/s, m/s, m/s, rad/s, rad/s, rad/s]; ``[U, 0, 0, 0, 0, 0]`` on a level leg.
        """
        ref = self.evaluate(0.0, np.empty((3, 6)))
        self._i = 0
        eta0 = ref[0].copy()
        psi = eta0[5]
        c, s = math.cos(psi), math.sin(psi)
        v = ref[1]
        nu0 = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2], 0.0, 0.0, v[5]])
        return eta0, nu0


def _shift_heading(seg: tuple, dpsi: float) -> tuple:
    """Return ``seg`` with its heading parameter(s) shifted by ``dpsi`` [rad]."""
    if dpsi == 0.0:
        return seg
    kind = seg[0]
    if kind == _LINE:
        return (*seg[:8], seg[8] + dpsi)
    if kind == _HARC:
        return (*seg[:7], seg[7] + dpsi)
    return (*seg[:5], seg[5] + dpsi, *seg[6:])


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
    if not isinstance(kind, str) or kind not in _CONFIGS:
        raise ScenarioError(f"kind: expected one of {', '.join(TRAJECTORY_KINDS)}, got {kind!r}")
    cls = _CONFIGS[kind]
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
