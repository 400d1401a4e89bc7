"""Run one bad-call case against the plant FMU and print the observations as one JSON line.

Usage: ``python bad_call_probe.py UNZIPPED_FMU_DIR CASE``. Run in a subprocess by
``test_fmu_bad_calls.py`` so that a crash of the FMU is seen as a dead process, not a dead test
session. Every case builds the situation, makes the bad call, records the returned fmi2Status and
the log records, and checks that the instance is unchanged: its serialized FMU state, outputs and
time equal those before the call, and the next good step equals that of a twin instance that never
saw the bad call (bit for bit). The handle cases (``use_after_free``, ``foreign_handles``,
``stale_handle_with_new_instance``) run on any FMU of the project, of either version: calls
through a freed handle and through handles that never were one, a second free, and a new
instance made in between that the stale handle must not reach.
"""

from __future__ import annotations

import ctypes
import json
import math
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fmi3_harness import Slave3
from fmi_harness import INPUTS, OK, OUTPUTS, Roles, Slave

UNZIP_DIR = ""
CASES: dict[str, Callable[[], dict[str, Any]]] = {}
TAU_GOOD = [300.0, -150.0, 80.0, 20.0, -100.0, 600.0]


def case(fn: Callable[[], dict[str, Any]]) -> Callable[[], dict[str, Any]]:
    CASES[fn.__name__] = fn
    return fn


def records(slave: Slave, start: int) -> list[dict[str, Any]]:
    return [{"status": r.status, "category": r.category, "message": r.message}
            for r in slave.log[start:]]


def fingerprint(slave: Slave) -> dict[str, Any]:
    """What can be read of the instance without changing it (None where the state forbids it)."""
    out: dict[str, Any] = {}
    try:
        out["state"] = slave.snapshot().hex()
    except RuntimeError:
        out["state"] = None
    status, values = slave.get_real_status(OUTPUTS + INPUTS)
    out["values"] = values.tolist() if status == OK else None
    status, t = slave.last_successful_time()
    out["time"] = t if status == OK else None
    return out


def stepped(name: str, n: int = 10, h: float = 0.05, stop: float | None = None,
            logging_on: bool = True) -> tuple[Slave, float]:
    """An initialized default-vehicle instance after n steps with some tau and current."""
    slave = Slave(UNZIP_DIR, name)
    if not slave.instantiate(logging_on=logging_on):
        raise RuntimeError("instantiate failed")
    for status in (slave.setup(0.0, stop), slave.enter_init(),
                   slave.set({"eta0.z": 2.0, "nu0.u": 1.0}), slave.exit_init()):
        if status != OK:
            raise RuntimeError(f"initialization failed: {slave.log}")
    t = 0.0
    for _ in range(n):
        slave.set_inputs(TAU_GOOD, 0.3, 0.5)
        if slave.do_step(t, h) != OK:
            raise RuntimeError(f"doStep failed: {slave.log}")
        t += h
    return slave, t


def bad_call(slave: Slave, call: Callable[[], int], twin: Slave | None = None,
             t: float | None = None, h: float = 0.05) -> dict[str, Any]:
    """Make the bad call; compare the instance before/after and, with a twin, the next step."""
    before = fingerprint(slave)
    n = len(slave.log)
    status = call()
    result: dict[str, Any] = {"status": status, "log": records(slave, n)}
    after = fingerprint(slave)
    result["unchanged"] = before == after
    result["diff"] = [k for k in before if before[k] != after[k]]
    if twin is not None and t is not None:
        good = []
        for s in (slave, twin):
            s.set_inputs(TAU_GOOD, 0.3, 0.5)
            good.append((s.do_step(t, h), s.outputs().tolist()))
        result["next_step_status"] = good[0][0]
        result["next_step_equal"] = good[0] == good[1]
    return result


# ----------------------------------------------------------------------------- inputs


@case
def nan_input() -> dict[str, Any]:
    slave, t = stepped("nan")
    twin, _ = stepped("nan_twin")
    slave.set_inputs(TAU_GOOD, 0.3, 0.5)
    twin.set_inputs(TAU_GOOD, 0.3, 0.5)
    return bad_call(slave, lambda: slave.set_real(["tau.X", "tau.Y"], [5.0, math.nan]), twin, t)


@case
def inf_input() -> dict[str, Any]:
    slave, t = stepped("inf")
    twin, _ = stepped("inf_twin")
    slave.set_inputs(TAU_GOOD, 0.3, 0.5)
    twin.set_inputs(TAU_GOOD, 0.3, 0.5)
    return bad_call(slave, lambda: slave.set_real(["tau.N", "current.speed"], [1.0, math.inf]),
                    twin, t)


@case
def nan_input_logging_off() -> dict[str, Any]:
    slave, t = stepped("nan_quiet", logging_on=False)
    return bad_call(slave, lambda: slave.set_real(["tau.Z"], [-math.inf]))


@case
def nan_parameter_in_initialization() -> dict[str, Any]:
    slave = Slave(UNZIP_DIR, "nan_param")
    slave.instantiate()
    slave.setup()
    slave.enter_init()
    out = bad_call(slave, lambda: slave.set_real(["D_U[3]"], [math.nan]))
    out["exit_status"] = slave.exit_init()
    return out


@case
def unknown_value_reference_set() -> dict[str, Any]:
    slave, t = stepped("unknown_vr")
    twin, _ = stepped("unknown_vr_twin")
    return bad_call(slave, lambda: slave.set_real([slave.vr["tau.X"], 987654], [7.0, 1.0]),
                    twin, t)


@case
def unknown_value_reference_get() -> dict[str, Any]:
    slave, t = stepped("unknown_vr_get")
    twin, _ = stepped("unknown_vr_get_twin")
    return bad_call(slave, lambda: slave.get_real_status([slave.vr["eta.x"], 987655])[0],
                    twin, t)


@case
def set_output() -> dict[str, Any]:
    slave, t = stepped("set_output")
    twin, _ = stepped("set_output_twin")
    return bad_call(slave, lambda: slave.set_real(["eta.x"], [100.0]), twin, t)


@case
def fixed_parameter_after_init() -> dict[str, Any]:
    slave, t = stepped("fixed_m")
    twin, _ = stepped("fixed_m_twin")
    return bad_call(slave, lambda: slave.set_real(["m"], [6000.0]), twin, t)


@case
def fixed_parameter_after_init_eta0() -> dict[str, Any]:
    slave, t = stepped("fixed_eta0")
    twin, _ = stepped("fixed_eta0_twin")
    return bad_call(slave, lambda: slave.set_real(["eta0.x"], [3.0]), twin, t)


@case
def fixed_boolean_after_init() -> dict[str, Any]:
    slave, t = stepped("fixed_munk")
    twin, _ = stepped("fixed_munk_twin")
    return bad_call(slave, lambda: slave.set_boolean(["munk"], [True]), twin, t)


# ----------------------------------------------------------------------------- call order


def fresh(name: str, upto: str) -> Slave:
    """An instance in state ``upto``: instantiated, initialization or terminated."""
    slave = Slave(UNZIP_DIR, name)
    slave.instantiate()
    if upto in ("initialization", "terminated"):
        slave.setup()
        slave.enter_init()
    if upto == "terminated":
        slave.exit_init()
        slave.do_step(0.0, 0.05)
        slave.terminate()
    return slave


@case
def do_step_before_init() -> dict[str, Any]:
    slave = fresh("order1", "instantiated")
    out = bad_call(slave, lambda: slave.do_step(0.0, 0.05))
    out["function"] = "fmi2DoStep"
    # Still usable: the whole initialization works afterwards.
    out["recovers"] = [slave.setup(), slave.enter_init(), slave.exit_init(),
                       slave.do_step(0.0, 0.05)]
    return out


@case
def exit_init_before_enter() -> dict[str, Any]:
    slave = fresh("order2", "instantiated")
    out = bad_call(slave, slave.exit_init)
    out["function"] = "fmi2ExitInitializationMode"
    out["recovers"] = [slave.setup(), slave.enter_init(), slave.exit_init()]
    return out


@case
def enter_init_twice() -> dict[str, Any]:
    slave = fresh("order3", "initialization")
    out = bad_call(slave, slave.enter_init)
    out["function"] = "fmi2EnterInitializationMode"
    out["recovers"] = [slave.exit_init(), slave.do_step(0.0, 0.05)]
    return out


@case
def do_step_in_initialization() -> dict[str, Any]:
    slave = fresh("order4", "initialization")
    out = bad_call(slave, lambda: slave.do_step(0.0, 0.05))
    out["function"] = "fmi2DoStep"
    out["recovers"] = [slave.exit_init(), slave.do_step(0.0, 0.05)]
    return out


@case
def setup_after_init() -> dict[str, Any]:
    slave, t = stepped("order5")
    twin, _ = stepped("order5_twin")
    out = bad_call(slave, lambda: slave.setup(0.0, 100.0), twin, t)
    out["function"] = "fmi2SetupExperiment"
    return out


@case
def enter_init_after_init() -> dict[str, Any]:
    slave, t = stepped("order6")
    twin, _ = stepped("order6_twin")
    out = bad_call(slave, slave.enter_init, twin, t)
    out["function"] = "fmi2EnterInitializationMode"
    return out


@case
def do_step_after_terminate() -> dict[str, Any]:
    slave = fresh("order7", "terminated")
    out = bad_call(slave, lambda: slave.do_step(0.05, 0.05))
    out["function"] = "fmi2DoStep"
    out["recovers"] = [slave.reset(), slave.setup(), slave.enter_init(), slave.exit_init(),
                       slave.do_step(0.0, 0.05)]
    return out


@case
def get_real_before_init() -> dict[str, Any]:
    slave = fresh("order8", "instantiated")
    out = bad_call(slave, lambda: slave.get_real_status(["eta.x"])[0])
    out["function"] = "fmi2GetReal"
    return out


# ----------------------------------------------------------------------------- doStep arguments


@case
def wrong_communication_point() -> dict[str, Any]:
    slave, t = stepped("commpoint", n=20)
    twin, _ = stepped("commpoint_twin", n=20)
    out = bad_call(slave, lambda: slave.do_step(t + 0.5, 0.05), twin, t)
    out["t_fmu"] = t
    out["t_c"] = t + 0.5
    return out


@case
def communication_point_drift_is_tolerated() -> dict[str, Any]:
    slave, t = stepped("drift", n=20)
    n = len(slave.log)
    # |t_c - t_FMU| = 5e-10 <= 1e-9 max(1 s, |t_FMU|): accepted (importers sum floats).
    status = slave.do_step(t + 5e-10, 0.05)
    return {"status": status, "log": records(slave, n)}


@case
def zero_step() -> dict[str, Any]:
    slave, t = stepped("h0")
    twin, _ = stepped("h0_twin")
    return bad_call(slave, lambda: slave.do_step(t, 0.0), twin, t)


@case
def negative_step() -> dict[str, Any]:
    slave, t = stepped("hneg")
    twin, _ = stepped("hneg_twin")
    return bad_call(slave, lambda: slave.do_step(t, -0.01), twin, t)


@case
def nan_step() -> dict[str, Any]:
    slave, t = stepped("hnan")
    twin, _ = stepped("hnan_twin")
    return bad_call(slave, lambda: slave.do_step(t, math.nan), twin, t)


@case
def step_beyond_stop_time() -> dict[str, Any]:
    slave, t = stepped("stop", n=9, h=0.1, stop=1.0)
    twin, _ = stepped("stop_twin", n=9, h=0.1, stop=1.0)
    out = bad_call(slave, lambda: slave.do_step(t, 0.2))
    n = len(slave.log)
    # A step ending at the stop time (up to float drift) is fine.
    out["to_stop_status"] = slave.do_step(t, 1.0 - t)
    out["to_stop_log"] = records(slave, n)
    twin.do_step(t, 1.0 - t)
    out["to_stop_equal"] = slave.outputs().tolist() == twin.outputs().tolist()
    return out


@case
def diverging_step() -> dict[str, Any]:
    slave, t = stepped("diverge", n=20)
    twin, _ = stepped("diverge_twin", n=20)
    slave.set_inputs(TAU_GOOD, 0.3, 0.5)
    inputs_before = slave.get_real(INPUTS).tolist()
    huge = [1e12, 0.0, 0.0, 0.0, 0.0, 0.0]
    slave.set_inputs(huge, 0.3, 0.5)
    out = bad_call(slave, lambda: slave.do_step(t, 0.05), twin, t)
    out["t_c"] = t
    out["inputs_before"] = inputs_before
    return out


# ----------------------------------------------------------------------------- parameters


def invalid_parameters(name: str, bad: dict[str, float], fix: dict[str, float]) -> dict[str, Any]:
    slave = Slave(UNZIP_DIR, name)
    slave.instantiate()
    slave.setup()
    slave.enter_init()
    set_status = slave.set(bad)
    out = bad_call(slave, slave.exit_init)
    out["set_status"] = set_status
    # The instance stayed in Initialization Mode: fix the value and leave it.
    out["fix_status"] = slave.set(fix)
    out["exit_after_fix"] = slave.exit_init()
    out["step_after_fix"] = slave.do_step(0.0, 0.05)
    return out


PARAMETER_CASES: dict[str, tuple[dict[str, float], dict[str, float]]] = {
    "non_spd_M": ({"M_A[1,1]": -6000.0}, {"M_A[1,1]": 579.9}),
    "asymmetric_M_A": ({"M_A[2,4]": -40.0}, {"M_A[2,4]": -48.5}),
    "asymmetric_I_o": ({"I_o[1,2]": 20.0}, {"I_o[1,2]": 13.58}),
    "zero_mass": ({"m": 0.0}, {"m": 5443.4}),
    "negative_mass": ({"m": -1.0}, {"m": 5443.4}),
    "negative_weight": ({"W": -1.0}, {"W": 53400.0}),
    "negative_D_0": ({"D_0[2]": -1.0}, {"D_0[2]": 288.0}),
    "negative_D_U": ({"D_U[5]": -1.0}, {"D_U[5]": 27498.0}),
    "negative_D_Q": ({"D_Q[6]": -1.0}, {"D_Q[6]": 3349.0}),
    "zero_h_max": ({"h_max": 0.0}, {"h_max": 0.01}),
    "negative_h_max": ({"h_max": -0.01}, {"h_max": 0.01}),
    "theta0_half_pi": ({"eta0.theta": math.pi / 2}, {"eta0.theta": 0.0}),
    "theta0_beyond": ({"eta0.theta": -1.6}, {"eta0.theta": 0.0}),
}

for _label, (_bad, _fix) in PARAMETER_CASES.items():
    CASES[f"param_{_label}"] = (lambda b=_bad, f=_fix, n=_label: invalid_parameters(n, b, f))


# ----------------------------------------------------------------------------- the rest


@case
def wrong_guid() -> dict[str, Any]:
    slave = Slave(UNZIP_DIR, "wrong_guid")
    guid = slave.md.guid
    inner = len(guid) - 2 if guid.endswith("}") else len(guid) - 1  # a hex digit, not a brace
    wrong = guid[:inner] + ("0" if guid[inner] != "0" else "1") + guid[inner + 1:]
    created = slave.instantiate(guid=wrong)
    out = {"created": created, "log": records(slave, 0), "wrong": wrong, "guid": guid}
    # printf directives in a string the FMU echoes must come out literally ('%' doubled by the
    # FMU before the importer's printf-style logger sees it; an undoubled "%s%n" would crash).
    nasty = Slave(UNZIP_DIR, "nasty_guid")
    out["nasty_guid"] = "{%s%n%s%d%%-0000}"
    out["nasty_created"] = nasty.instantiate(guid=out["nasty_guid"])
    out["nasty_log"] = records(nasty, 0)
    # The right GUID still works in the same process.
    good = Slave(UNZIP_DIR, "right_guid")
    out["right_created"] = good.instantiate()
    return out


UNSUPPORTED = ("fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives",
               "fmi2GetRealOutputDerivatives", "fmi2CancelStep", "fmi2GetStatus",
               "fmi2GetIntegerStatus", "fmi2GetStringStatus")

for _fn in UNSUPPORTED:
    def _unsupported(fn: str = _fn) -> dict[str, Any]:
        slave, t = stepped(f"u_{fn}")
        twin, _ = stepped(f"u_{fn}_twin")
        out = bad_call(slave, lambda: slave.call_unsupported(fn), twin, t)
        out["function"] = fn
        return out

    CASES[f"unsupported_{_fn}"] = _unsupported


# ----------------------------------------------------------------------------- freed handles
# These cases run on any FMU of the project, of either version (the plant, the controller, the
# mission): the version and the variable names are read from the unzipped FMU's XML.


def _slave_class() -> type:
    root = ET.parse(Path(UNZIP_DIR, "modelDescription.xml")).getroot()
    return Slave3 if root.get("fmiVersion", "").startswith("3") else Slave


def stale_calls(slave: Any, handle: Any) -> dict[str, Any]:
    """Every kind of call through a handle that is not live, then a second free.

    Returns each call's status and the log records made meanwhile (a freed instance's logger is
    gone: there must be none).
    """
    roles = Roles.of(slave.md)
    boolean: str | int = roles.booleans[0] if roles.booleans else 0  # a model without Booleans
    n = len(slave.log)
    live, slave.c = slave.c, handle
    try:
        statuses = {
            "set_real": slave.set_real([roles.some_real()], [1.0]),
            "set_boolean": slave.set_boolean([boolean], [True]),
            "get_real": slave.get_real_status([roles.real_outputs[0]])[0],
            "do_step": slave.do_step(0.0, 0.01),
            "enter_init": slave.enter_init(),
            "exit_init": slave.exit_init(),
            "terminate": slave.terminate(),
            "reset": slave.reset(),
            "get_state": slave.get_state()[0],
            "deserialize": slave.deserialize(bytes(200))[0],
        }
        if getattr(slave, "fmi_version", "2.0") == "2.0":
            statuses["setup"] = slave.setup(0.0, None)
            statuses["last_successful_time"] = slave.last_successful_time()[0]
        slave.free_instance()  # the second free
    finally:
        slave.c = live
    return {"statuses": statuses, "log_after_free": records(slave, n)}


def _some_input(slave: Any, value: float) -> dict[str, float]:
    """A value for the model's first Real input (none for a model without inputs)."""
    roles = Roles.of(slave.md)
    return {roles.real_inputs[0]: value} if roles.real_inputs else {}


def freed_after_a_step(name: str) -> tuple[Any, Any]:
    """An instance that stepped once and was freed (the library still loaded), and its handle."""
    slave = _slave_class()(UNZIP_DIR, name)
    slave.initialize(_some_input(slave, 300.0))
    assert slave.do_step(0.0, 0.05) == OK
    return slave, slave.free_instance()


@case
def use_after_free() -> dict[str, Any]:
    return stale_calls(*freed_after_a_step("freed"))


@case
def foreign_handles() -> dict[str, Any]:
    """Handles that were never an instance of this FMU: the address of a live buffer (memory a
    careless check would read), an unmapped address, an odd number the registry has not reached
    (its handles are odd), and a live instance's handle plus one. Each is refused like a freed
    one, silently, the live instance untouched."""
    slave = _slave_class()(UNZIP_DIR, "live")
    slave.initialize(_some_input(slave, 300.0))
    buffer = ctypes.create_string_buffer(4096)
    before = slave.snapshot()
    out: dict[str, Any] = {"statuses": {}, "log_after_free": []}
    for label, handle in (("heap buffer", ctypes.addressof(buffer)), ("unmapped", 16),
                          ("odd number", 2**41 + 1), ("live handle + 1", slave.c + 1)):
        result = stale_calls(slave, handle)
        out["statuses"].update({f"{label}: {k}": v for k, v in result["statuses"].items()})
        out["log_after_free"] += result["log_after_free"]
    out["live_unchanged"] = slave.snapshot() == before
    out["live_steps"] = slave.do_step(0.0, 0.05) == OK
    return out


@case
def stale_handle_with_new_instance() -> dict[str, Any]:
    """Free A, make B (the allocator would hand it A's memory), call and free through A."""
    a, stale = freed_after_a_step("a")
    cls = _slave_class()
    b, twin = cls(UNZIP_DIR, "b"), cls(UNZIP_DIR, "b_twin")
    for s in (b, twin):
        s.initialize(_some_input(s, 500.0))
    out = stale_calls(a, stale)
    out["same_handle"] = b.c == stale
    outputs = Roles.of(b.md).real_outputs
    steps = []
    for s in (b, twin):
        t, statuses = 0.0, []
        for _ in range(20):
            statuses.append(s.do_step(t, 0.05))
            t += 0.05
        status, values = s.get_real_status(outputs)
        steps.append((statuses + [status], values.tolist()))
    out["new_instance_ok"] = all(x == OK for x in steps[0][0])
    out["new_instance_equal"] = steps[0] == steps[1]
    out["new_instance_log"] = records(b, 0)
    return out


def main() -> None:
    global UNZIP_DIR
    UNZIP_DIR, name = sys.argv[1], sys.argv[2]
    result = CASES[name]()
    print(json.dumps(result, default=str))


if __name__ == "__main__":
    main()
