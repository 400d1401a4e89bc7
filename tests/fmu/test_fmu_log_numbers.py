"""Numbers in the FMUs' log messages: the shortest form that reads back as the same double.

Runs once per FMI version (fixture ``make_any_slave``, through fmpy). Each case provokes a
refusal whose message holds round numbers (stopTime = 50 s, h = 20 s, m = -50 kg ...) or
accumulated ones (t = 0.09999999999999999 s, a diverging step's sub-step time) and checks:

- the message says what std::to_chars would write: "50", "20", "1e-06" (never "5e+01", "2e+01",
  or a rounded "0.1" for 0.09999999999999999);
- every number of every message is in that form: each token is compared with an independent
  oracle built from Python's own shortest repr (``log_numbers.shortest``), and reads back as the
  double it stands for. Plain integer tokens (counts, value references, indices) are printed as
  integers and only have to be digits.
"""

from __future__ import annotations

import re

from fmi_harness import ERROR, OK
from log_numbers import non_integer_numbers_checked, shortest


def test_oracle_matches_known_forms() -> None:
    cases = {50.0: "50", 20.0: "20", 1e-6: "1e-06", 1e5: "1e+05", 3600.0: "3600",
             0.1 + 0.2: "0.30000000000000004", -0.0: "-0", 0.001: "0.001", 5e-324: "5e-324",
             6.2035041097220661e+19: "62035041097220661248", 1.7976931348623157e308:
             "1.7976931348623157e+308", 123456.7: "123456.7"}
    for x, text in cases.items():
        assert shortest(x) == text, (x, shortest(x), text)


def _refusals(slave) -> list[tuple[str, int, list[str]]]:
    """Provoke the refusals; (case, status, messages) each."""
    out = []

    def case(name: str, call) -> None:
        n = len(slave.log)
        status = call()
        out.append((name, status, slave.messages_since(n)))

    slave.initialize({"tau.X": 300.0}, start=0.0, stop=50.0)
    t = 0.0
    for _ in range(10):  # the FMU time becomes 0.09999999999999999, as an importer sums it
        assert slave.do_step(t, 0.01) == OK
        t += 0.01
    case("beyond_stop", lambda: slave.do_step(t, 60.0))
    case("largest_step", lambda: slave.do_step(t, 4000.0))
    case("wrong_point", lambda: slave.do_step(20.0, 0.01))
    case("diverging", lambda: (slave.set_real(["tau.X"], [1e12]), slave.do_step(t, 0.05))[1])
    slave.set_real(["tau.X"], [0.0])

    fresh = type(slave)(slave.unzip_dir, instance_name="limits")
    try:
        fresh.initialize({"h_max": 1e-6})
        case_status = fresh.do_step(0.0, 20.0)
        out.append(("substeps", case_status, fresh.messages_since(0)))
    finally:
        fresh.free()

    for name, values in (("mass", {"m": -50.0}), ("weight", {"W": -20.0}),
                         ("h_max", {"h_max": 0.5}), ("theta", {"eta0.theta": 2.0})):
        other = type(slave)(slave.unzip_dir, instance_name=name)
        try:
            assert other.instantiate()
            other.setup(0.0, None)
            other.enter_init()
            other.set(values)
            out.append((name, other.exit_init(), other.messages_since(0)))
        finally:
            other.free()

    other = type(slave)(slave.unzip_dir, instance_name="experiment")
    try:
        assert other.instantiate()
        if getattr(other, "fmi_version", "2.0") == "3.0":
            other.setup(50.0, 20.0)
            status = other.enter_init()
        else:
            status = other.setup(50.0, 20.0)
        out.append(("stop_before_start", status, other.messages_since(0)))
    finally:
        other.free()
    return out


EXPECTED = {
    "beyond_stop": ["the step would end at 60.1 s", "beyond stopTime = 50 s"],
    "largest_step": ["h = 4000 s exceeds the largest step of 3600 s"],
    "wrong_point": ["currentCommunicationPoint = 20 s", "FMU time 0.09999999999999999 s",
                    "(tolerance 1e-09 s)"],
    "diverging": ["(|nu_i| > 1000); step rolled back"],
    "substeps": ["h = 20 s needs 20000000 sub-steps of h_max = 1e-06 s",
                 "more than the limit of 1000000 per call"],
    "mass": ["m = -50 kg must be > 0"],
    "weight": ["W = -20 N must be >= 0"],
    "h_max": ["h_max = 0.5 s lies outside the sub-step limits [1e-06, 0.1] s"],
    "theta": ["eta0.theta = 2 rad"],
    "stop_before_start": ["stopTime = 20 is before startTime = 50"],
}


def test_log_numbers_are_shortest_round_trip(make_any_slave) -> None:
    slave = make_any_slave("numbers")
    results = _refusals(slave)
    assert {name for name, _, _ in results} == set(EXPECTED)
    checked = 0
    for name, status, messages in results:
        assert status == ERROR, (name, status, messages)
        text = " | ".join(messages)
        for part in EXPECTED[name]:
            assert part in text, f"{name}: {part!r} not in {text!r}"
        checked += non_integer_numbers_checked(name, text)
    assert checked >= 6, "too few non-integer numbers were checked"
    diverging = " ".join(next(m for n, _, m in results if n == "diverging"))
    t_sub = float(re.search(r"at t = (\S+) s", diverging).group(1))
    assert t_sub == 0.09999999999999999 + 1.0 * 0.05 / 5.0  # the sub-step time, exactly
