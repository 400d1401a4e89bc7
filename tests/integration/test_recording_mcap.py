"""McapRecorder -> read_run round trip, checked against InMemoryRecorder and the mcap reader."""

from __future__ import annotations

import collections
import errno
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_checks import read_with_python_mcap
from mcap_protobuf.decoder import DecoderFactory

from cosim.errors import RecordingError, RecordingWriteError
from cosim.observer import RunData, RunInfo
from cosim.recording import InMemoryRecorder, McapRecorder, read_run
from cosim.recording.synthetic import damage_chunk, drive, synthetic_run_info

N_STEPS = 400  # 4 s of sim time at dt = 0.01 s


def assert_same_run(a: RunData, b: RunData) -> None:
    np.testing.assert_array_equal(a.t, b.t)
    assert list(a.signals) == list(b.signals)
    assert a.fields == b.fields
    for topic in a.signals:
        x, y = a.signals[topic], b.signals[topic]
        assert x.shape == y.shape, topic
        # bit-exact, NaN payloads and the sign of zero included
        assert x.tobytes() == y.tobytes(), topic
    assert a.events == b.events
    assert a.metadata == b.metadata
    assert (a.status, a.message) == (b.status, b.message)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RunData]:
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    mem = InMemoryRecorder()
    # small chunks so the file has several of them
    drive([mem, McapRecorder(path, chunk_size=64 * 1024)], synthetic_run_info(N_STEPS))
    return path, mem.data()


def test_round_trip_equals_in_memory(recording: tuple[Path, RunData]) -> None:
    path, live = recording
    back = read_run(path, recover=False)
    assert back.status == "completed" and len(back.t) == N_STEPS + 1
    assert_same_run(back, live)
    state = back.signals["/auv/reference"]
    assert math.isnan(state[3, 2])
    assert back.signals["/auv/control"][3, 0] == np.inf
    assert back.signals["/auv/control"][3, 1] == -np.inf
    assert math.copysign(1.0, back.signals["/auv/error"][3, 0]) == -1.0
    assert back.column("/auv/control", "f_hat_Z").shape == (N_STEPS + 1,)


def test_python_mcap_reader_agrees(recording: tuple[Path, RunData]) -> None:
    path, live = recording
    info = synthetic_run_info(N_STEPS)
    py = read_with_python_mcap(path)
    assert py.n_chunks > 1
    assert py.statistics == py.counts
    counts, schemas, meta, attachments = py.counts, py.schemas, py.metadata, py.attachments
    n = N_STEPS + 1
    n_republish = math.ceil(n / 100)  # ~1 Hz of sim time at dt = 0.01 s
    for ch in info.channels:
        assert counts[ch.topic] == n
    assert schemas["/auv/state"] == "auv_cosim.State"
    n_tf = math.ceil(n / 3)  # the vehicle's two transforms at ~30 Hz: every 3rd sample
    for topic in ("/tf", "/tf_level", "/tf_static"):
        assert schemas[topic] == "foxglove.FrameTransform"
    assert counts["/tf"] == counts["/tf_level"] == n_tf
    assert counts["/tf_static"] == n_republish
    assert counts["/auv/hull"] == n_republish and schemas["/auv/hull"] == "foxglove.SceneUpdate"
    assert (
        counts["/auv/planned_path"] == 1 and schemas["/auv/planned_path"] == "foxglove.PosesInFrame"
    )
    assert counts["/log"] == len(live.events) > 0 and schemas["/log"] == "foxglove.Log"
    assert meta["scenario"] == info.metadata["scenario"]
    assert meta["auv_cosim.summary"]["status"] == "completed"
    assert meta["auv_cosim.summary"]["samples"] == str(n)
    assert attachments == info.attachments
    with path.open("rb") as f:  # the stream reader checks the chunk and summary CRCs too
        opcodes = collections.Counter(
            type(r).__name__ for r in StreamReader(f, validate_crcs=True).records
        )
    assert opcodes["Footer"] == 1 and opcodes["DataEnd"] == 1


def test_tf_and_scene_content(recording: tuple[Path, RunData]) -> None:
    path, live = recording
    eta = live.signals["/auv/state"][:, :6]
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        tfs = [d for _, _, _, d in reader.iter_decoded_messages(
            topics=["/tf", "/tf_level", "/tf_static"])]
    static = [m for m in tfs if m.child_frame_id == "ned"]
    moving = [m for m in tfs if m.parent_frame_id == "ned"]
    level = [m for m in tfs if m.child_frame_id == "auv_level"]
    assert len(moving) == len(level) == math.ceil(len(eta) / 3)  # every 3rd sample: ~30 Hz
    for k in (0, 10, 123):
        m = level[k]  # z up at the vehicle, x along its heading (ENU)
        x, y, z, psi = eta[3 * k, [0, 1, 2, 5]]
        assert m.parent_frame_id == "world"
        assert (m.translation.x, m.translation.y, m.translation.z) == (y, x, -z)
        q = m.rotation
        assert q.x == q.y == 0.0
        yaw = 2 * math.atan2(q.z, q.w)
        np.testing.assert_allclose([math.cos(yaw), math.sin(yaw)], [math.sin(psi), math.cos(psi)])
    r = math.sqrt(0.5)
    for m in static:
        assert m.child_frame_id == "ned"
        assert (m.rotation.x, m.rotation.y, m.rotation.z, m.rotation.w) == (r, r, 0.0, 0.0)
    # quaternion of a ZYX Euler triple: rotate body x through it and compare with R(Theta)
    for k in (0, 10, 123):
        m = moving[k]
        assert m.child_frame_id == "auv"
        assert (m.translation.x, m.translation.y, m.translation.z) == tuple(eta[3 * k, :3])
        x, y, z, w = m.rotation.x, m.rotation.y, m.rotation.z, m.rotation.w
        R = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        phi, theta, psi = eta[3 * k, 3:]
        c, s = np.cos, np.sin
        Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
        Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
        Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
        np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-12)


def test_finish_after_exception_leaves_valid_file(tmp_path: Path) -> None:
    path = tmp_path / "failed.mcap"
    info = synthetic_run_info(1000)
    mem, rec = InMemoryRecorder(), McapRecorder(path)
    drive([mem, rec], info, 1001, finish=False, event_every=0)
    try:
        rec.sample(1001, [np.zeros(3)])  # wrong shape: the recorder refuses it
    except RecordingError as exc:
        assert "shape" in str(exc) or "rows" in str(exc)
        mem.finish("failed", str(exc))
        rec.finish("failed", str(exc))
    back = read_run(path, recover=False)
    assert back.status == "failed" and len(back.t) == 1001
    assert_same_run(back, mem.data())
    with path.open("rb") as f:
        assert sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages()) > 6 * 1001


def test_truncated_file_recovers_complete_chunks(
    recording: tuple[Path, RunData], tmp_path: Path
) -> None:
    path, live = recording
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    back = read_run(cut)
    assert back.status == "truncated" and "cut.mcap" in back.message
    n = len(back.t)
    assert 0 < n < len(live.t)
    for topic in live.signals:
        assert back.signals[topic].tobytes() == live.signals[topic][:n].tobytes()
    with pytest.raises(RecordingError, match="cut.mcap.*incomplete or damaged"):
        read_run(cut, recover=False)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"", "empty file"),
        (b"name = 'x'\n", "not an MCAP file"),
        (b"\x89MCAP0\r\n", "not an auv-cosim"),
    ],
)
def test_bad_files_raise_naming_the_file(tmp_path: Path, content: bytes, match: str) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    with pytest.raises(RecordingError, match=f"bad.mcap.*{match}|{match}.*bad.mcap"):
        read_run(bad)
    with pytest.raises(RecordingError, match="missing.mcap"):
        read_run(tmp_path / "missing.mcap")


def test_bulk_decoder_agrees_with_protobuf_on_canonical_encodings() -> None:
    # messages as the protobuf library writes them: zero fields omitted, so lengths
    # and layouts vary; the reader must decode each like protobuf does
    from cosim.recording.reader import _decode_doubles
    from cosim.recording.schemas import signal_message_classes

    fields = ("x", "y dot", "timestamp", "psi")
    (cls,), _, (names,) = signal_message_classes(["/auv/state"], [fields])
    rng = np.random.default_rng(7)
    values = rng.normal(size=(300, len(fields)))
    values[rng.random(values.shape) < 0.3] = 0.0
    values[5, 1], values[6, 2], values[7, 3] = np.nan, np.inf, -0.0
    msgs = []
    for i, row in enumerate(values):
        m = cls()
        m.timestamp.seconds, m.timestamp.nanos = divmod(
            1_700_000_000_000_000_000 + i * 10**7 * 37, 10**9
        )
        for n, v in zip(names, row.tolist(), strict=True):
            setattr(m, n, v)
        msgs.append(m.SerializeToString())
    msgs.append(
        b"\x11" + np.float64(3.5).tobytes() + b"\x11" + np.float64(4.5).tobytes()
    )  # repeated field
    out = _decode_doubles(msgs, cls, list(names))
    assert out[:300].tobytes() == values.tobytes()
    assert out[300].tolist() == [4.5, 0.0, 0.0, 0.0]


def test_recorder_refuses_misuse_with_clear_errors(tmp_path: Path) -> None:
    from cosim.observer import Event

    info = synthetic_run_info(10)
    rows = [np.zeros(len(ch.fields)) for ch in info.channels]
    rec = McapRecorder(tmp_path / "x.mcap")
    with pytest.raises(RecordingError, match="outside start"):
        rec.sample(0, rows)
    with pytest.raises(RecordingError, match="chunk_size"):
        McapRecorder(tmp_path / "y.mcap", chunk_size=0)
    with pytest.raises(RecordingError, match="flush_interval_s"):
        McapRecorder(tmp_path / "y.mcap", flush_interval_s=float("nan"))
    with pytest.raises(RecordingError, match="cannot open recording"):
        McapRecorder(tmp_path).start(info)  # a directory
    bad_meta = synthetic_run_info(10)
    object.__setattr__(bad_meta, "metadata", {"auv_cosim.summary": {"a": "b"}})
    with pytest.raises(RecordingError, match="reserved"):
        McapRecorder(tmp_path / "z.mcap").start(bad_meta)
    rec.start(info)
    rec.sample(0, rows)
    with pytest.raises(RecordingError, match="k=0 after k=0"):
        rec.sample(0, rows)
    with pytest.raises(RecordingError, match="event level"):
        rec.event(Event(0, 0.0, "loud", "?"))
    rec.finish("completed")
    rec.finish("completed")  # idempotent
    with pytest.raises(RecordingError, match="outside start"):
        rec.sample(1, rows)
    assert read_run(tmp_path / "x.mcap", recover=False).t.shape == (1,)


def test_hull_path_and_log_messages(recording: tuple[Path, RunData]) -> None:
    path, live = recording
    info = synthetic_run_info(N_STEPS)
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        hull = [d for _, _, _, d in reader.iter_decoded_messages(topics=["/auv/hull"])]
        paths = [d for _, _, _, d in reader.iter_decoded_messages(topics=["/auv/planned_path"])]
        logs = [d for _, _, _, d in reader.iter_decoded_messages(topics=["/log"])]
    ent = hull[0].entities[0]
    assert (ent.frame_id, ent.id, ent.frame_locked) == ("auv", "hull", True)
    assert ent.spheres[0].size.x == pytest.approx(5.3) and ent.spheres[0].size.y == pytest.approx(
        0.42
    )
    assert len(ent.cylinders) == 1 and len(ent.cubes) == 5  # 4 fins and a sail
    (planned,) = paths
    assert planned.frame_id == "ned"
    assert 2 <= len(planned.poses) <= 1000 < len(info.path_ned)
    first, last = planned.poses[0].position, planned.poses[-1].position
    assert (first.x, first.y, first.z) == tuple(info.path_ned[0])
    assert (last.x, last.y, last.z) == tuple(info.path_ned[-1])
    levels = {"debug": 1, "info": 2, "warning": 3, "error": 4}
    assert [(m.level, m.message) for m in logs] == [
        (levels[e.level], e.message) for e in live.events
    ]


def test_timestamp_encoder_matches_protobuf() -> None:
    from cosim.recording.schemas import TimestampEncoder, signal_message_classes

    (cls,), _, _ = signal_message_classes(["/a"], [("x",)])
    enc = TimestampEncoder()
    rng = np.random.default_rng(3)
    times = [0, 1, 127, 128, 16383, 16384, 10**9 - 1, 10**9, 1_700_000_000_123_456_789]
    times += rng.integers(0, 2**62, 2000).tolist()
    for t in times:
        m = cls.FromString(enc(int(t)))
        assert m.timestamp.seconds * 1_000_000_000 + m.timestamp.nanos == t


def test_varint_encoders_agree_with_protobuf_and_each_other() -> None:
    # the three varint encoders (bytes, numpy, kernel: interpreted and compiled) and the
    # decoder are twins of one another; protobuf's serialization is the reference
    from google.protobuf.timestamp_pb2 import Timestamp

    from controllers import jit
    from cosim.recording import varint

    rng = np.random.default_rng(11)
    values = [1, 127, 128, 255, 16383, 16384, 2**21 - 1, 2**21, 2**28 - 1, 2**28, 2**35 - 1]
    values += rng.integers(1, 2**35, 3000).tolist()
    varint.register_kernel()
    plain = getattr(varint.put_varint, "py_func", varint.put_varint)
    jit.compile_kernels()
    compiled = varint.put_varint
    assert compiled is not plain  # the kernel is compiled now
    arr = np.asarray(values, dtype=np.int64)
    lengths = varint.lengths(arr)
    packed = varint.encode_array(arr, lengths)
    for i, v in enumerate(values):
        want = Timestamp(seconds=v).SerializeToString()[1:]  # field 1's tag, then the varint
        got = varint.encode(v)
        assert got == want, v
        assert lengths[i] == len(want) and packed[i, : len(want)].tobytes() == want, v
        assert varint.decode(b"\x00" + want + b"\x01", 1) == (v, 1 + len(want))
        for put in (plain, compiled):
            buf = np.zeros(8, dtype=np.uint8)
            assert put(buf, 1, np.uint64(v)) == 1 + len(want)
            assert buf[1 : 1 + len(want)].tobytes() == want, (put, v)
    assert varint.encode(0) == b"\x00" and varint.decode(b"\x00", 0) == (0, 1)
    assert varint.decode(b"\x80\x80", 0) is None  # cut short
    assert varint.decode(b"\xff" * 10 + b"\x01", 0) is None  # over 64 bits


def test_statistics_span_every_message_even_an_event_ahead_of_later_chunks(
    tmp_path: Path,
) -> None:
    # an event logged ahead of the samples, then chunks that close before the samples
    # reach it: the summary's time range still ends at the event (the latest log time)
    from cosim.channels import CHANNELS
    from cosim.observer import Event

    info = synthetic_run_info(100)
    path = tmp_path / "ahead.mcap"
    rec = McapRecorder(path, chunk_size=3000, flush_interval_s=1e9)
    rec.start(info)
    rows = [np.zeros(len(ch.fields)) for ch in CHANNELS]
    for k in range(10):
        rec.sample(k, rows)
    rec.event(Event(90, 0.9, "info", "ahead of the samples"))
    block = np.zeros((40, sum(len(ch.fields) for ch in CHANNELS)))
    rec.sample_block(10, block)
    rec.finish("completed")
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        times = [m.log_time for _, _, m in reader.iter_messages()]
    assert len(summary.chunk_indexes) > 3
    assert summary.statistics.message_start_time == min(times) == info.time_ns(0)
    assert summary.statistics.message_end_time == max(times) == info.time_ns(90)


def test_transform_table_is_transform_values_row_by_row() -> None:
    # the block path's transforms (arrays) and the per-sample path's (floats): same bits
    from cosim.recording import scene

    rng = np.random.default_rng(4)
    eta = rng.normal(scale=[300.0, 300.0, 20.0, 0.3, 0.3, 4.0], size=(500, 6))
    eta[:4, 3:] = [[0.0, -0.0, np.pi], [-0.0, 0.0, -np.pi], [np.nan, 0.0, 1e6], [0.0, 0.0, 0.0]]
    eta[4, :3] = -0.0
    table = scene.transform_table(eta)
    for row, values in zip(eta.tolist(), table, strict=True):
        assert np.array(scene.transform_values(row)).tobytes() == values.tobytes()
    body, level = scene.vehicle_transforms(10**9, eta[7].tolist())
    assert scene.transform_layouts()[0].message_class.FromString(body).rotation.w == table[7, 6]
    with pytest.raises(ValueError):
        scene.transform_table(np.array([[0.0, 0.0, 0.0, 0.0, np.inf, 0.0]]))


def test_every_kth_sample_reads_back_at_its_times(tmp_path: Path) -> None:
    info = synthetic_run_info(300)
    live = InMemoryRecorder()
    path = tmp_path / "every3.mcap"
    drive([live, McapRecorder(path, every=3)], info)
    back = read_run(path)
    full = live.data()
    np.testing.assert_array_equal(back.t, full.t[::3])
    for topic, arr in full.signals.items():
        assert back.signals[topic].tobytes() == arr[::3].tobytes()
    with pytest.raises(RecordingError, match="every must be an integer >= 1"):
        McapRecorder(path, every=0)


def test_worker_thread_and_inline_writer_give_identical_files(tmp_path: Path) -> None:
    info = synthetic_run_info(600)
    a, b = tmp_path / "thread.mcap", tmp_path / "inline.mcap"
    drive([McapRecorder(a, chunk_size=16 * 1024)], info)
    drive([McapRecorder(b, chunk_size=16 * 1024, compress_in_thread=False)], info)
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("in_thread", [True, False])
def test_chunk_writer_failure_surfaces_as_recording_error(tmp_path: Path, in_thread: bool) -> None:
    class Broken:
        def compress(self, data: bytes) -> bytes:
            raise MemoryError("no room for the chunk")

    rec = McapRecorder(tmp_path / "broken.mcap", chunk_size=4096, compress_in_thread=in_thread)
    real_start = rec.start

    def start(info: RunInfo) -> None:
        real_start(info)
        assert rec._out is not None
        rec._out._zstd = Broken()  # type: ignore[assignment]

    rec.start = start  # type: ignore[method-assign]
    with pytest.raises(RecordingError, match="broken.mcap: writing a chunk failed: no room"):
        drive([rec], synthetic_run_info(200))
    with pytest.raises(RecordingError, match="writing a chunk failed"):
        rec.finish("failed", "chunk writer")
    assert rec._out is None  # closed all the same


def test_a_chunk_damaged_mid_file_is_damage_not_a_file_cut_short(
    recording: tuple[Path, RunData], tmp_path: Path
) -> None:
    """A whole chunk that fails its CRC is not what a killed writer leaves (that is a file
    that ends early): the file is refused as damaged, also with ``recover``."""
    path, _live = recording
    bad = tmp_path / "damaged.mcap"
    damage_chunk(path, bad, 2)
    for recover in (False, True):
        with pytest.raises(RecordingError, match="damaged.mcap: damaged recording: the record "
                                                 "at byte [0-9]+ .*CRC"):
            read_run(bad, recover=recover)
    # the same chunk cut off at the end of the file is what a kill leaves: truncated
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    assert read_run(cut).status == "truncated"


class _FillsUp:
    """A file that takes ``limit`` bytes and then fails like a full disk."""

    def __init__(self, f, limit: int) -> None:  # noqa: ANN001
        self.f, self.room = f, limit

    def write(self, data: bytes) -> int:
        if len(data) > self.room:
            self.f.write(bytes(data[: self.room]))
            self.room = 0
            raise OSError(errno.ENOSPC, "No space left on device")
        self.room -= len(data)
        return self.f.write(data)

    def flush(self) -> None:
        self.f.flush()

    def close(self) -> None:
        self.f.close()


@pytest.mark.parametrize("in_thread", [True, False])
def test_full_disk_mid_run_is_a_write_error_and_earlier_chunks_stay(
    tmp_path: Path, in_thread: bool
) -> None:
    path = tmp_path / "full.mcap"
    rec = McapRecorder(path, chunk_size=16 * 1024, compress_in_thread=in_thread)
    real_start = rec.start

    def start(info: RunInfo) -> None:
        real_start(info)
        assert rec._out is not None and rec._out.file is not None
        rec._out.file = _FillsUp(rec._out.file, 80_000)  # type: ignore[assignment]

    rec.start = start  # type: ignore[method-assign]
    with pytest.raises(RecordingWriteError, match="full.mcap failed: No space left on device"):
        drive([rec], synthetic_run_info(3000))
    with pytest.raises(RecordingWriteError):
        rec.finish("failed", "disk full")
    assert rec._out is None
    back = read_run(path)
    assert back.status == "truncated"
    assert 0 < len(back.t) < 3001


def test_field_names_that_protobuf_refuses_round_trip(tmp_path: Path) -> None:
    import dataclasses

    from cosim.observer import Channel

    base = synthetic_run_info(50)
    odd = Channel("/extra/odd", ("tau_total[0]", "2nd", "a-b", "a b", "timestamp"))
    info = dataclasses.replace(base, channels=(*base.channels, odd))
    live = InMemoryRecorder()
    drive([live, McapRecorder(tmp_path / "odd.mcap")], info)
    back = read_run(tmp_path / "odd.mcap")
    assert back.fields["/extra/odd"] == odd.fields
    assert back.signals["/extra/odd"].tobytes() == live.data().signals["/extra/odd"].tobytes()


def test_chunk_thread_by_default_only_with_two_or_more_cpus(tmp_path, monkeypatch) -> None:
    from cosim.recording import mcap_writer

    monkeypatch.setattr(mcap_writer, "usable_cpus", lambda: 1)
    assert not McapRecorder(tmp_path / "a.mcap").compress_in_thread
    monkeypatch.setattr(mcap_writer, "usable_cpus", lambda: 2)
    assert McapRecorder(tmp_path / "b.mcap").compress_in_thread
    assert not McapRecorder(tmp_path / "c.mcap", compress_in_thread=False).compress_in_thread
    monkeypatch.setattr(mcap_writer, "usable_cpus", lambda: 1)
    assert McapRecorder(tmp_path / "d.mcap", compress_in_thread=True).compress_in_thread
