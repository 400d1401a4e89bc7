"""The bounds modelDescription.xml declares (min, max) are the ones the FMU enforces.

Runs once per FMI version (fixture ``make_any_slave``). The declared set is the README's (Error
behaviour): m, W, B, the diagonal of I_o and every D_0, D_U, D_Q entry at least 0, h_max within
the sub-step limits, |eta0.theta| <= pi/2. For each bound of each variable: one ulp outside it, the
value is accepted when set and refused at ExitInitializationMode with a message naming the
variable (the instance stays in Initialization Mode); at the bound itself it is accepted, except
where the model's own bound is strict (m > 0, |eta0.theta| < pi/2: min and max are inclusive in
FMI, so they cannot say that), where it is refused naming the variable.
"""

from __future__ import annotations

import math
import re

from fmi_harness import ERROR, OK

EXPECTED_BOUNDED = ({"m", "W", "B", "h_max", "eta0.theta"}
                    | {f"I_o[{i},{i}]" for i in (1, 2, 3)}
                    | {f"{d}[{i}]" for d in ("D_0", "D_U", "D_Q") for i in range(1, 7)})
STRICT = {("m", "min"), ("eta0.theta", "min"), ("eta0.theta", "max")}


def bounds(slave) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for v in slave.md.modelVariables:
        for side in ("min", "max"):
            value = getattr(v, side, None)
            if value is not None and v.type in ("Real", "Float64"):
                out.setdefault(v.name, {})[side] = float(value)
    return out


def exit_with(make, name: str, value: float) -> tuple[int, int, list[str]]:
    slave = make(f"{name}={value}")
    assert slave.instantiate()
    slave.setup(0.0, None)
    assert slave.enter_init() == OK
    set_status = slave.set_real([name], [value])
    n = len(slave.log)
    return set_status, slave.exit_init(), slave.messages_since(n)


def test_declared_bounds_are_the_documented_ones(make_any_slave) -> None:
    declared = bounds(make_any_slave("bounds"))
    assert set(declared) == EXPECTED_BOUNDED
    assert declared["h_max"] == {"min": 1e-6, "max": 0.1}  # the step limits
    assert declared["eta0.theta"] == {"min": -math.pi / 2, "max": math.pi / 2}
    assert all(b == {"min": 0.0} for n, b in declared.items() if n not in ("h_max", "eta0.theta"))


def test_every_declared_bound_is_enforced(make_any_slave) -> None:
    declared = bounds(make_any_slave("bounds"))
    checked = 0
    for name, sides in sorted(declared.items()):
        named = re.compile(rf"(?<![\w.\[]){re.escape(name)}(?![\w\[])")
        for side, bound in sides.items():
            outside = math.nextafter(bound, -math.inf if side == "min" else math.inf)
            set_status, status, messages = exit_with(make_any_slave, name, outside)
            assert set_status == OK, f"{name} = {outside!r}: refused when set"
            assert status == ERROR, f"{name} = {outside!r} (outside {side} {bound}) accepted"
            assert any(named.search(m) for m in messages), (name, messages)
            _, status, messages = exit_with(make_any_slave, name, bound)
            if (name, side) in STRICT:
                assert status == ERROR and any(named.search(m) for m in messages), (name, side)
            else:
                assert status == OK, f"{name} = {bound!r} (its {side}) refused: {messages}"
            checked += 1
    assert checked == 28  # 24 minima of 0, two sides of h_max and of eta0.theta
