"""The controller and the mission keep the plant's contract on handles and under the fuzz.

Each runs the plant tests' probes (``tests/fmu/bad_call_probe.py``, ``fuzz_probe.py``), which take
the variable names from the model description, in a subprocess on the extracted archive of
either FMI version:

- every kind of call through a freed handle, through handles that never were one (a heap
  address, an unmapped one, an odd number the registry has not reached, a live handle + 1) and a
  second free: Error, no log line, the live instance untouched; a stale handle never reaches an
  instance made after the free, and the new instance never gets the freed handle;
- the seeded fuzz (120 cases of 60 calls, hostile Reals, Integers and Strings, frees and stale
  calls): status only OK or Error, a refused call leaves the serialized state unchanged, an
  accepted step is reproduced by a shadow instance restored to the state before it and gives
  finite outputs, accepted sets read back.

``tests/fmu/test_native.py`` runs the same probes on the sanitized binaries of all three models.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from fmi_harness import ERROR

FMU_TESTS = Path(__file__).resolve().parents[1] / "fmu"
SEED = {("controller", "2.0"): 21260, ("controller", "3.0"): 31260,
        ("mission", "2.0"): 22260, ("mission", "3.0"): 32260}
N_CASES, N_CALLS = 120, 60


def probe(script: str, *args: str, timeout: float = 180) -> dict:
    proc = subprocess.run([sys.executable, str(FMU_TESTS / script), *args], capture_output=True,
                          text=True, timeout=timeout, cwd=str(FMU_TESTS))
    assert proc.returncode == 0, f"{script} {args} died ({proc.returncode}):\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("which", ["controller", "mission"])
def test_freed_and_foreign_handles_are_refused_silently(extracted, version, which) -> None:
    folder = str(extracted(which, version))
    for case in ("use_after_free", "foreign_handles", "stale_handle_with_new_instance"):
        result = probe("bad_call_probe.py", folder, case)
        not_refused = {k: v for k, v in result["statuses"].items() if v != ERROR}
        assert not not_refused, f"{case}: not refused: {not_refused}"
        assert result["log_after_free"] == [], f"{case}: logged through a dead handle"
        if case == "foreign_handles":
            assert result["live_unchanged"] and result["live_steps"], result
        if case == "stale_handle_with_new_instance":
            assert result["same_handle"] is False, "a freed handle was handed out again"
            assert result["new_instance_ok"], result["new_instance_log"]
            assert result["new_instance_equal"], "the stale calls changed the new instance"


@pytest.mark.parametrize("which", ["controller", "mission"])
def test_fuzzed_call_sequences_hold_the_contract(extracted, version, which) -> None:
    result = probe("fuzz_probe.py", str(extracted(which, version)), version,
                   str(SEED[which, version]), str(N_CASES), str(N_CALLS))
    print(json.dumps(result, indent=1))
    assert result["n_failures"] == 0, result["failures"]
    assert result["cases"] == N_CASES and result["calls"] > N_CASES * N_CALLS // 2
    outcomes = result["outcomes"]
    for kind in ("set", "step", "enter", "exit", "terminate", "typed"):
        assert outcomes.get(f"{kind}:OK", 0) > 0 and outcomes.get(f"{kind}:Error", 0) > 0, kind
    assert outcomes.get("step:OK", 0) >= 200, "too few accepted steps to check consistency"
    assert outcomes.get("blob:Error", 0) > 0 and outcomes.get("state:OK", 0) > 0
    assert outcomes.get("free:OK", 0) > 0 and outcomes.get("stale:Error", 0) > 20
    assert outcomes.get("stale:OK", 0) == 0
