"""Numbers in the controller's and the mission's log messages: the shortest form that reads back.

The plant's contract (tests/fmu/test_fmu_log_numbers.py) for the two other models, on both FMI
versions: each case provokes a refusal whose message holds round numbers (sigma = -50, a 400 m
radius, 30 kn), sums (-0.30000000000000004, an FMU time of 0.09999999999999999 s after ten steps of
0.01 s) or derived figures (the arc length a radius needs, the storage a rule cap needs), and
checks that the message says what std::to_chars writes ("-50", "0.6", never "-5e+01" or a
rounded "0.1") and that every non-integer number in it equals the oracle of ``log_numbers``
(Python's shortest repr in to_chars' notation) and so reads back as the double it stands for.
"""

from __future__ import annotations

import math
from typing import Any

import pytest
from fmi_harness import ERROR, OK
from log_numbers import non_integer_numbers_checked
from model_harness import CONTROLLER_INPUTS, start

PARAMETER_CASES: dict[str, list[tuple[dict[str, Any], list[str]]]] = {
    "controller": [
        ({"sigma": -50.0}, ["sigma = -50 must be > 0"]),
        ({"lam[1]": -(0.1 + 0.2)}, ["lam[1] = -0.30000000000000004 must be > 0"]),
        ({"K_d[1,2]": 5.0}, ["K_d[1,2] = 5 and K_d[2,1] = 0 differ"]),
        ({"max_rules": 100_000_000}, ["max_rules = 100000000 rules need 47 GiB"]),
        ({"initial_capacity": 50_000_000}, ["need 17.508864402770996 GiB; the limit is 1 GiB"]),
    ],
    "mission": [
        ({"trajectory.radius": 400.0},
         ["trajectory.radius: 400 m is too large: the corner arcs need 1385.6406460551007 m of "
          "the 600 m leg 0"]),
        ({"trajectory.speed": -0.1}, ["trajectory.speed: must be a finite number > 0, got -0.1"]),
        ({"current.speed_amplitude_kn": 0.6}, ["|0.6| exceeds speed_kn = 0.5"]),
        ({"current.model": "constant", "current.speed_kn": 30.0},
         ["the current would reach 30 kn; the limit is 25 kn"]),
        ({"trajectory.kind": "rectangle", "trajectory.laps": 6000},
         ["4 waypoints x 6000 lap(s) = 24000 waypoints; the limit is 20000"]),
    ],
}


def _parameter_refusals(make, which: str, version: str) -> list[tuple[str, int, list[str], list]]:
    out = []
    for values, expected in PARAMETER_CASES[which]:
        model = make(which, version, "numbers")
        n = len(model.log)
        out.append((str(values), start(model, values), model.messages_since(n), expected))
    return out


def _controller_step_refusals(make, version: str) -> list[tuple[str, int, list[str], list]]:
    out = []
    model = make("controller", version, "steps")
    assert start(model) == OK
    t = 0.0
    for _ in range(10):  # the FMU time becomes 0.09999999999999999, as an importer sums it
        assert model.do_step(t, 0.01) == OK
        t += 0.01
    n = len(model.log)
    out.append(("wrong_point", model.do_step(20.0, 0.01), model.messages_since(n),
                ["currentCommunicationPoint = 20 s", "FMU time 0.09999999999999999 s"]))
    n = len(model.log)
    model.set_real(["eta.theta"], [math.pi / 2])
    out.append(("singular", model.do_step(t, 0.01), model.messages_since(n),
                ["eta.theta = 1.5707963267948966 rad", "must be < 1.5707953267948966 rad"]))
    # a point the core accepts (within 1e-9 s of the FMU time) but before the previous step's
    late = make("controller", version, "late")
    assert start(late, {name: 0.0 for name in CONTROLLER_INPUTS}, t0=1.0) == OK
    assert late.do_step(1.0, 1e-10) == OK
    n = len(late.log)
    out.append(("time_not_increasing", late.do_step(1.0 - 5e-10, 0.01), late.messages_since(n),
                ["currentCommunicationPoint = 0.9999999995 s does not come after the previous "
                 "step's 1 s"]))
    return out


def _mission_start_refusal(make, version: str) -> list[tuple[str, int, list[str], list]]:
    model = make("mission", version, "start")
    n = len(model.log)
    return [("negative_start", start(model, t0=-0.5), model.messages_since(n),
             ["startTime = -0.5 s"])]


@pytest.mark.parametrize("which", ["controller", "mission"])
def test_log_numbers_are_shortest_round_trip(make, version, which) -> None:
    results = _parameter_refusals(make, which, version)
    results += (_controller_step_refusals(make, version) if which == "controller"
                else _mission_start_refusal(make, version))
    checked = 0
    for name, status, messages, expected in results:
        assert status == ERROR, (name, status, messages)
        text = " | ".join(messages)
        for part in expected:
            assert part in text, f"{name}: {part!r} not in {text!r}"
        checked += non_integer_numbers_checked(name, text)
    assert checked >= 5, "too few non-integer numbers were checked"
