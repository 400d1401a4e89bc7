"""The live view, checked with clients of the Foxglove WebSocket protocol doing what a viewer does.

``ws_client.py`` (the ``websockets`` library) and Foxglove's own client library
(``@foxglove/ws-protocol``, ``tests/js/live_client.mjs``). The server's bounds (client
limit, slow clients, churn, invalid frames, origins, ``--host 0``) are in
``test_live_limits.py``.
"""

from __future__ import annotations

import collections
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect
from ws_client import Session, connect_with_retry, watch

from cosim.errors import LiveViewError
from cosim.live import LIVE_RATE_HZ, LiveRecorder, recorded_path, run_info_of, serve_recording
from cosim.live.notices import Notices
from cosim.observer import RunInfo
from cosim.recording import McapRecorder, read_run, scene
from cosim.recording.reader import read_run_record
from cosim.recording.synthetic import EPOCH_NS, drive, synthetic_run_info

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "results" / "scenarios" / "triangle_pd.toml"
SIGNALS = ("/auv/state", "/auv/reference", "/auv/control", "/auv/error", "/controller/fnn",
           "/environment/current")


def _watching(live: LiveRecorder, *, delay: float = 0.0, duration: float = 30.0):  # noqa: ANN202
    """Make ``live.start`` launch a protocol client (after ``delay`` s) on its port."""
    out: dict[str, Session] = {}
    real_start = live.start

    def start(info: RunInfo) -> None:
        real_start(info)
        url = f"ws://127.0.0.1:{live.port}"

        def client() -> None:
            time.sleep(delay)
            out["session"] = watch(url, duration=duration)

        t = threading.Thread(target=client, daemon=True)
        t.start()
        out_thread.append(t)
        time.sleep(0.3 if delay == 0 else 0)  # let the first client subscribe

    out_thread: list[threading.Thread] = []
    live.start = start  # type: ignore[method-assign]

    def result() -> Session:
        out_thread[0].join(timeout=60)
        return out["session"]

    return result


def _mcap_messages(path: Path) -> dict[str, dict[int, list[bytes]]]:
    """topic -> log time -> message bytes, read with the mcap library."""
    out: dict[str, dict[int, list[bytes]]] = collections.defaultdict(
        lambda: collections.defaultdict(list)
    )
    with path.open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            out[channel.topic][message.log_time].append(message.data)
    return out


@pytest.fixture(scope="module")
def live_and_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[Session, Path, float]:
    """A synthetic run of 4 s simulated at realtime 2, live and to MCAP at once."""
    path = tmp_path_factory.mktemp("live") / "run.mcap"
    live = LiveRecorder(port=0, realtime=2.0)
    session = _watching(live)
    t = time.monotonic()
    drive([live, McapRecorder(path)], synthetic_run_info(400))
    wall = time.monotonic() - t
    return session(), path, wall


def test_channels_and_schemas_are_the_recordings(
    live_and_file: tuple[Session, Path, float],
) -> None:
    s, path, _ = live_and_file
    assert s.server_info["name"] == "auv-cosim: synthetic"
    assert "time" in s.server_info["capabilities"]
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    file_topics = {ch.topic: summary.schemas[ch.schema_id] for ch in summary.channels.values()}
    assert {c["topic"] for c in s.channels.values()} == set(file_topics)
    for topic, schema in file_topics.items():
        ch = s.channel(topic)
        assert ch["schemaName"] == schema.name
        assert s.schema_bytes(topic) == schema.data  # the same FileDescriptorSet


def test_messages_are_the_recordings_bytes_at_their_times(
    live_and_file: tuple[Session, Path, float],
) -> None:
    s, path, _ = live_and_file
    in_file = _mcap_messages(path)
    for topic in SIGNALS:
        got = s.topic(topic)
        assert len(got) >= 10, topic
        for m in got:  # every live message is one of the file's at the same log time
            assert m.data in in_file[topic][m.log_time], topic
    # /tf: the transforms of the recorded pose at the live message's time
    back = read_run(path)
    k_of = {EPOCH_NS + round(t * 1e9): k for k, t in enumerate(back.t.tolist())}
    tfs = s.topic("/tf")
    moving = [m for m in tfs if m.data != scene.world_to_ned(m.log_time)]
    assert len(moving) >= 20 and len(tfs) - len(moving) >= 1
    for m in moving:
        eta = back.signals["/auv/state"][k_of[m.log_time], :6]
        assert m.data in scene.vehicle_transforms(m.log_time, eta.tolist())
    # decoded: the state at a live time is the recorded state at that time
    decoder = DecoderFactory().decoder_for("protobuf", _schema_record(path, "/auv/state"))
    assert decoder is not None
    for m in s.topic("/auv/state")[:20]:
        msg = decoder(m.data)
        assert msg.timestamp.seconds * 10**9 + msg.timestamp.nanos == m.log_time
        k = k_of[m.log_time]
        np.testing.assert_array_equal(
            [getattr(msg, n) for n in ("x", "y", "z")], back.signals["/auv/state"][k, :3]
        )
    assert [log.data for log in s.topic("/log")]  # events are published
    assert len(s.times) >= 10  # the server clock follows simulation time
    assert s.closed  # the server ends with the run


def _schema_record(path: Path, topic: str):  # noqa: ANN202
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    ch = next(c for c in summary.channels.values() if c.topic == topic)
    return summary.schemas[ch.schema_id]


def test_time_goes_out_before_the_messages_it_covers(
    live_and_file: tuple[Session, Path, float],
) -> None:
    """A viewer that stamps each message with the last server time stamps it right."""
    s, _, _ = live_and_file
    live = [m for m in s.messages if m.topic in SIGNALS]
    moving = [m for m in s.topic("/tf") if m.data != scene.world_to_ned(m.log_time)]
    assert len(live) > 60 and len(moving) > 20
    for m in live + moving:
        assert m.server_time == m.log_time, m.topic
    # and nothing that went out before the time it is stamped with
    for m in s.messages:
        assert m.server_time is not None and m.server_time >= m.log_time, m.topic


def test_realtime_pace_and_decimation(live_and_file: tuple[Session, Path, float]) -> None:
    s, _, wall = live_and_file
    state = s.topic("/auv/state")
    sim = np.array([m.log_time for m in state]) / 1e9
    recv = np.array([m.wall for m in state])
    pace = np.polyfit(recv - recv[0], sim - sim[0], 1)[0]
    assert pace == pytest.approx(2.0, rel=0.15)  # realtime 2: 2 simulated s per wall s
    assert wall == pytest.approx(4.0 / 2.0, rel=0.25)
    # at most LIVE_RATE_HZ messages per wall second per topic (of 400 samples)
    assert len(state) <= LIVE_RATE_HZ * (recv[-1] - recv[0]) + 2
    assert len(state) < 401


def test_late_client_gets_the_latched_topics_at_once() -> None:
    # no periodic republication: only the re-send on subscribe can deliver them
    live = LiveRecorder(port=0, realtime=1.0, latch_period_s=1e9)
    session = _watching(live, delay=1.0, duration=1.0)
    drive([live], synthetic_run_info(300))  # 3 s
    s = session()
    assert s.channels, "the client connected while the run was going on"
    first = min(m.wall for m in s.messages)
    for topic in ("/auv/hull", "/auv/planned_path"):
        got = s.topic(topic)
        assert len(got) == 1 and got[0].wall - first < 0.5, topic
    static = [m for m in s.topic("/tf") if b"ned" in m.data and b"auv" not in m.data]
    assert len(static) == 1


def _logs(s: Session) -> list[tuple[int, str]]:
    out = []
    for m in s.topic("/log"):
        msg = Log.FromString(m.data)
        out.append((m.log_time, msg.message))
    return out


def test_new_subscriber_gets_the_events_so_far_once_each(tmp_path: Path) -> None:
    """A viewer that connects mid-run sees the earlier /log events, as opening the file shows."""
    path = tmp_path / "run.mcap"
    live = LiveRecorder(port=0, realtime=1.0)
    session = _watching(live, delay=1.6, duration=30.0)  # events at k = 7, 57, 107, 157, ...
    drive([live, McapRecorder(path)], synthetic_run_info(300))
    s = session()
    in_file = [(t, data) for t, msgs in _mcap_messages(path)["/log"].items() for data in msgs]
    got = [(m.log_time, m.data) for m in s.topic("/log")]
    assert sorted(got) == sorted(in_file) and len(in_file) == 6  # every event, once, same bytes
    first = min(m.wall for m in s.messages)
    early = [m for m in s.topic("/log") if m.log_time <= EPOCH_NS + round(1.07e9)]
    assert len(early) >= 2 and all(m.wall - first < 0.5 for m in early)  # sent on subscribe
    assert [t for t, _ in _logs(s)] == sorted(t for t, _ in _logs(s))  # in order


def test_cli_viewer_open_from_the_start_sees_the_first_event(tmp_path: Path) -> None:
    """The adaptive controller logs its first rule at t = 0.03 s, before any viewer subscribes."""
    port = _free_port()
    got: dict[str, Session] = {}
    client = threading.Thread(  # waiting for the server, as a viewer left open does, and
        # subscribing 0.1 s of run time after it connects (a viewer takes that long to)
        target=lambda: got.setdefault("s", watch(f"ws://127.0.0.1:{port}", duration=60,
                                                 timeout=60, subscribe_after_ns=10**8)),
        daemon=True,
    )
    client.start()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = tmp_path / "run.mcap"
    proc = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run",
         str(ROOT / "results" / "scenarios" / "triangle_adaptive.toml"), "--duration", "2",
         "--live", "--port", str(port), "--realtime", "4", "--out", str(out)],
        capture_output=True, text=True, env=env, timeout=120,
    )
    client.join(timeout=60)
    assert proc.returncode == 0, proc.stderr
    first = read_run(out).events[0]
    assert first.t == pytest.approx(0.03) and "rule(s) added" in first.message
    in_file = sorted((t, d) for t, msgs in _mcap_messages(out)["/log"].items() for d in msgs)
    got_logs = sorted((m.log_time, m.data) for m in got["s"].topic("/log"))
    assert got_logs == in_file  # the 0.03 s event included, each once


def test_port_in_use_is_a_live_view_error() -> None:
    with socket.socket() as blocker:
        blocker.bind(("127.0.0.1", 0))
        blocker.listen()
        port = blocker.getsockname()[1]
        live = LiveRecorder(port=port)
        with pytest.raises(LiveViewError, match=f"127.0.0.1:{port}.*in use"):
            live.start(synthetic_run_info(10))
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        proc = subprocess.run(
            [sys.executable, "-m", "cosim.cli", "run", str(SCENARIO), "--duration", "1",
             "--live", "--port", str(port)],
            capture_output=True, text=True, env=env, timeout=120,
        )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert f"cannot serve the live view on 127.0.0.1:{port}" in proc.stderr


def test_bad_live_options_exit_2() -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for args, msg in (
        (["--realtime", "2"], "--realtime needs --live"),
        (["--live", "--realtime", "0"], "--realtime: must be a finite number > 0"),
        (["--live", "--port", "70000"], "--port: must be in 0..65535"),
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "cosim.cli", "run", str(SCENARIO), "--duration", "1", *args],
            capture_output=True, text=True, env=env, timeout=120,
        )
        assert proc.returncode == 2 and msg in proc.stderr, (args, proc.stderr)


def test_replay_publishes_the_files_own_planned_path(tmp_path: Path) -> None:
    """Not the recorded reference (for a short file only the part of the path run so far)."""
    path = tmp_path / "run.mcap"
    info = synthetic_run_info(200)
    drive([McapRecorder(path)], info)
    live = LiveRecorder(port=0, realtime=4.0)
    session = _watching(live)
    assert serve_recording(path, live) == "completed"
    s = session()
    in_file = [PosesInFrame.FromString(d) for msgs in _mcap_messages(path)["/auv/planned_path"]
               .values() for d in msgs]
    got = [PosesInFrame.FromString(m.data) for m in s.topic("/auv/planned_path")]
    assert in_file and got
    for msg in got:
        assert msg.frame_id == in_file[0].frame_id
        assert list(msg.poses) == list(in_file[0].poses)  # pose for pose, bit for bit
    end = info.path_ned[-1]
    last = got[0].poses[-1].position
    assert [last.x, last.y, last.z] == end.tolist()  # the whole path, to its end


def test_a_file_without_a_readable_planned_path_falls_back_to_the_reference(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.mcap"
    drive([McapRecorder(path)], synthetic_run_info(50))
    data = read_run(path)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 64)
    assert recorded_path(bad) is None and recorded_path(tmp_path / "missing.mcap") is None
    info = run_info_of(data, read_run_record(path), None)
    cols = [data.fields["/auv/reference"].index(n) for n in ("x_d", "y_d", "z_d")]
    np.testing.assert_array_equal(info.path_ned, data.signals["/auv/reference"][:, cols])
    np.testing.assert_array_equal(recorded_path(path)[[0, -1]],
                                  synthetic_run_info(50).path_ned[[0, -1]])


def test_both_names_of_the_protocol_are_spoken_and_others_refused_in_one_line() -> None:
    notices_buf = io.StringIO()
    live = LiveRecorder(port=0, realtime=2.0,
                        notices=Notices("live view: ", stream=lambda: notices_buf))
    out: dict[str, object] = {}
    real_start = live.start

    def start(info: RunInfo) -> None:
        real_start(info)
        url = f"ws://127.0.0.1:{live.port}"
        for offered in (["foo.v1"], [], ["foo.v1", "bar.v2"]):
            try:
                with connect(url, subprotocols=offered or None, open_timeout=5):
                    out[str(offered)] = "accepted"
            except InvalidStatus as exc:
                out[str(offered)] = (exc.response.status_code, exc.response.body.decode())
        t = threading.Thread(target=lambda: out.setdefault(
            "old", watch(url, duration=30, subprotocols=["foxglove.websocket.v1"])), daemon=True)
        t.start()
        out["thread"] = t
        time.sleep(0.3)

    live.start = start  # type: ignore[method-assign]
    drive([live], synthetic_run_info(200))
    out["thread"].join(60)  # type: ignore[attr-defined]
    old = out["old"]
    assert isinstance(old, Session)
    assert old.subprotocol == "foxglove.websocket.v1" and len(old.topic("/auv/state")) >= 10
    for offered in (["foo.v1"], [], ["foo.v1", "bar.v2"]):
        status, body = out[str(offered)]  # type: ignore[misc]
        assert status == 400 and "foxglove.sdk.v1" in body, offered
    lines = notices_buf.getvalue().splitlines()
    assert len(lines) == 3, lines
    said = {"['foo.v1']": "it offers foo.v1;", "[]": "it offers no subprotocol;",
            "['foo.v1', 'bar.v2']": "it offers foo.v1, bar.v2;"}
    for text in said.values():
        line = next(line for line in lines if text in line)
        assert "this server speaks foxglove.sdk.v1 or foxglove.websocket.v1" in line


def test_replay_serves_a_recording(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    drive([McapRecorder(path)], synthetic_run_info(200))
    live = LiveRecorder(port=0, realtime=2.0)
    session = _watching(live)
    assert serve_recording(path, live) == "completed"
    s = session()
    in_file = _mcap_messages(path)
    state = s.topic("/auv/state")
    assert len(state) >= 10
    assert all(m.data in in_file["/auv/state"][m.log_time] for m in state)
    assert s.topic("/auv/planned_path") and s.topic("/auv/hull")


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def test_cli_live_run_keeps_the_recording_and_ends_on_sigint(tmp_path: Path) -> None:
    """A real run served live: same signals in the file as without --live; Ctrl-C ends it."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    plain, served = tmp_path / "plain.mcap", tmp_path / "live.mcap"
    base = [sys.executable, "-m", "cosim.cli", "run", str(SCENARIO), "--duration", "3"]
    subprocess.run([*base, "--out", str(plain)], check=True, env=env, timeout=120,
                   capture_output=True)
    port = _free_port()
    proc = subprocess.run(
        [*base, "--out", str(served), "--live", "--port", str(port), "--realtime", "3"],
        env=env, timeout=120, capture_output=True, text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert f"live view: ws://localhost:{port}" in proc.stderr
    a, b = read_run(plain), read_run(served)
    for topic in a.signals:
        assert a.signals[topic].tobytes() == b.signals[topic].tobytes(), topic

    # Ctrl-C while a client watches: exit 130, the client sees the server close
    run = subprocess.Popen(
        [*base[:-1], "600", "--live", "--port", str(port), "--realtime", "1"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        with connect_with_retry(f"ws://127.0.0.1:{port}", timeout=60) as ws:
            ws.recv(timeout=10)  # serverInfo
            run.send_signal(signal.SIGINT)
            out, err = run.communicate(timeout=60)
            with pytest.raises(Exception):  # noqa: B017 - closed, however the library says it
                for _ in range(10_000):
                    ws.recv(timeout=5)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 130, err
    assert "Traceback" not in err
    assert out.startswith("run: triangle_pd") and "status: interrupted" in out


def test_foxglove_protocol_client_sees_the_run(tmp_path: Path) -> None:
    """Foxglove's own client library (npm @foxglove/ws-protocol, tests/js) watches a run."""
    js = ROOT / "tests" / "js"
    if not (js / "node_modules" / "@foxglove" / "ws-protocol").is_dir():
        pytest.fail("tests/js/node_modules is missing: run `npm ci --prefix tests/js`")
    node = shutil.which("node")
    if node is None:
        pytest.fail("node (Node.js >= 18) is not on PATH; it runs tests/js/live_client.mjs")
    path = tmp_path / "run.mcap"
    live = LiveRecorder(port=0, realtime=2.0)
    procs: list[subprocess.Popen] = []
    real_start = live.start

    def start(info: RunInfo) -> None:
        real_start(info)
        url = f"ws://127.0.0.1:{live.port}"
        for offered in ([], ["foxglove.websocket.v1"]):  # both names; the old name only
            procs.append(subprocess.Popen(
                [node, str(js / "live_client.mjs"), url, "60", *[",".join(offered)][:len(offered)]],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            ))
        time.sleep(1.0)  # node starts and subscribes

    live.start = start  # type: ignore[method-assign]
    drive([live, McapRecorder(path)], synthetic_run_info(400))
    reports = []
    for proc in procs:
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err
        reports.append(json.loads(out))
    old = reports[1]
    assert old["subprotocol"] == "foxglove.websocket.v1" and old["closed"]
    assert old["counts"].get("/auv/state", 0) > 10 and old["decodeErrors"] == 0
    report = reports[0]
    assert report["subprotocol"] == "foxglove.sdk.v1" and report["closed"]
    # stamped as Lichtblick stamps (the last server time): every signal message on time
    assert report["signalMessages"] > 60 and report["lagging"] == 0
    assert report["serverName"] == "auv-cosim: synthetic" and "time" in report["capabilities"]
    assert report["decodeErrors"] == 0 and report["timesOk"] and report["serverTimes"] > 0
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    for ch in summary.channels.values():
        assert report["channels"][ch.topic]["schemaName"] == summary.schemas[ch.schema_id].name
        assert report["channels"][ch.topic]["encoding"] == "protobuf"
    for topic in (*SIGNALS, "/tf", "/auv/hull", "/auv/planned_path", "/log"):
        assert report["counts"].get(topic, 0) > 0, topic
    back = read_run(path)
    k_of = {EPOCH_NS + round(t * 1e9): k for k, t in enumerate(back.t.tolist())}
    assert len(report["state"]) >= 10
    for t_ns, x, y, z in report["state"]:
        assert [x, y, z] == back.signals["/auv/state"][k_of[int(t_ns)], :3].tolist()


def test_cli_replay_live(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    drive([McapRecorder(path)], synthetic_run_info(400))  # 4 s
    port = _free_port()
    got: dict[str, Session] = {}
    client = threading.Thread(
        target=lambda: got.setdefault("s", watch(f"ws://127.0.0.1:{port}", duration=60)),
        daemon=True,
    )
    client.start()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "replay", str(path), "--live", "--port", str(port),
         "--realtime", "2"],
        capture_output=True, text=True, env=env, timeout=120,
    )
    client.join(timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "live view: completed" in proc.stdout
    assert f"live view: ws://localhost:{port}" in proc.stderr
    s = got["s"]
    assert s.closed and len(s.topic("/auv/state")) >= 10
    in_file = _mcap_messages(path)
    assert all(m.data in in_file["/auv/state"][m.log_time] for m in s.topic("/auv/state"))
