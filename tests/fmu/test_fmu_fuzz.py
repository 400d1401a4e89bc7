"""Seeded fuzz of both FMUs (fuzz_probe.py): random FMI call sequences with hostile arguments.

Each version runs in its own subprocess with a timeout, so a crash or a hang fails the test
without taking pytest down. The probe's own checks (status OK or Error only, refused calls leave
the serialized state unchanged, accepted steps are reproducible on a shadow instance from the
state before the step and give finite outputs, accepted sets read back) must all hold; the
counts are printed (pytest -s) and must show that every kind of call was both accepted and
refused at least once, so the fuzz really reaches Step Mode, and that instances were freed and
called through their freed handles (refused every time). ``test_native.py`` runs the same probe
under AddressSanitizer.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

PROBE = Path(__file__).with_name("fuzz_probe.py")
SEED = {"2.0": 20260, "3.0": 30260}
N_CASES, N_CALLS = 120, 60


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_fuzzed_call_sequences_hold_the_contract(version, fmu_dir, fmu3_dir):
    unzipped = fmu_dir if version == "2.0" else fmu3_dir
    proc = subprocess.run(
        [sys.executable, str(PROBE), str(unzipped), version, str(SEED[version]), str(N_CASES),
         str(N_CALLS)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"fuzz probe died ({proc.returncode}):\n{proc.stderr[-4000:]}"
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    print(json.dumps(result, indent=1))
    assert_contract_held(result)


def assert_contract_held(result: dict, n_cases: int = N_CASES) -> None:
    """The probe's checks all held, and it reached every kind of call, accepted and refused."""
    assert result["n_failures"] == 0, result["failures"]
    assert result["cases"] == n_cases and result["calls"] > n_cases * N_CALLS // 2
    outcomes = result["outcomes"]
    for kind in ("set", "step", "enter", "exit", "terminate"):
        assert outcomes.get(f"{kind}:OK", 0) > 0 and outcomes.get(f"{kind}:Error", 0) > 0, kind
    assert outcomes.get("step:OK", 0) >= 200, "too few accepted steps to check consistency"
    assert outcomes.get("blob:Error", 0) > 0 and outcomes.get("state:OK", 0) > 0
    assert outcomes.get("free:OK", 0) > 0 and outcomes.get("stale:Error", 0) > 20
    assert outcomes.get("stale:OK", 0) == 0
