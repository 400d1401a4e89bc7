"""Every bad call of plant.md section 4: fmi2Error (not Fatal), a log line, the instance unchanged.

Each case runs in its own subprocess (``bad_call_probe.py``) so that a crash is a failed test with
the case's name, not a dead session; the probe reports the returned status, the log records
(captured through fmpy's logger callback) and whether the instance was left exactly as it was
(serialized FMU state, outputs, inputs and time before == after, and the next good step equals
that of a twin instance that never saw the bad call).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from bad_call_probe import PARAMETER_CASES, UNSUPPORTED
from fmi_harness import ERROR, OK

PROBE = Path(__file__).with_name("bad_call_probe.py")
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def run_probe(fmu_dir: Path, name: str) -> dict:
    proc = subprocess.run([sys.executable, str(PROBE), str(fmu_dir), name], capture_output=True,
                          text=True, timeout=60, cwd=str(PROBE.parent))
    assert proc.returncode == 0, (
        f"probe {name} died (exit {proc.returncode}):\n"
        f"{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def error_messages(result: dict) -> list[str]:
    return [r["message"] for r in result["log"] if r["status"] == ERROR]


def assert_refused(result: dict, *, twin: bool = True) -> list[str]:
    """The common part: fmi2Error, an error log line, nothing changed, the next step normal."""
    assert result["status"] == ERROR, f"status {result['status']} (3 = fmi2Error expected)"
    messages = error_messages(result)
    assert messages and all(m.strip() for m in messages), f"no error message: {result['log']}"
    assert result["unchanged"], f"the bad call changed {result['diff']}"
    if twin:
        assert result["next_step_status"] == OK
        assert result["next_step_equal"], "the next step differs from the twin's"
    return messages


def numbers_in(messages: list[str]) -> list[float]:
    return [float(x) for m in messages for x in NUMBER.findall(m)]


@pytest.mark.parametrize("case,name", [("nan_input", "tau.Y"), ("inf_input", "current.speed")])
def test_non_finite_input_is_refused_and_named(fmu_dir, case, name):
    messages = assert_refused(run_probe(fmu_dir, case))
    assert any(name in m for m in messages), messages


def test_non_finite_input_is_logged_even_with_logging_off(fmu_dir):
    result = run_probe(fmu_dir, "nan_input_logging_off")
    messages = assert_refused(result, twin=False)
    assert any("tau.Z" in m for m in messages), messages


def test_non_finite_parameter_is_refused_at_set(fmu_dir):
    result = run_probe(fmu_dir, "nan_parameter_in_initialization")
    messages = assert_refused(result, twin=False)
    assert any("D_U[3]" in m for m in messages), messages
    assert result["exit_status"] == OK  # nothing was applied, so the defaults are valid


@pytest.mark.parametrize("case,number", [("unknown_value_reference_set", "987654"),
                                         ("unknown_value_reference_get", "987655")])
def test_unknown_value_reference_is_named(fmu_dir, case, number):
    messages = assert_refused(run_probe(fmu_dir, case))
    assert any(number in m for m in messages), messages


def test_setting_an_output_is_refused(fmu_dir):
    messages = assert_refused(run_probe(fmu_dir, "set_output"))
    assert any("eta.x" in m for m in messages), messages


@pytest.mark.parametrize("case,name", [("fixed_parameter_after_init", "m"),
                                       ("fixed_parameter_after_init_eta0", "eta0.x"),
                                       ("fixed_boolean_after_init", "munk")])
def test_fixed_parameter_after_initialization_is_refused(fmu_dir, case, name):
    messages = assert_refused(run_probe(fmu_dir, case))
    pattern = re.compile(rf"(?<![\w.\[]){re.escape(name)}(?![\w\[])")
    assert any(pattern.search(m) for m in messages), messages


@pytest.mark.parametrize("case", ["do_step_before_init", "exit_init_before_enter",
                                  "enter_init_twice", "do_step_in_initialization",
                                  "setup_after_init", "enter_init_after_init",
                                  "do_step_after_terminate", "get_real_before_init"])
def test_call_out_of_order_names_function_and_state(fmu_dir, case):
    result = run_probe(fmu_dir, case)
    messages = assert_refused(result, twin="next_step_status" in result)
    fn = result["function"]
    assert any(fn in m and re.search(r"illegal call in state \S+", m) for m in messages), messages
    for status in result.get("recovers", []):
        assert status == OK, f"the instance did not recover: {result['recovers']}"


def test_wrong_communication_point_states_both_times(fmu_dir):
    result = run_probe(fmu_dir, "wrong_communication_point")
    messages = assert_refused(result)
    found = numbers_in(messages)
    for t in (result["t_fmu"], result["t_c"]):
        assert any(abs(x - t) <= 1e-6 * max(1.0, abs(t)) for x in found), (t, messages)


def test_float_drift_of_the_communication_point_is_accepted(fmu_dir):
    result = run_probe(fmu_dir, "communication_point_drift_is_tolerated")
    assert result["status"] == OK, result["log"]


@pytest.mark.parametrize("case", ["zero_step", "negative_step", "nan_step"])
def test_non_positive_step_size_is_refused(fmu_dir, case):
    assert_refused(run_probe(fmu_dir, case))


def test_step_beyond_stop_time_is_refused(fmu_dir):
    result = run_probe(fmu_dir, "step_beyond_stop_time")
    messages = assert_refused(result, twin=False)
    assert any("stop" in m.lower() for m in messages), messages
    assert result["to_stop_status"] == OK, result["to_stop_log"]
    assert result["to_stop_equal"]


def test_diverging_step_is_rolled_back(fmu_dir):
    result = run_probe(fmu_dir, "diverging_step")
    messages = assert_refused(result)
    rolled = [m for m in messages if "nu.u" in m]
    assert rolled, messages
    # The time of the failing sub-step: the first one, t_c + 0.01 (h = 0.05, h_max = 0.01).
    t_sub = result["t_c"] + 0.01
    assert any(abs(x - t_sub) < 1e-6 for x in numbers_in(rolled)), rolled
    assert any("roll" in m.lower() for m in rolled), rolled


@pytest.mark.parametrize("label", sorted(PARAMETER_CASES))
def test_invalid_parameters_are_named_at_exit_initialization(fmu_dir, label):
    result = run_probe(fmu_dir, f"param_{label}")
    assert result["set_status"] == OK  # finite values are accepted when set...
    messages = assert_refused(result, twin=False)  # ...and checked at ExitInitializationMode
    bad = PARAMETER_CASES[label][0]
    if label == "non_spd_M":
        assert any(re.search(r"positive.definite|SPD|Cholesky", m, re.I) for m in messages), \
            messages
    elif label.startswith("asymmetric"):
        (name,) = bad
        i, j = re.findall(r"\d", name)
        mirror = name.replace(f"[{i},{j}]", f"[{j},{i}]")
        assert any(name in m or mirror in m for m in messages), messages
    else:
        (name,) = bad
        pattern = re.compile(rf"(?<![\w.\[]){re.escape(name)}(?![\w\[])")
        assert any(pattern.search(m) for m in messages), messages
    assert result["fix_status"] == OK
    assert result["exit_after_fix"] == OK, "the instance must stay in Initialization Mode"
    assert result["step_after_fix"] == OK


def test_wrong_guid_is_refused_at_instantiate(fmu_dir):
    result = run_probe(fmu_dir, "wrong_guid")
    assert result["created"] is False
    messages = [r["message"] for r in result["log"]]
    assert any("guid" in m.lower() for m in messages), messages
    assert result["right_created"] is True
    assert result["nasty_created"] is False
    nasty = [r["message"] for r in result["nasty_log"]]
    assert any(result["nasty_guid"] in m for m in nasty), nasty


@pytest.mark.parametrize("fn", UNSUPPORTED)
def test_unsupported_functions_return_error(fmu_dir, fn):
    messages = assert_refused(run_probe(fmu_dir, f"unsupported_{fn}"))
    assert any(fn in m for m in messages), messages


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_calls_after_free_are_refused_without_a_log_line(version, fmu_dir, fmu3_dir):
    result = run_probe(fmu_dir if version == "2.0" else fmu3_dir, "use_after_free")
    not_refused = {k: v for k, v in result["statuses"].items() if v != ERROR}
    assert not not_refused, f"calls through a freed handle not refused: {not_refused}"
    assert result["log_after_free"] == [], "a freed instance logged (its logger is gone)"


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_foreign_handles_are_refused_without_a_log_line(version, fmu_dir, fmu3_dir):
    result = run_probe(fmu_dir if version == "2.0" else fmu3_dir, "foreign_handles")
    not_refused = {k: v for k, v in result["statuses"].items() if v != ERROR}
    assert not not_refused, f"calls through a foreign handle not refused: {not_refused}"
    assert result["log_after_free"] == []
    assert result["live_unchanged"] and result["live_steps"]


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_stale_handle_does_not_reach_a_new_instance(version, fmu_dir, fmu3_dir):
    result = run_probe(fmu_dir if version == "2.0" else fmu3_dir,
                       "stale_handle_with_new_instance")
    assert result["same_handle"] is False, "a freed handle was handed out again"
    not_refused = {k: v for k, v in result["statuses"].items() if v != ERROR}
    assert not not_refused, f"calls through the stale handle not refused: {not_refused}"
    assert result["log_after_free"] == []
    assert result["new_instance_ok"], result["new_instance_log"]
    assert result["new_instance_equal"], "the stale calls or second free changed the new instance"
