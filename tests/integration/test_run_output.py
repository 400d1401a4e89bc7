"""What ``run`` and ``replay`` print (issue 18, item 8): the FMU used (path and FMI version),
the run's whole duration for an ``--every K`` file, and ``--verify``'s words for such files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosim import fmu_path

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "results" / "scenarios" / "triangle_pd.toml"


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True,
                          text=True, timeout=300, env=dict(os.environ, PYTHONPATH=str(ROOT)))


@pytest.mark.parametrize(("fmu", "every", "duration"), [("2.0", 10, "12.37"), ("3.0", 7, "3.01"),
                                                         ("2.0", 1, "2.5")])
def test_summaries_name_the_fmu_and_the_whole_duration(
        tmp_path: Path, fmu: str, every: int, duration: str) -> None:
    out = tmp_path / "run.mcap"
    r = cli("run", str(SCENARIO), "--fmu", fmu, "--every", str(every), "--duration", duration,
            "--out", str(out))
    assert r.returncode == 0, r.stderr
    want_fmu = f"fmu: {fmu_path(fmu)} (FMI {fmu})"
    assert want_fmu in r.stdout.splitlines()
    assert f"duration: {float(duration):.2f} s" in r.stdout
    r = cli("replay", str(out))
    assert r.returncode == 0 and want_fmu in r.stdout.splitlines()
    assert f"duration: {float(duration):.2f} s" in r.stdout  # not the last kept sample's time
    if every > 1:
        r = cli("replay", str(out), "--verify")
        assert r.returncode == 2 and "--every" in r.stderr and "cannot verify" in r.stderr
