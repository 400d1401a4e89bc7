"""A reference trajectory: a path's segments flown at constant speed, evaluated analytically.

:class:`Trajectory` evaluates the reference at one time (:meth:`~Trajectory.evaluate`,
about 1 µs), at a block of times bit for bit the same (:meth:`~Trajectory.evaluate_block`,
a numba kernel; the master's compiled loop) and vectorized (:meth:`~Trajectory.evaluate_many`).
"""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

from controllers.jit import kernel
from cosim.errors import ScenarioError
from cosim.trajectories.paths import PathConfig
from cosim.trajectories.segments import (
    _HARC,
    _LINE,
    _VARC,
    _build_lap,
    _eval_segment,
    _segment_end,
    _shift_heading,
)

__all__ = ["Trajectory"]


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
