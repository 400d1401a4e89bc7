"""Recordings of real runs (CLI and Python API, completed and failed) pass both MCAP readers.

The recorder's own tests use synthetic runs; here the master's actual channels, events and
Foxglove topics go through the TypeScript reference reader (@mcap/core) and the Python
``mcap`` reader, with CRCs validated and log_time = publish_time = the message's timestamp.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap_checks import read_with_node, read_with_python_mcap

from cosim.paper import make_scenario
from cosim.recording import read_run
from cosim.run import build_controller, run_scenario

ROOT = Path(__file__).resolve().parents[2]


class _BreaksThePlant:
    """PD until t_bad, then a force no vehicle survives (the FMU rolls the step back)."""

    def __init__(self, inner, t_bad: float) -> None:
        self.inner, self.t_bad = inner, t_bad

    def reset(self) -> None:
        self.inner.reset()

    def step(self, t, *args):
        tau = self.inner.step(t, *args)
        return np.full(6, 1e12) if t >= self.t_bad else tau

    def diagnostics(self):
        return self.inner.diagnostics()


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory, fmu_file: Path) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("real")
    completed = out / "completed.mcap"
    proc = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run",
         str(ROOT / "results/scenarios/3d_adaptive.toml"), "--out", str(completed),
         "--duration", "30"],
        capture_output=True, text=True, timeout=300, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    scenario = make_scenario("triangle", "rounded", "pd", duration=10.0)
    bad = _BreaksThePlant(build_controller(scenario.controller), t_bad=4.0)
    failed = out / "failed.mcap"
    assert run_scenario(scenario, out=failed, controller=bad).status == "failed"
    return {"completed": completed, "failed": failed}


@pytest.mark.parametrize("which", ["completed", "failed"])
def test_real_run_reads_the_same_in_both_readers(recordings: dict[str, Path], which: str) -> None:
    path = recordings[which]
    back = read_run(path, recover=False)
    assert back.status == which
    n = len(back.t)
    py = read_with_python_mcap(path)
    counts, stats, schemas = py.counts, py.statistics, py.schemas
    assert counts == stats
    assert set(py.attachments) == {"scenario.toml", "modelDescription.xml"}
    for topic in back.signals:  # one message per sample on every signal topic
        assert counts[topic] == n, topic
    assert counts["/tf"] > 2 * (n // 3)  # ned -> auv and world -> auv_level at ~30 Hz
    assert counts["/auv/planned_path"] >= 1 and counts["/auv/hull"] >= 1
    assert counts["/log"] == len(back.events)
    if which == "failed":
        assert any(e.level == "error" for e in back.events)
        assert n == 401  # samples 0..400: the last one carries the refused control
    else:
        assert n == 3001 and back.signals["/controller/fnn"][-1, 0] >= 1  # rules were grown
    js = read_with_node(path)
    for side in ("indexed", "stream"):
        assert js[side]["counts"] == counts, side
        assert js[side]["timesOk"] is True and js[side]["badTimes"] == 0, side
        assert js[side]["schemas"] == schemas, side
        assert set(js[side]["attachments"]) == {"scenario.toml", "modelDescription.xml"}
    assert js["indexed"]["statistics"] == stats
    assert js["stream"]["done"] is True and js["stream"]["footer"] is True
