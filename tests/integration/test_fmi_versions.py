"""A whole ``auv-cosim run`` of the adaptive controller with either FMU (``--fmu 2.0`` / ``3.0``):
the same metrics, the same recorded signals bit for bit, and the recording says which FMU ran.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_cli import cli

from cosim.recording import read_run

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "results" / "scenarios" / "triangle_adaptive.toml"


@pytest.fixture(scope="module")
def runs(tmp_path_factory, fmu_file: Path) -> dict[str, tuple[str, Path]]:
    d = tmp_path_factory.mktemp("fmi_versions")
    out: dict[str, tuple[str, Path]] = {}
    for version in ("2.0", "3.0"):
        mcap = d / f"run_{version}.mcap"
        r = cli("run", str(SCENARIO), "--out", str(mcap), "--duration", "40", "--fmu", version)
        assert r.returncode == 0, r.stderr
        out[version] = (r.stdout, mcap)
    return out


def test_same_metrics_and_signals_with_either_fmu(runs) -> None:
    (stdout2, mcap2), (stdout3, mcap3) = runs["2.0"], runs["3.0"]
    def summary(stdout: str) -> list[str]:  # the summary but the FMU line and the file name
        return [line for line in stdout.splitlines() if not line.startswith(("recording:",
                                                                              "fmu:"))]

    assert summary(stdout2) == summary(stdout3)
    assert "(FMI 2.0)" in stdout2 and "(FMI 3.0)" in stdout3  # the summary names the FMU
    assert "status: completed" in stdout2
    d2, d3 = read_run(mcap2), read_run(mcap3)
    assert d2.status == d3.status == "completed" and d2.t.size == 4001
    assert np.array_equal(d2.t, d3.t)
    assert d2.fields == d3.fields and set(d2.signals) == set(d3.signals)
    for topic in d2.signals:
        assert np.array_equal(d2.signals[topic], d3.signals[topic], equal_nan=True), topic
    assert d2.column("/controller/fnn", "n_rules")[-1] > 0


def test_the_recording_names_the_fmu(runs) -> None:
    m2, m3 = read_run(runs["2.0"][1]).metadata["fmu"], read_run(runs["3.0"][1]).metadata["fmu"]
    assert (m2["fmi_version"], m2["file"]) == ("2.0", "AUV6DOF.fmu")
    assert (m3["fmi_version"], m3["file"]) == ("3.0", "AUV6DOF-fmi3.fmu")
    assert m2["guid"] != m3["guid"]


def test_replay_verify_uses_the_recorded_fmi_version(runs) -> None:
    r = cli("replay", str(runs["3.0"][1]), "--verify")
    assert r.returncode == 0, r.stderr
    assert "verify:" in r.stdout
    assert "differs from the one the run was recorded with" not in r.stdout


def test_a_missing_fmu_file_exits_2(tmp_path: Path) -> None:
    r = cli("run", str(SCENARIO), "--duration", "1", "--fmu", str(tmp_path / "nope.fmu"))
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "--fmu" in r.stderr
