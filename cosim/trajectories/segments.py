"""The segments of a path: a lap of legs and arcs built from the waypoints, each evaluated.

A segment is a tuple ``(kind, length, params...)``: a straight line, a horizontal arc
(rounded corners) or a vertical arc (the rounded start and end of a depth change), each
with the parameters its position, heading and derivatives follow from (the layout is
written at :class:`_Builder`). :func:`_build_lap` lays one lap out, :func:`_eval_segment`
gives eta_d, eta_d_dot, eta_d_ddot at an arc length into a segment.
"""

from __future__ import annotations

import math

import numpy as np

from cosim.errors import ScenarioError
from cosim.trajectories.paths import PathConfig

_LINE, _HARC, _VARC = 0, 1, 2
_TOL = 1e-9  # [m] geometric tolerance for "fits exactly"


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
