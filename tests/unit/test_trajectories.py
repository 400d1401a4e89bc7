"""Reference trajectories: analytic derivatives, geometry, laps, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.errors import ScenarioError
from cosim.trajectories import (
    KNOT,
    PAPER_SPEED,
    TRAJECTORY_KINDS,
    CombConfig,
    Path3DConfig,
    RectangleConfig,
    Trajectory,
    TriangleConfig,
    make_trajectory,
)

CASES = [(kind, corners) for kind in TRAJECTORY_KINDS for corners in ("sharp", "rounded")]
U = PAPER_SPEED


@pytest.fixture(scope="module", params=CASES, ids=[f"{k}-{c}" for k, c in CASES])
def traj(request) -> Trajectory:
    kind, corners = request.param
    return make_trajectory(kind, corners=corners)


def _interior_times(tr: Trajectory, n: int, margin: float, seed: int = 0) -> np.ndarray:
    """Random times in (0, duration) at least `margin` seconds from every segment junction."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.0, tr.duration, 4 * n)
    b = tr.segment_times
    d = np.min(np.abs(t[:, None] - b[None, :]), axis=1)
    return t[d > margin][:n]


def test_paper_speed_is_four_knots():
    assert KNOT == pytest.approx(0.514444, rel=1e-5)
    assert PAPER_SPEED == pytest.approx(2.0578, abs=1e-4)


def test_velocity_is_finite_difference_of_position(traj):
    h = 1e-3
    t = _interior_times(traj, 400, margin=10 * h)
    r = traj.evaluate_many(t)
    rp, rm = traj.evaluate_many(t + h), traj.evaluate_many(t - h)
    fd_vel = (rp[:, 0] - rm[:, 0]) / (2 * h)
    fd_acc = (rp[:, 1] - rm[:, 1]) / (2 * h)
    np.testing.assert_allclose(fd_vel, r[:, 1], atol=1e-6)
    np.testing.assert_allclose(fd_acc, r[:, 2], atol=1e-6)


def test_speed_along_path_is_U(traj):
    t = np.linspace(0.0, traj.duration, 5001)[:-1]
    v = traj.evaluate_many(t)[:, 1, :3]
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), U, rtol=1e-12)
    if traj.kind != "3d":
        np.testing.assert_allclose(np.linalg.norm(v[:, :2], axis=1), U, rtol=1e-12)
        np.testing.assert_array_equal(v[:, 2], 0.0)


def test_heading_is_tangent_and_roll_pitch_zero(traj):
    t = np.linspace(0.0, traj.duration, 5001)[:-1]
    r = traj.evaluate_many(t)
    v = r[:, 1]
    tangent = np.arctan2(v[:, 1], v[:, 0])
    diff = np.angle(np.exp(1j * (r[:, 0, 5] - tangent)))
    np.testing.assert_allclose(diff, 0.0, atol=1e-12)
    np.testing.assert_array_equal(r[:, :, 3:5], 0.0)


def test_position_continuous_and_rounded_velocity_continuous(traj):
    eps = 1e-7
    b = traj.segment_times[1:-1]
    before, after = traj.evaluate_many(b - eps), traj.evaluate_many(b + eps)
    np.testing.assert_allclose(before[:, 0, :3], after[:, 0, :3], atol=1e-5)
    if traj.config.corners == "rounded":
        np.testing.assert_allclose(before[:, 0, 5], after[:, 0, 5], atol=1e-7)
        np.testing.assert_allclose(before[:, 1, :5], after[:, 1, :5], atol=1e-6)
        # the yaw rate steps between 0 on a line and ±U/R on an arc (curvature jump)
        assert np.abs(before[:, 1, 5] - after[:, 1, 5]).max() <= U / traj.config.radius + 1e-12
        # and nowhere else: dense sampling shows no jump in the linear velocity reference
        t = np.arange(0.0, traj.duration, 0.05)
        dv = np.abs(np.diff(traj.evaluate_many(t)[:, 1, :3], axis=0)).max()
        assert dv < 0.05 * U**2 / 50.0 * 1.01 + 1e-9
    else:
        np.testing.assert_array_equal(
            traj.evaluate_many(_interior_times(traj, 200, 0.0))[:, 2], 0.0
        )
        assert np.abs(before[:, 1] - after[:, 1]).max() > 1.0  # velocity jumps at corners


def test_rounded_heading_continuous_and_accumulates_turns(traj):
    t = np.arange(0.0, traj.duration, 0.05)
    psi = traj.evaluate_many(t)[:, 0, 5]
    step = np.abs(np.diff(psi)).max()
    if traj.config.corners == "rounded":
        assert step <= 0.05 * U / traj.config.radius + 1e-12
    end_psi = traj.evaluate_many(np.array([traj.duration]))[0, 0, 5]
    if traj.config.closed:
        # clockwise laps: +2π per lap once every corner is turned
        expected = 2 * math.pi * traj.config.laps
        if traj.config.corners == "sharp":
            expected -= traj.evaluate_many(np.array([0.0]))[0, 0, 5] + _last_turn(traj)
        assert end_psi == pytest.approx(expected, abs=1e-9)
    else:
        assert end_psi == pytest.approx(0.0, abs=1e-9)  # comb ends heading north


def _last_turn(traj: Trajectory) -> float:
    """Turn at the closing waypoint (not flown by a sharp path that ends there)."""
    return {"triangle": 2 * math.pi / 3, "rectangle": math.pi / 2, "3d": math.pi / 2}[traj.kind]


def _sharp_lap_length(kind: str) -> float:
    if kind == "triangle":
        return 3 * 600.0
    if kind == "rectangle":
        return 2 * (800.0 + 400.0)
    if kind == "comb":
        return 5 * 500.0 + 4 * 100.0
    return 2 * math.hypot(800.0, 40.0) + 2 * 400.0


def _corner_turns(kind: str) -> list[float]:
    return {
        "triangle": [2 * math.pi / 3] * 3,
        "rectangle": [math.pi / 2] * 4,
        "comb": [math.pi / 2] * 8,
        "3d": [math.pi / 2] * 4,
    }[kind]


def test_lengths_and_durations_match_geometry(traj):
    laps = traj.config.laps
    if traj.config.corners == "sharp":
        lap = _sharp_lap_length(traj.kind)
    elif traj.kind != "3d":
        R = traj.config.radius
        lap = _sharp_lap_length(traj.kind) + sum(
            R * th - 2 * R * math.tan(th / 2) for th in _corner_turns(traj.kind)
        )
    else:
        lap = None  # checked against the rectangle and the numerical length below
    if lap is not None:
        assert traj.lap_length == pytest.approx(lap, rel=1e-12)
    assert traj.length == pytest.approx(laps * traj.lap_length, rel=1e-12)
    assert traj.duration == pytest.approx(traj.length / U, rel=1e-12)
    # numerical arc length of the sampled path agrees with the analytic length
    t = np.union1d(np.linspace(0.0, traj.duration, 200001), traj.segment_times)
    p = traj.evaluate_many(np.minimum(t, traj.duration * (1 - 1e-15)))[:, 0, :3]
    assert np.linalg.norm(np.diff(p, axis=0), axis=1).sum() == pytest.approx(traj.length, rel=1e-6)


def test_paper_defaults_durations():
    # documented in cosim/TRAJECTORIES.md
    expected = {
        ("triangle", "sharp"): 3600.0,
        ("rectangle", "sharp"): 4800.0,
        ("comb", "sharp"): 2900.0,
        ("triangle", "rounded"): 2
        * (1800 + 3 * (50 * 2 * math.pi / 3 - 100 * math.tan(math.pi / 3))),
        ("rectangle", "rounded"): 2 * (2400 + 4 * (25 * math.pi - 100)),
        ("comb", "rounded"): 2900 + 8 * (25 * math.pi - 100),
    }
    for (kind, corners), length in expected.items():
        tr = make_trajectory(kind, corners=corners)
        assert tr.duration == pytest.approx(length / PAPER_SPEED, rel=1e-12)
    assert make_trajectory("comb").config.laps == 1
    assert make_trajectory("triangle").config.laps == 2


def test_3d_depth_profile():
    for corners in ("sharp", "rounded"):
        tr = make_trajectory("3d", corners=corners)
        t = np.linspace(0.0, tr.duration, 40001)
        r = tr.evaluate_many(t)
        z = r[:, 0, 2]
        assert z.min() == pytest.approx(10.0, abs=1e-9)
        assert z.max() == pytest.approx(50.0, abs=1e-9)
        # the northern (eastward) leg is deep, the southern (westward) leg shallow
        north = np.abs(r[:, 0, 0] - 800.0) < 1e-6
        south = np.abs(r[:, 0, 0]) < 1e-6
        assert north.any() and south.any()
        np.testing.assert_allclose(z[north], 50.0, atol=1e-9)
        np.testing.assert_allclose(z[south], 10.0, atol=1e-9)
        # the first leg descends monotonically, the third climbs
        first = (np.abs(r[:, 0, 1]) < 1e-9) & (r[:, 1, 0] > 0)
        assert np.all(r[first, 1, 2] >= 0) and np.any(r[first, 1, 2] > 0)
        third = (np.abs(r[:, 0, 1] - 400.0) < 1e-9) & (r[:, 1, 0] < 0)
        assert np.all(r[third, 1, 2] <= 0) and np.any(r[third, 1, 2] < 0)
    tr = make_trajectory("3d", corners="rounded", vertical_radius=200.0)
    a = tr.evaluate_many(_interior_times(tr, 4000, 1e-3))[:, 2, :3]
    vertical_arcs = np.abs(a[:, 2]) > 1e-6
    assert vertical_arcs.any()
    np.testing.assert_allclose(np.linalg.norm(a[vertical_arcs], axis=1), U**2 / 200.0, rtol=1e-9)


def test_horizontal_arcs_have_centripetal_acceleration():
    tr = make_trajectory("rectangle", corners="rounded", radius=80.0)
    r = tr.evaluate_many(_interior_times(tr, 2000, 1e-3))
    on_arc = np.abs(r[:, 1, 5]) > 0
    assert on_arc.any() and (~on_arc).any()
    np.testing.assert_allclose(np.linalg.norm(r[on_arc, 2, :3], axis=1), U**2 / 80.0, rtol=1e-12)
    np.testing.assert_allclose(r[on_arc, 1, 5], U / 80.0, rtol=1e-12)  # clockwise: ψ̇ > 0
    np.testing.assert_array_equal(r[~on_arc, 2], 0.0)
    # acceleration points to the centre: a · v = 0
    np.testing.assert_allclose(
        np.einsum("ij,ij->i", r[on_arc, 2, :3], r[on_arc, 1, :3]), 0.0, atol=1e-12
    )


CLOSED = [c for c in CASES if c[0] != "comb"]


@pytest.mark.parametrize(("kind", "corners"), CLOSED)
def test_laps_join(kind, corners):
    traj = make_trajectory(kind, corners=corners)
    T = traj.lap_length / U
    eps = 1e-7
    r0 = traj.evaluate_many(np.array([0.0]))[0]
    rb, ra = traj.evaluate_many(np.array([T - eps, T + eps]))
    np.testing.assert_allclose(ra[0, :3], r0[0, :3], atol=1e-5)
    assert ra[0, 5] == pytest.approx(r0[0, 5] + 2 * math.pi, abs=1e-6)
    np.testing.assert_allclose(ra[1], r0[1], atol=1e-6)
    np.testing.assert_allclose(rb[0, :3], ra[0, :3], atol=1e-5)
    if corners == "rounded":  # linear velocity continuous; yaw rate steps off the last arc
        np.testing.assert_allclose(rb[1, :5], ra[1, :5], atol=1e-6)
        assert rb[1, 5] == pytest.approx(U / traj.config.radius) and ra[1, 5] == 0.0
    # the second lap repeats the first (positions; heading + 2π)
    t = np.linspace(0.0, T, 301)[:-1]
    r1, r2 = traj.evaluate_many(t), traj.evaluate_many(t + T)
    np.testing.assert_allclose(r2[:, 0, :3], r1[:, 0, :3], atol=1e-8)
    np.testing.assert_allclose(r2[:, 0, 5], r1[:, 0, 5] + 2 * math.pi, atol=1e-9)
    np.testing.assert_allclose(r2[:, 1:], r1[:, 1:], atol=1e-9)


def test_holds_end_point_after_duration(traj):
    t = traj.duration + np.array([0.0, 1.0, 1e4])
    r = traj.evaluate_many(t)
    last = traj.evaluate_many(np.array([traj.duration * (1 - 1e-12)]))[0]
    for k in range(3):
        np.testing.assert_allclose(r[k, 0], last[0], atol=1e-6)
        np.testing.assert_array_equal(r[k, 1:], 0.0)


def test_evaluate_equals_evaluate_many(traj):
    rng = np.random.default_rng(3)
    t = np.concatenate(
        [rng.uniform(0.0, traj.duration * 1.05, 500), traj.segment_times, [0.0, 1e5]]
    )
    t_sorted = np.sort(t)
    many = traj.evaluate_many(t)
    out = np.empty((3, 6))
    for order in (np.arange(t.size), np.argsort(t), rng.permutation(t.size)):
        for j in order:
            res = traj.evaluate(float(t[j]), out)
            assert res is out
            np.testing.assert_array_equal(out, many[j])
    assert t_sorted.size == t.size


def test_path_points_lie_on_path(traj):
    pts = traj.path_points(max_points=500)
    assert pts.shape[1] == 3 and 2 <= len(pts) <= 500
    # each point is the path's position at some time: nearest of dense samples (0.01 m apart)
    t = np.linspace(0.0, traj.lap_length / U, int(traj.lap_length / 0.01) + 1)
    dense = traj.evaluate_many(t)[:, 0, :3]
    grid = {}
    for j, q in enumerate(np.floor(dense[:, :2] / 5.0).astype(int)):
        grid.setdefault((q[0], q[1]), []).append(j)
    for p in pts:
        qx, qy = np.floor(p[:2] / 5.0).astype(int)
        near = [
            j for dx in (-1, 0, 1) for dy in (-1, 0, 1) for j in grid.get((qx + dx, qy + dy), [])
        ]
        assert np.min(np.linalg.norm(dense[near] - p, axis=1)) < 0.01
    np.testing.assert_allclose(pts[0], traj.start_state()[0][:3])
    # arcs are sampled finely: consecutive points on an arc at most a few metres apart
    if traj.config.corners == "rounded":
        assert len(pts) > 100
    with pytest.raises(ValueError, match="max_points"):
        traj.path_points(max_points=2)


def test_start_state_on_path_at_cruise(traj):
    eta0, nu0 = traj.start_state()
    r0 = traj.evaluate_many(np.array([0.0]))[0]
    np.testing.assert_array_equal(eta0, r0[0])
    assert eta0.shape == (6,) and nu0.shape == (6,)
    if traj.kind == "3d" and traj.config.corners == "sharp":
        g = math.atan2(40.0, 800.0)  # the first leg descends
        np.testing.assert_allclose(nu0, [U * math.cos(g), 0, U * math.sin(g), 0, 0, 0], atol=1e-12)
    else:
        np.testing.assert_allclose(nu0, [U, 0, 0, 0, 0, 0], atol=1e-12)


def test_configs_are_frozen_and_buildable():
    for cfg in (TriangleConfig(), RectangleConfig(), CombConfig(), Path3DConfig()):
        tr = Trajectory(cfg)
        assert tr.kind == cfg.kind
        with pytest.raises(AttributeError):
            cfg.speed = 1.0  # type: ignore[misc]
    tr = make_trajectory("triangle", side=300.0, speed=1.5, laps=3, depth=5.0, corners="sharp")
    assert tr.length == pytest.approx(2700.0)
    assert tr.duration == pytest.approx(1800.0)
    assert tr.evaluate_many(np.array([10.0]))[0, 0, 2] == 5.0


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"kind": "circle"}, "kind"),
        ({"kind": ["rectangle"]}, "kind"),
        ({"kind": "rectangle", "corners": ["sharp"]}, "corners"),
        ({"kind": "rectangle", "corners": "round"}, "corners"),
        ({"kind": "rectangle", "radius": 0.0}, "radius"),
        ({"kind": "rectangle", "radius": float("nan")}, "radius"),
        ({"kind": "rectangle", "width": 80.0}, "radius"),  # arcs need 100 m of an 80 m leg
        ({"kind": "triangle", "side": 100.0}, "radius"),  # tangents need 173 m of 100 m
        ({"kind": "comb", "spacing": 99.0}, "radius"),
        ({"kind": "triangle", "side": -1.0}, "side"),
        ({"kind": "rectangle", "length": "800"}, "length"),
        ({"kind": "comb", "legs": 0}, "legs"),
        ({"kind": "comb", "legs": 2.5}, "legs"),
        ({"kind": "comb", "leg_length": math.inf}, "leg_length"),
        ({"kind": "comb", "laps": 2}, "laps"),
        ({"kind": "rectangle", "laps": 0}, "laps"),
        ({"kind": "rectangle", "laps": True}, "laps"),
        ({"kind": "rectangle", "speed": 0.0}, "speed"),
        ({"kind": "rectangle", "speed": -2.0}, "speed"),
        ({"kind": "rectangle", "depth": -1.0}, "depth"),
        ({"kind": "rectangle", "side": 10.0}, "side"),  # not a rectangle parameter
        ({"kind": "3d", "depth_max": float("nan")}, "depth_max"),
        ({"kind": "3d", "vertical_radius": 1e5}, "vertical_radius"),
        ({"kind": "3d", "vertical_radius": -5.0}, "vertical_radius"),
    ],
)
def test_validation_names_the_key(kwargs, key):
    kind = kwargs.pop("kind")
    with pytest.raises(ScenarioError, match=rf"^{key}:"):
        make_trajectory(kind, **kwargs)


def test_sharp_corners_ignore_small_legs_and_radius():
    tr = make_trajectory("rectangle", corners="sharp", width=80.0)
    assert tr.length == pytest.approx(2 * 2 * 880.0)


def test_radius_that_exactly_fits():
    tr = make_trajectory("comb", radius=50.0, spacing=100.0)  # connectors become semicircles
    r = tr.evaluate_many(np.arange(0.0, tr.duration, 0.1))
    assert np.abs(np.diff(r[:, 1, :3], axis=0)).max() < 0.1 * U**2 / 50 * 1.01


def test_bad_times_rejected():
    tr = make_trajectory("rectangle")
    out = np.empty((3, 6))
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="^t:"):
            tr.evaluate(bad, out)
        with pytest.raises(ValueError, match="^t:"):
            tr.evaluate_many(np.array([0.0, bad]))
