"""The controller's and the mission's declared bounds (min, max) are the ones they enforce.

Runs on both FMI versions. The declared set is the READMEs' (Parameters): the controller's options
that must be >= 0 or > 0 have min 0, `initial_capacity` min 1; the mission's lengths min 0 and
max mission::kMaxExtent (1e7 m), `trajectory.laps` min 0, `legs` min 1, `current.speed_kn` min 0
and max 25 kn. For each bound: one step outside it (an ulp for a Real, 1 for an Integer) is
accepted when set and refused at ExitInitializationMode naming the variable; at the bound itself
it is accepted, except where the model's own bound is strict (> 0: FMI's min is inclusive and
cannot say it) or another check of the model refuses that value (a corner radius of 1e7 m does not
fit a 600 m triangle), where it is refused naming the variable all the same.
"""

from __future__ import annotations

import math
import re
from typing import Any

import pytest
from fmi_harness import ERROR, OK

CONTROLLER_BOUNDED = ({"gamma_w", "sigma", "k_e", "k_md", "max_rules", "rho", "delta",
                       "initial_capacity"}
                      | {f"{p}[{i}]" for p in ("lam", "F_max", "M") for i in range(1, 7)}
                      | {f"input_scale[{i}]" for i in range(1, 25)})
LENGTHS = {"trajectory.radius", "trajectory.speed", "trajectory.depth"} | {
    f"trajectory.geometry.{k}" for k in ("side", "length", "width", "leg_length", "spacing",
                                         "depth_max", "vertical_radius")}
MISSION_BOUNDED = LENGTHS | {"trajectory.laps", "trajectory.geometry.legs", "current.speed_kn"}

#: (variable, side) whose bound the model refuses: strict (> 0) or refused by another check
REFUSED_AT_BOUND = (
    {(f"{p}[{i}]", "min") for p in ("lam", "F_max") for i in range(1, 7)}
    | {("sigma", "min"), ("delta", "min")}
    | {(n, "min") for n in LENGTHS - {"trajectory.depth", "trajectory.geometry.depth_max"}}
    | {("trajectory.radius", "max"), ("trajectory.geometry.vertical_radius", "max"),
       ("trajectory.geometry.spacing", "max")})

#: what else must be set for a variable to be read at all (its path kind, current model, inputs)
CONTEXT: dict[str, dict[str, Any]] = {
    **{f"input_scale[{i}]": {"inputs": "eta"} for i in range(21, 25)},
    "trajectory.geometry.length": {"trajectory.kind": "rectangle"},
    "trajectory.geometry.width": {"trajectory.kind": "rectangle"},
    "trajectory.geometry.legs": {"trajectory.kind": "comb"},
    "trajectory.geometry.leg_length": {"trajectory.kind": "comb"},
    "trajectory.geometry.spacing": {"trajectory.kind": "comb"},
    # sharp corners: no vertical arcs, so any depth change fits
    "trajectory.geometry.depth_max": {"trajectory.kind": "3d", "trajectory.corners": "sharp"},
    "trajectory.geometry.vertical_radius": {"trajectory.kind": "3d"},
    "current.speed_kn": {"current.model": "constant"},
}


def declared(model) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for v in model.md.modelVariables:
        for side in ("min", "max"):
            value = getattr(v, side, None)
            if value is not None:
                out.setdefault(v.name, {})[side] = float(value)
    return out


def exit_with(make, which: str, version: str, values: dict[str, Any]) -> tuple[int, int, list[str]]:
    model = make(which, version, "bounds")
    assert model.setup(0.0) == OK and model.enter_init() == OK
    set_status = model.set(values)
    n = len(model.log)
    return set_status, model.exit_init(), model.messages_since(n)


@pytest.mark.parametrize("which,expected", [("controller", CONTROLLER_BOUNDED),
                                            ("mission", MISSION_BOUNDED)])
def test_declared_bounds_are_the_documented_ones(make, version, which, expected) -> None:
    bounds = declared(make(which, version))
    assert set(bounds) == expected
    if which == "controller":
        assert bounds["initial_capacity"] == {"min": 1.0}
        assert all(b == {"min": 0.0} for n, b in bounds.items() if n != "initial_capacity")
    else:
        assert all(bounds[n] == {"min": 0.0, "max": 1e7} for n in LENGTHS)
        assert bounds["current.speed_kn"] == {"min": 0.0, "max": 25.0}
        assert bounds["trajectory.laps"] == {"min": 0.0}
        assert bounds["trajectory.geometry.legs"] == {"min": 1.0}


@pytest.mark.parametrize("which", ["controller", "mission"])
def test_every_declared_bound_is_enforced(make, version, which) -> None:
    probe = make(which, version)
    integers = {v.name for v in probe.md.modelVariables if v.type in ("Integer", "Int32")}
    checked = 0
    for name, sides in sorted(declared(probe).items()):
        named = re.compile(rf"(?<![\w.\[]){re.escape(name)}(?![\w\[])")
        for side, bound in sides.items():
            direction = -1 if side == "min" else 1
            outside: Any = (int(bound) + direction if name in integers
                            else math.nextafter(bound, direction * math.inf))
            at: Any = int(bound) if name in integers else bound
            context = CONTEXT.get(name, {})
            set_status, status, messages = exit_with(make, which, version,
                                                     {**context, name: outside})
            assert set_status == OK, f"{name} = {outside!r}: refused when set"
            assert status == ERROR, f"{name} = {outside!r} (outside {side} {bound}) accepted"
            assert any(named.search(m) for m in messages), (name, outside, messages)
            _, status, messages = exit_with(make, which, version, {**context, name: at})
            if (name, side) in REFUSED_AT_BOUND:
                assert status == ERROR and any(named.search(m) for m in messages), \
                    (name, side, messages)
            else:
                assert status == OK, f"{name} = {at!r} (its {side}) refused: {messages}"
            checked += 1
    assert checked == (50 if which == "controller" else 24)
