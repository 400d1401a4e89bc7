"""A viewer that seeks sees every frame (issue 18, item 11).

Lichtblick backfills only the last message of each topic at or before the time it seeks
to (or opens at with ``&time=``). Each transform therefore has a topic of its own, and at
any time t the last transform message of each topic together must give every parent ->
child pair the file holds. Checked the way the viewer reads: with the ``mcap`` library's
indexed reader, at seeded random times, on a real run's file. The live server publishes
the same three topics (``tests/integration/test_live.py`` counts them through a protocol
client) and re-sends ``/tf_static`` to a viewer that subscribes late.
"""

from __future__ import annotations

import bisect
import random
from pathlib import Path

import pytest
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from mcap.reader import make_reader

from cosim.channels import TF_TOPICS
from cosim.recording import McapRecorder
from cosim.run import run_scenario
from cosim.scenario import scenario_from_dict

SCENARIO = {"name": "seek", "h": 0.01, "duration": 12.0,
            "trajectory": {"kind": "triangle", "geometry": {"side": 600.0}},
            "controller": {"kind": "pd"}}
PAIRS = {("world", "ned"), ("ned", "auv"), ("world", "auv_level")}


@pytest.fixture(scope="module", params=[30.0, 1.5], ids=["tf30", "tf1.5"])
def recording(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("seek") / "run.mcap"
    run_scenario(scenario_from_dict(SCENARIO), recorders=[
        McapRecorder(out, chunk_size=1 << 15, tf_rate_hz=request.param)])
    return out


def _transform_messages(path: Path) -> dict[str, list[tuple[int, tuple[str, str]]]]:
    """(log time, (parent, child)) of every FrameTransform message, by topic, in time order."""
    out: dict[str, list[tuple[int, tuple[str, str]]]] = {}
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        topics = [c.topic for c in summary.channels.values()
                  if summary.schemas[c.schema_id].name == "foxglove.FrameTransform"]
        for _schema, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
            m = FrameTransform.FromString(message.data)
            out.setdefault(channel.topic, []).append(
                (message.log_time, (m.parent_frame_id, m.child_frame_id)))
    return out


def test_the_last_transform_of_each_topic_gives_every_frame(recording: Path) -> None:
    by_topic = _transform_messages(recording)
    assert set(by_topic) == set(TF_TOPICS)
    file_pairs = {pair for msgs in by_topic.values() for _, pair in msgs}
    assert file_pairs == PAIRS
    for topic, msgs in by_topic.items():  # one pair per topic: its last message is that pair
        assert len({pair for _, pair in msgs}) == 1, topic
    t_first = max(msgs[0][0] for msgs in by_topic.values())  # all frames exist from here
    t_last = max(msgs[-1][0] for msgs in by_topic.values())
    rng = random.Random(11)
    for t in [t_first, t_last] + [rng.randint(t_first, t_last) for _ in range(300)]:
        seen = set()
        for msgs in by_topic.values():
            i = bisect.bisect_right([lt for lt, _ in msgs], t) - 1
            assert i >= 0
            seen.add(msgs[i][1])
        assert seen == PAIRS, t


def test_every_frame_exists_from_the_first_sample(recording: Path) -> None:
    by_topic = _transform_messages(recording)
    starts = {msgs[0][0] for msgs in by_topic.values()}
    assert len(starts) == 1  # all three at t0


def test_the_transform_count_of_a_low_rate_file(recording: Path) -> None:
    """``--tf-rate 1.5``: (2 x 1.49 + 1) transform messages per simulated second, so the
    2251 s of the longest paper run hold 8,970, within Lichtblick's default preload of
    10,000 (README: Recordings and viewers)."""
    by_topic = _transform_messages(recording)
    n_samples = int(SCENARIO["duration"] / SCENARIO["h"]) + 1
    every = len(by_topic["/tf"])
    assert every in (-(-n_samples // 3), -(-n_samples // 67))  # 30 Hz or 1.5 Hz at h = 0.01
    if every == -(-n_samples // 67):
        per_s = (2 * len(by_topic["/tf"]) + len(by_topic["/tf_static"])) / SCENARIO["duration"]
        assert per_s * 2251 < 10_000
