"""The TypeScript reference reader (@mcap/core) reads our recordings like the Python side."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap_checks import read_with_node, run_node_reader

from cosim.observer import RunData
from cosim.recording import InMemoryRecorder, McapRecorder, read_run
from cosim.recording.synthetic import damage_chunk, drive, synthetic_run_info

N_STEPS = 250


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RunData]:
    path = tmp_path_factory.mktemp("js") / "run.mcap"
    mem = InMemoryRecorder()
    drive([mem, McapRecorder(path, chunk_size=32 * 1024)], synthetic_run_info(N_STEPS))
    return path, mem.data()


def test_typescript_reader_matches_python(recorded: tuple[Path, RunData]) -> None:
    path, live = recorded
    out = read_with_node(path)
    back = read_run(path)
    n = len(back.t)
    n_republish = -(-n // 100)
    expected = {topic: n for topic in back.signals}
    n_tf = -(-n // 3)  # ned -> auv and world -> auv_level at ~30 Hz (every 3rd sample)
    expected |= {"/tf": n_tf, "/tf_level": n_tf, "/tf_static": n_republish,
                 "/auv/hull": n_republish}
    expected["/auv/planned_path"] = 1
    expected["/log"] = len(back.events)
    non_finite = sum(int(np.count_nonzero(~np.isfinite(a))) for a in live.signals.values())
    assert non_finite > 0
    for side in ("indexed", "stream"):
        got = out[side]
        assert got["counts"] == expected, side
        assert got["timesOk"] is True and got["badTimes"] == 0, side
        assert got["nonFinite"] == non_finite, side  # NaN/Inf decoded as such
        assert got["schemas"]["/auv/state"] == "auv_cosim.State"
        for topic in ("/tf", "/tf_level", "/tf_static"):
            assert got["schemas"][topic] == "foxglove.FrameTransform"
        assert got["schemas"]["/auv/hull"] == "foxglove.SceneUpdate"
        assert got["schemas"]["/auv/planned_path"] == "foxglove.PosesInFrame"
        assert got["schemas"]["/log"] == "foxglove.Log"
        assert set(got["metadata"]) == set(live.metadata) | {"auv_cosim.run", "auv_cosim.summary"}
        assert got["attachments"] == ["scenario.toml", "modelDescription.xml"]
    assert out["indexed"]["profile"] == ""
    assert out["indexed"]["statistics"] == expected
    assert out["indexed"]["chunks"] > 1
    assert out["stream"]["done"] is True and out["stream"]["footer"] is True


def test_typescript_reader_validates_chunk_crcs(
    recorded: tuple[Path, RunData], tmp_path: Path
) -> None:
    path, _ = recorded
    bad = tmp_path / "damaged.mcap"
    damage_chunk(path, bad, 1)
    proc = run_node_reader(bad)
    assert proc.returncode != 0
    assert "CRC" in proc.stderr
