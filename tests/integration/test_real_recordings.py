"""Recordings of real runs (CLI and Python API, completed and failed) pass both MCAP readers.

The recorder's own tests use synthetic runs; here the master's actual channels, events and
Foxglove topics go through the TypeScript reference reader (@mcap/core) and the Python
``mcap`` reader, with CRCs validated and log_time = publish_time = the message's timestamp.
"""

from __future__ import annotations

import collections
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from test_mcap_js_reader import _node_reader

from cosim.master import run_scenario
from cosim.paper import make_scenario
from cosim.recording import read_run
from cosim.scenario import build_controller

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


def _python_reader(path: Path) -> tuple[dict[str, int], dict[str, int], dict[str, str]]:
    counts: collections.Counter[str] = collections.Counter()
    schemas: dict[str, str] = {}
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == ""
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            schemas[channel.topic] = schema.name
            stamped = decoded.entities[0] if channel.topic == "/auv/hull" else decoded
            ts = stamped.timestamp.seconds * 1_000_000_000 + stamped.timestamp.nanos
            assert message.log_time == message.publish_time == ts, channel.topic
        by_id = {c.id: c.topic for c in summary.channels.values()}
        stats = {by_id[c]: n for c, n in summary.statistics.channel_message_counts.items()}
    return dict(counts), stats, schemas


@pytest.mark.parametrize("which", ["completed", "failed"])
def test_real_run_reads_the_same_in_both_readers(recordings: dict[str, Path], which: str) -> None:
    path = recordings[which]
    back = read_run(path, recover=False)
    assert back.status == which
    n = len(back.t)
    counts, stats, schemas = _python_reader(path)
    assert counts == stats
    for topic in back.signals:  # one message per sample on every signal topic
        assert counts[topic] == n, topic
    assert counts["/tf"] > n and counts["/auv/planned_path"] >= 1 and counts["/auv/hull"] >= 1
    assert counts["/log"] == len(back.events)
    if which == "failed":
        assert any(e.level == "error" for e in back.events)
        assert n == 401  # samples 0..400: the last one carries the refused control
    else:
        assert n == 3001 and back.signals["/controller/fnn"][-1, 0] >= 1  # rules were grown
    js = _node_reader(path)
    for side in ("indexed", "stream"):
        assert js[side]["counts"] == counts, side
        assert js[side]["timesOk"] is True and js[side]["badTimes"] == 0, side
        assert js[side]["schemas"] == schemas, side
        assert set(js[side]["attachments"]) == {"scenario.toml", "modelDescription.xml"}
    assert js["indexed"]["statistics"] == stats
    assert js["stream"]["done"] is True and js["stream"]["footer"] is True
