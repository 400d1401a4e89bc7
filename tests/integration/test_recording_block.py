"""sample_block: the same file as per-sample calls, for the numpy and the kernel path."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from mcap_checks import read_with_python_mcap

from cosim.channels import CHANNELS
from cosim.errors import RecordingError
from cosim.observer import Event, RunInfo
from cosim.paper import make_scenario
from cosim.recording import InMemoryRecorder, McapRecorder, mcap_blocks, read_run
from cosim.recording.display import DisplaySchedule
from cosim.recording.synthetic import EPOCH_NS, drive, synthetic_run_info
from cosim.run import run_scenario

N_FIELDS = sum(len(ch.fields) for ch in CHANNELS)
SPLITS = np.cumsum([len(ch.fields) for ch in CHANNELS])[:-1].tolist()
NO_FLUSH = 1e9  # the wall-clock flush (once per block) is the one allowed difference


@pytest.fixture(scope="module")
def rows() -> np.ndarray:
    """The rows of a real closed-loop run (30 s, 3001 samples), the channels side by side."""
    data = run_scenario(make_scenario("rectangle", "rounded", "adaptive", duration=30.0)).data
    block = np.concatenate([data.signals[ch.topic] for ch in CHANNELS], axis=1)
    assert block.shape == (3001, N_FIELDS)
    return np.ascontiguousarray(block)


def _info(t0: float, epoch_ns: int, n_steps: int = 3000) -> RunInfo:
    return dataclasses.replace(synthetic_run_info(n_steps, t0=t0), epoch_ns=epoch_ns)


def _plan(n: int, seed: int) -> list[tuple[str, int, int]]:
    """Random pieces (kind, k0, m) covering 0 .. n-1: blocks of 0 to 700 rows, some per row."""
    rng = np.random.default_rng(seed)
    plan, k = [], 0
    while k < n:
        sizes = [0, 1, 2, 3, int(rng.integers(4, 700))]
        m = int(rng.choice(sizes, p=[0.05, 0.1, 0.05, 0.05, 0.75]))
        m = min(m, n - k)
        plan.append(("rows" if rng.random() < 0.15 else "block", k, m))
        k += m
    return plan


def _events(plan: list[tuple[str, int, int]], seed: int) -> dict[int, list[Event]]:
    """Events after some pieces: at the last k, in the past and ahead of the samples."""
    rng = np.random.default_rng(seed + 1000)
    out: dict[int, list[Event]] = {}
    for i, (_, k0, m) in enumerate(plan):
        if rng.random() < 0.3:
            last = k0 + max(m, 1) - 1
            k = int(rng.choice([last, max(0, last - 50), last + 120]))
            out[i] = [Event(k, 0.01 * k, "info", f"event {i} at k={k}")]
    return out


def _write(path: Path, info: RunInfo, rows: np.ndarray, plan, events, *, per_sample: bool,
           use_kernel: bool | None = None, **kw) -> bytes:  # fmt: skip
    rec = McapRecorder(path, flush_interval_s=NO_FLUSH, **kw)
    rec.start(info)
    rec._use_kernel = use_kernel
    for i, (kind, k0, m) in enumerate(plan):
        if per_sample or kind == "rows":
            for k in range(k0, k0 + m):
                rec.sample(k, np.split(rows[k], SPLITS))
        else:
            rec.sample_block(k0, rows[k0 : k0 + m])
        for ev in events.get(i, []):
            rec.event(ev)
    rec.finish("completed", "done")
    return path.read_bytes()


@pytest.mark.parametrize("path_kind", ["numpy", "kernel"])
@pytest.mark.parametrize(
    ("every", "tf_rate_hz", "t0", "epoch_ns", "seed"),
    [
        (1, 30.0, 127.9, 0, 0),  # seconds 127 -> 128: the timestamp grows a byte mid-block
        (3, 30.0, 0.0, EPOCH_NS, 1),
        (1, 7.0, 16383.5, 0, 2),  # transforms every 14th sample, seconds 16383 -> 16384
        (3, 7.0, 0.0, EPOCH_NS, 3),
    ],
)
def test_block_file_is_byte_identical_to_per_sample_file(
    rows: np.ndarray, tmp_path: Path, path_kind: str, every: int, tf_rate_hz: float,
    t0: float, epoch_ns: int, seed: int,
) -> None:  # fmt: skip
    info = _info(t0, epoch_ns)
    plan = _plan(len(rows), seed)
    events = _events(plan, seed)
    kw = dict(every=every, tf_rate_hz=tf_rate_hz, chunk_size=20_000)  # chunks close mid-block
    a = _write(tmp_path / "a.mcap", info, rows, plan, events, per_sample=True, **kw)
    b = _write(tmp_path / "b.mcap", info, rows, plan, events, per_sample=False,
               use_kernel=path_kind == "kernel", **kw)  # fmt: skip
    assert a == b
    n_blocks = sum(1 for kind, _, m in plan if kind == "block" and m)
    assert read_with_python_mcap(tmp_path / "b.mcap").n_chunks > 2 * n_blocks
    back = read_run(tmp_path / "b.mcap", recover=False)
    assert back.status == "completed"
    np.testing.assert_array_equal(back.t, t0 + np.arange(0, len(rows), every) * info.dt)
    cols = np.split(rows[::every], SPLITS, axis=1)
    for ch, expect in zip(CHANNELS, cols, strict=True):
        assert back.signals[ch.topic].tobytes() == np.ascontiguousarray(expect).tobytes()
    assert [e.message for e in back.events] == [e.message for evs in events.values() for e in evs]


def test_kernel_compiled_and_interpreted_and_numpy_give_one_file(
    rows: np.ndarray, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from controllers import jit

    jit.compile_kernels()  # the compiled kernel is one of the paths compared
    assert jit.is_compiled()
    info = _info(127.9, 0, 400)
    plan = _plan(401, 7)
    events = _events(plan, 7)
    files = {}
    for name, use_kernel in (("numpy", False), ("compiled", True)):
        files[name] = _write(tmp_path / f"{name}.mcap", info, rows, plan, events,
                             per_sample=False, use_kernel=use_kernel, chunk_size=8000)  # fmt: skip
    write, _ = mcap_blocks._samples_kernel()
    plain = write.py_func  # the kernel as plain Python, as before compile_kernels()
    monkeypatch.setattr(mcap_blocks, "_samples_kernel", lambda: (plain, False))
    files["interpreted"] = _write(tmp_path / "interpreted.mcap", info, rows, plan, events,
                                  per_sample=False, use_kernel=True, chunk_size=8000)  # fmt: skip
    assert files["numpy"] == files["compiled"] == files["interpreted"]


@pytest.mark.parametrize("use_kernel", [False, True])
def test_block_with_the_chunk_writer_thread_gives_the_same_file(
    rows: np.ndarray, tmp_path: Path, use_kernel: bool
) -> None:
    info = _info(0.0, EPOCH_NS)
    plan = [("block", k, min(500, len(rows) - k)) for k in range(0, len(rows), 500)]
    files = [
        _write(tmp_path / f"{thread}.mcap", info, rows, plan, {}, per_sample=False,
               use_kernel=use_kernel, chunk_size=64 * 1024, compress_in_thread=thread)
        for thread in (True, False)
    ]  # fmt: skip
    ref = _write(tmp_path / "ref.mcap", info, rows, plan, {}, per_sample=True,
                 chunk_size=64 * 1024, compress_in_thread=False)  # fmt: skip
    assert files[0] == files[1] == ref


def test_flush_once_per_block_keeps_the_file_complete(rows: np.ndarray, tmp_path: Path) -> None:
    # a flush after every block: other chunk boundaries than per sample, the same samples
    path = tmp_path / "flushed.mcap"
    rec = McapRecorder(path, flush_interval_s=1e-9)
    info = _info(0.0, EPOCH_NS)
    rec.start(info)
    for k0 in range(0, len(rows), 300):
        rec.sample_block(k0, rows[k0 : k0 + 300])
    rec.finish("completed")
    assert read_with_python_mcap(path).n_chunks == -(-len(rows) // 300)
    back = read_run(path, recover=False)
    assert back.signals["/auv/state"].tobytes() == np.ascontiguousarray(rows[:, :18]).tobytes()


def test_republished_messages_equal_protobufs_serialization(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the world -> ned, hull and path bytes are built from templates; protobuf's own
    # serialization (the fallback) must give the same file
    info = synthetic_run_info(2500, t0=0.5)
    drive([McapRecorder(tmp_path / "templates.mcap", flush_interval_s=NO_FLUSH)], info)
    monkeypatch.setattr(DisplaySchedule, "_checked_templates", lambda self: None)
    drive([McapRecorder(tmp_path / "protobuf.mcap", flush_interval_s=NO_FLUSH)], info)
    assert (tmp_path / "templates.mcap").read_bytes() == (tmp_path / "protobuf.mcap").read_bytes()


@pytest.mark.parametrize("use_kernel", [False, True])
def test_other_channel_sets_work_too(tmp_path: Path, use_kernel: bool) -> None:
    from cosim.observer import Channel

    base = synthetic_run_info(600)
    odd = Channel("/extra/odd", ("tau_total[0]", "2nd", "a-b"))
    info = dataclasses.replace(base, channels=(*base.channels[:3], odd))
    widths = [len(ch.fields) for ch in info.channels]
    rng = np.random.default_rng(5)
    rows = rng.normal(size=(601, sum(widths)))
    rows[:, 3:6] *= 0.5  # angles
    splits = np.cumsum(widths)[:-1].tolist()
    files = []
    for per_sample in (True, False):
        rec = McapRecorder(tmp_path / f"{per_sample}.mcap", chunk_size=30_000,
                           flush_interval_s=NO_FLUSH)  # fmt: skip
        rec.start(info)
        rec._use_kernel = use_kernel
        for k0 in range(0, 601, 97):
            if per_sample:
                for k in range(k0, min(k0 + 97, 601)):
                    rec.sample(k, np.split(rows[k], splits))
            else:
                rec.sample_block(k0, rows[k0 : k0 + 97])
        rec.finish("completed")
        files.append((tmp_path / f"{per_sample}.mcap").read_bytes())
    assert files[0] == files[1]
    back = read_run(tmp_path / "False.mcap")
    assert back.signals["/extra/odd"].tobytes() == np.ascontiguousarray(rows[:, -3:]).tobytes()


def test_log_times_past_int64_go_per_sample(rows: np.ndarray, tmp_path: Path) -> None:
    info = _info(0.0, (1 << 63) - 10**9)  # log times cross 2**63 ns after 1 s
    plan = [("block", 0, 200)]
    a = _write(tmp_path / "a.mcap", info, rows, plan, {}, per_sample=True)
    b = _write(tmp_path / "b.mcap", info, rows, plan, {}, per_sample=False)
    assert a == b


def _started(tmp_path: Path) -> McapRecorder:
    rec = McapRecorder(tmp_path / "bad.mcap")
    rec.start(synthetic_run_info(100))
    return rec


@pytest.mark.parametrize(
    ("block", "match"),
    [
        (np.zeros((3, N_FIELDS - 1)), r"shape \(m, 82\).*got \(3, 81\)"),
        (np.zeros(N_FIELDS), r"shape \(m, 82\).*got \(82,\)"),
        (np.zeros((3, N_FIELDS), dtype=np.float32), "float64 values, got float32"),
        (np.zeros((3, N_FIELDS), dtype=">f8"), "float64 values, got >f8"),
        (np.zeros((6, N_FIELDS))[::2], "C-contiguous"),
        (np.zeros((N_FIELDS, 3)).T, "C-contiguous"),
        ([[0.0] * N_FIELDS], "numpy array, got list"),
    ],
)
def test_bad_blocks_are_refused_naming_the_problem(tmp_path: Path, block, match: str) -> None:  # noqa: ANN001
    rec = _started(tmp_path)
    mem = InMemoryRecorder()
    mem.start(synthetic_run_info(100))
    for r in (rec, mem):
        with pytest.raises(RecordingError, match=match):
            r.sample_block(0, block)
    rec.finish("failed")


def test_block_k_order_and_life_cycle_are_checked(tmp_path: Path) -> None:
    rec = McapRecorder(tmp_path / "order.mcap")
    block = np.zeros((4, N_FIELDS))
    with pytest.raises(RecordingError, match="outside start"):
        rec.sample_block(0, block)
    rec.start(synthetic_run_info(100))
    rec.sample_block(0, block)
    with pytest.raises(RecordingError, match="sample_block k0=3 after k=3"):
        rec.sample_block(3, block)
    with pytest.raises(RecordingError, match="k=2 after k=3"):
        rec.sample(2, np.split(block[0], SPLITS))
    with pytest.raises(RecordingError, match="k0 must be an integer, got 4.0"):
        rec.sample_block(4.0, block)  # type: ignore[arg-type]
    with pytest.raises(RecordingError, match="k0 must be an integer, got True"):
        rec.sample_block(True, block)
    rec.sample_block(np.int64(4), block)
    rec.sample_block(8, block[:0])  # nothing to write
    rec.finish("completed")
    with pytest.raises(RecordingError, match="outside start"):
        rec.sample_block(20, block)
    assert read_run(tmp_path / "order.mcap").t.shape == (8,)


def test_infinite_angle_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    rec = _started(tmp_path)
    block = np.zeros((10, N_FIELDS))
    block[6, 5] = np.inf  # psi of sample 6, a sample with transforms (every 3rd)
    with pytest.raises(RecordingError, match=r"k=6: an angle of /auv/state is infinite"):
        rec.sample_block(0, block)
    rec.sample_block(0, block[:5])  # the refused block left nothing behind
    with pytest.raises(RecordingError, match=r"k=6: an angle of /auv/state is infinite"):
        rec.sample(6, np.split(block[6], SPLITS))  # per sample: the same refusal
    rec.finish("completed")
    assert read_run(tmp_path / "bad.mcap").t.shape == (5,)  # neither left anything behind


def test_memory_recorder_block_equals_per_sample(rows: np.ndarray) -> None:
    info = _info(0.0, EPOCH_NS)
    per_row, blocks = InMemoryRecorder(), InMemoryRecorder()
    for rec in (per_row, blocks):
        rec.start(info)
    for k, row in enumerate(rows[:1000]):
        per_row.sample(k, np.split(row, SPLITS))
    for _, k0, m in _plan(1000, 4):
        blocks.sample_block(k0, rows[k0 : k0 + m])
    a, b = per_row.data(), blocks.data()
    np.testing.assert_array_equal(a.t, b.t)
    for topic in a.signals:
        assert a.signals[topic].tobytes() == b.signals[topic].tobytes()
    with pytest.raises(RecordingError, match="k=999 after k=999"):
        blocks.sample_block(999, rows[:2])


def test_memory_recorder_block_beyond_n_steps_keeps_what_fits(rows: np.ndarray) -> None:
    rec = InMemoryRecorder()
    rec.start(_info(0.0, 0, n_steps=9))  # 10 samples
    rec.sample_block(0, rows[:6])
    with pytest.raises(RecordingError, match="more than n_steps \\+ 1 = 10 samples"):
        rec.sample_block(6, rows[6:12])
    data = rec.data()
    assert data.t.shape == (10,)
    assert data.signals["/auv/state"].tobytes() == np.ascontiguousarray(rows[:10, :18]).tobytes()
