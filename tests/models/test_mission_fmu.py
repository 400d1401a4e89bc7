"""AUVMission.fmu and AUVMission-fmi3.fmu against cosim.trajectories and cosim.current.

- Every Table 1 path (results/scenarios/*.toml), at its h over its whole length: every output at
  every communication point equals the Python reference and current to 1e-12 (relative to
  max(1, |value|)); the figures of exact agreement are printed.
- Sharp corners, other geometries and speeds, the constant and no current, uneven steps.
- Bad parameters are refused naming them; states restore; the start time must be >= 0.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fmi_harness import ERROR, OK
from model_harness import MISSION_OUTPUTS, start

from cosim.fmu_models import mission_parameters
from cosim.run import build_current, build_trajectory
from cosim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "results" / "scenarios"
TOL = 1e-12


def python_outputs(trajectory: Any, current: Any, times: np.ndarray) -> np.ndarray:
    ref = build_trajectory(trajectory).evaluate_many(times).reshape(len(times), 18)
    speed, direction = build_current(current).evaluate_many(times)
    return np.column_stack([ref, speed, direction])


def fmu_outputs(model, n_steps: int, h: float) -> np.ndarray:
    """The outputs at t = 0 (Initialization Mode's) and after each of n_steps steps of h."""
    block = model.block([], MISSION_OUTPUTS)
    rows = np.empty((n_steps + 1, len(MISSION_OUTPUTS)))
    rows[0] = block.get()
    do_step = model.do_step
    for k in range(n_steps):
        assert do_step(k * h, h) == OK
        rows[k + 1] = block.get()
    return rows


def compare(got: np.ndarray, want: np.ndarray) -> tuple[float, float]:
    """Largest difference relative to max(1, |value|); the share of values equal in every bit."""
    err = np.abs(got - want) / np.maximum(1.0, np.abs(want))
    worst = float(np.max(err))
    if worst > TOL:
        k, j = np.unravel_index(np.argmax(err), err.shape)
        pytest.fail(f"{MISSION_OUTPUTS[j]} at sample {k}: FMU {got[k, j]!r}, Python {want[k, j]!r}")
    return worst, float(np.mean(got == want))


def table1_missions() -> dict[str, Path]:
    """One scenario file per distinct mission of Table 1 (a PD and an adaptive run share it)."""
    seen: dict[str, Path] = {}
    for path in sorted(SCENARIOS.glob("*.toml")):
        data = tomllib.loads(path.read_text())
        key = repr((data["trajectory"], data.get("current"), data.get("h")))
        seen.setdefault(key, path)
    assert len(seen) == 4  # triangle, rectangle, comb, 3-D
    return {p.stem.split("_")[0]: p for p in seen.values()}


@pytest.mark.slow
@pytest.mark.parametrize("path_kind", ["triangle", "rectangle", "comb", "3d"])
def test_every_table1_communication_point(make, version, path_kind):
    scenario = load_scenario(table1_missions()[path_kind])
    traj = build_trajectory(scenario.trajectory)
    h = scenario.h
    n_steps = int(round(traj.duration / h))
    model = make("mission", version)
    assert start(model, mission_parameters(scenario.trajectory, scenario.current)) == OK
    got = fmu_outputs(model, n_steps, h)
    want = python_outputs(scenario.trajectory, scenario.current, np.arange(n_steps + 1) * h)
    worst, exact = compare(got, want)
    print(f"{path_kind}: {n_steps + 1} points x {got.shape[1]} outputs, largest relative "
          f"difference {worst:.3g}, bit-identical {100 * exact:.2f} %")


def spec(trajectory: dict[str, Any], current: dict[str, Any] | None = None) -> tuple[Any, Any]:
    from cosim.scenario import scenario_from_dict

    data = {"name": "m", "h": 0.01, "trajectory": trajectory}
    if current is not None:
        data["current"] = current
    s = scenario_from_dict(data)
    return s.trajectory, s.current


VARIANTS = {
    "triangle_sharp": ({"kind": "triangle", "corners": "sharp"}, None),
    "rectangle_sharp_3laps": ({"kind": "rectangle", "corners": "sharp", "laps": 3,
                               "geometry": {"length": 500.0, "width": 300.0}},
                              {"model": "constant", "speed_kn": 1.2, "direction_deg": -30.0}),
    "comb_sharp": ({"kind": "comb", "corners": "sharp",
                    "geometry": {"legs": 4, "leg_length": 300.0, "spacing": 60.0}},
                   {"model": "none"}),
    "3d_sharp": ({"kind": "3d", "corners": "sharp", "geometry": {"depth_max": 30.0}}, None),
    "triangle_small": ({"kind": "triangle", "radius": 30.0, "speed": 1.5,
                        "geometry": {"side": 400.0}},
                       {"model": "paper", "speed_kn": 1.0, "speed_amplitude_kn": 0.5,
                        "speed_frequency": 0.05, "direction_deg": 200.0,
                        "direction_amplitude_deg": 40.0, "direction_frequency": 0.02}),
    "comb_rounded": ({"kind": "comb", "radius": 40.0,
                      "geometry": {"legs": 6, "leg_length": 250.0, "spacing": 80.0}}, None),
    "3d_rounded": ({"kind": "3d", "laps": 1, "radius": 40.0,
                    "geometry": {"length": 600.0, "width": 300.0, "depth_max": 80.0,
                                 "vertical_radius": 150.0}}, None),
}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_other_paths_and_currents(make, version, variant):
    trajectory, current = spec(*VARIANTS[variant])
    h = 0.05
    duration = build_trajectory(trajectory).duration
    n_steps = int(math.ceil(duration / h)) + 20  # past the end: the end pose held
    model = make("mission", version)
    assert start(model, mission_parameters(trajectory, current)) == OK, model.messages_since(0)
    got = fmu_outputs(model, n_steps, h)
    compare(got, python_outputs(trajectory, current, np.arange(n_steps + 1) * h))
    assert np.all(got[-1, 6:18] == 0.0)  # at rest at the end


def test_uneven_steps_end_at_t_c_plus_h(make, version):
    trajectory, current = spec({"kind": "rectangle"}, None)
    model = make("mission", version)
    assert start(model, mission_parameters(trajectory, current)) == OK
    rng = np.random.default_rng(0)
    h = rng.uniform(0.001, 2.0, 400)
    times, t = [0.0], 0.0
    rows = [model.get_real(MISSION_OUTPUTS)]
    for hk in h:
        assert model.do_step(t, hk) == OK
        t = t + hk
        times.append(t)
        rows.append(model.get_real(MISSION_OUTPUTS))
    compare(np.array(rows), python_outputs(trajectory, current, np.array(times)))


def test_state_restores(make, version):
    model = make("mission", version, "a")
    assert start(model, {"trajectory.kind": "comb"}) == OK
    for k in range(100):
        assert model.do_step(k * 0.01, 0.01) == OK
    blob = model.snapshot()
    after = fmu_outputs_from(model, 100, 50)
    other = make("mission", version, "b")
    assert start(other) == OK
    assert other.restore(blob) == OK, other.messages_since(0)
    assert other.get_string(["trajectory.kind"]) == ["comb"]
    assert np.array_equal(fmu_outputs_from(other, 100, 50), after)
    bad = bytearray(blob)
    bad[len(bad) // 2] ^= 1
    assert other.deserialize(bytes(bad))[0] == ERROR


def fmu_outputs_from(model, k0: int, n: int, h: float = 0.01) -> np.ndarray:
    rows = []
    for k in range(k0, k0 + n):
        assert model.do_step(k * h, h) == OK
        rows.append(model.get_real(MISSION_OUTPUTS))
    return np.array(rows)


@pytest.mark.parametrize("values, names", [
    ({"trajectory.radius": 400.0}, ["trajectory.radius", "too large"]),
    ({"trajectory.kind": "square"}, ["trajectory.kind", "triangle, rectangle, comb, 3d"]),
    ({"trajectory.corners": "round"}, ["trajectory.corners", "rounded, sharp"]),
    ({"trajectory.kind": "comb", "trajectory.laps": 2}, ["trajectory.laps", "runs once"]),
    ({"trajectory.laps": -1}, ["trajectory.laps"]),
    ({"trajectory.laps": 7000}, ["trajectory.laps", "MAX_WAYPOINTS"]),
    ({"trajectory.geometry.side": -5.0}, ["trajectory.geometry.side", "> 0"]),
    ({"trajectory.geometry.length": 900.0}, ["trajectory.geometry.length", "triangle", "side"]),
    ({"trajectory.kind": "3d", "trajectory.geometry.vertical_radius": 1e6},
     ["trajectory.geometry.vertical_radius", "too large"]),
    ({"trajectory.speed": 0.0}, ["trajectory.speed"]),
    ({"trajectory.geometry.side": 2e7}, ["trajectory.geometry.side", "MAX_EXTENT_M"]),
    ({"current.model": "tidal"}, ["current.model", "paper, constant, none"]),
    ({"current.speed_amplitude_kn": 0.7}, ["current.speed_amplitude_kn", "exceeds"]),
    ({"current.speed_kn": 30.0}, ["current.speed_kn", "25 kn"]),
    ({"current.model": "constant", "current.direction_frequency": 0.1},
     ["current.direction_frequency", "constant current"]),
])
def test_bad_parameters_are_refused_by_name(make, version, values, names):
    model = make("mission", version)
    n = len(model.log)
    assert start(model, values) == ERROR
    text = " ".join(model.messages_since(n))
    for name in ["invalid parameter", *names]:
        assert name in text, text


def test_a_negative_start_time_is_refused(make, version):
    model = make("mission", version)
    n = len(model.log)
    assert start(model, t0=-1.0) == ERROR
    assert "startTime" in " ".join(model.messages_since(n))


def test_initialization_outputs_are_the_mission_at_the_start_time(make, version):
    trajectory, current = spec({"kind": "triangle"}, None)
    model = make("mission", version)
    assert model.setup(12.5) == OK and model.enter_init() == OK
    got = model.get_real(MISSION_OUTPUTS)
    assert np.array_equal(got, python_outputs(trajectory, current, np.array([12.5]))[0])
    assert model.exit_init() == OK
    assert model.do_step(12.5, 0.5) == OK
    compare(model.get_real(MISSION_OUTPUTS)[None],
            python_outputs(trajectory, current, np.array([13.0])))
