"""The documented step limits (fmu_src/README.md, "Step limits"), on both FMUs.

The three calls that used to hang or silently do nothing (h = 1e9 s: 1e11 sub-steps; h = 1e308:
an overflowing sub-step count; h_max = 5e-324 or 1e-300) are refused with an error naming the
limit, and the instance is left as it was; steps at the limits themselves are accepted.
"""

from __future__ import annotations

import pytest
from fmi_harness import ERROR, OK, TAU

LARGEST_STEP = 3600.0
MAX_SUBSTEPS = 1_000_000


def _ready(make_any_slave, values=None, start: float = 0.0):
    slave = make_any_slave()
    slave.initialize({TAU[0]: 1000.0, **(values or {})}, start=start)
    return slave


@pytest.mark.parametrize("h", [1e9, 1e308, LARGEST_STEP * (1 + 1e-15), float("inf")])
def test_a_step_beyond_the_largest_is_refused_unchanged(make_any_slave, h):
    slave = _ready(make_any_slave)
    before = slave.snapshot()
    n = len(slave.log)
    assert slave.do_step(0.0, h) == ERROR
    message = slave.messages_since(n)[-1]
    assert "DoStep" in message
    assert ("exceeds the largest step of 3600 s" in message) or ("finite" in message), message
    assert slave.snapshot() == before
    assert slave.do_step(0.0, 0.01) == OK  # still usable, and the step acts (tau.X = 1000 N)
    assert slave.get_real(["nu.u"])[0] > 0.0


@pytest.mark.parametrize("h_max", [5e-324, 1e-300, 1e-7, 0.11, 1.5])
def test_h_max_outside_the_sub_step_limits_is_refused(make_any_slave, h_max):
    slave = make_any_slave()
    assert slave.instantiate()
    assert slave.setup(0.0) == OK and slave.enter_init() == OK
    assert slave.set({"h_max": h_max}) == OK  # checked with the other parameters at exit
    n = len(slave.log)
    assert slave.exit_init() == ERROR
    message = slave.messages_since(n)[-1]
    assert "h_max" in message and "outside the sub-step limits [1e-06, 0.1] s" in message, message
    # the instance stays in Initialization Mode: a valid h_max lets it go on
    assert slave.set({"h_max": 0.01}) == OK and slave.exit_init() == OK


def test_the_limits_themselves_are_accepted(make_any_slave):
    slave = _ready(make_any_slave, {"h_max": 1e-6})
    assert slave.do_step(0.0, 1.0) == OK  # exactly 1e6 sub-steps of 1e-6 s
    slave = _ready(make_any_slave, {"h_max": 0.1})
    assert slave.do_step(0.0, LARGEST_STEP) == OK  # 36000 sub-steps of 0.1 s
    assert slave.get_real(["eta.x"])[0] > 0.0


def test_more_sub_steps_than_the_limit_are_refused(make_any_slave):
    slave = _ready(make_any_slave, {"h_max": 1e-6})
    before = slave.snapshot()
    n = len(slave.log)
    assert slave.do_step(0.0, 1.01) == ERROR  # 1.01e6 sub-steps
    message = slave.messages_since(n)[-1]
    assert f"more than the limit of {MAX_SUBSTEPS} per call" in message, message
    assert slave.snapshot() == before


def test_a_step_too_small_to_advance_the_time_is_refused(make_any_slave):
    slave = _ready(make_any_slave, start=1000.0)
    before = slave.snapshot()
    n = len(slave.log)
    assert slave.do_step(1000.0, 1e-14) == ERROR
    assert "too small to advance the time" in slave.messages_since(n)[-1]
    assert slave.snapshot() == before
