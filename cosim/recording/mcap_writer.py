"""MCAP recorder: protobuf signal topics, Foxglove 3-D topics, crash-safe chunks.

This is the recorder policy: which topics (the plan of :mod:`cosim.recording.plan`),
what goes in them, when the display topics are republished. The records themselves
are written by :class:`cosim.recording.mcap_format.McapFile`: header (profile ""), the
run metadata record ``auv_cosim.run``, the scenario metadata records and attachments,
schemas and channels, then zstd-compressed chunks with their message indexes. At
:meth:`McapRecorder.finish`: the run summary metadata record ``auv_cosim.summary``,
the data end record, and the summary section, footer and closing magic.

Integrity: MCAP gives chunks, attachments and the summary section a CRC but not the
schema, channel and metadata records before the chunks, so the summary record carries
``records_sha256`` (:data:`DIGEST_KEY`): the SHA-256 of every schema, channel and metadata
record (opcode, length and content) written before it, followed by the summary record's
own content without that entry. :func:`cosim.recording.read_run` recomputes it.

Crash safety: everything before the first chunk is flushed at ``start``; the open
chunk is closed and the file flushed about once per ``flush_interval_s`` of wall
time, so a writer killed with SIGKILL leaves a file whose complete chunks
:func:`cosim.recording.read_run` recovers.

Speed: each sample writes one message per signal channel (the vehicle's ``/tf``
transforms only every few samples, at ``tf_rate_hz``). Their wire layout is fixed (see
:class:`~cosim.recording.schemas.FixedLayout`), so the message bodies live in one
preallocated buffer per timestamp length: a sample writes all its doubles in place
with one indexed numpy assignment, and the frame of the sample is ``var.join(items)``,
``var`` being the bytes that change per message (sequence, log time, publish time,
encoded timestamp) and ``items`` the constant record heads and the bodies. The open
chunk is one buffer, reused from chunk to chunk. Message indexes are derived from the
frame offsets, and the chunk compressed and written, on a worker thread (zstd and file
writes release the GIL). This is about 6x faster than protobuf objects written with
``mcap.writer.Writer.add_message`` (see ``benchmarks/bench_recording.py``).

:meth:`McapRecorder.sample_block` writes many samples at once (a C-contiguous (m, 82)
float64 block from the master's compiled loop) and gives the same file: it checks the
block, picks the samples written (``every``), writes them per sample if a log time
exceeds int64 ns, and otherwise hands them to :class:`cosim.recording.mcap_blocks.BlockWriter`,
which lays out and writes them into the open chunk (see :mod:`cosim.recording.mcap_blocks`:
numpy layout, a numba kernel or numpy templates). Both paths share this module's frame
templates (:class:`_Template`), chunk buffer, indexes and republished messages.
"""

from __future__ import annotations

import json
import math
import os
import struct
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import zstandard
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from cosim import __version__
from cosim.channels import HULL_TOPIC, LOG_TOPIC, PATH_TOPIC, TF_TOPIC
from cosim.errors import RecordingError
from cosim.observer import STATE_FIELDS_PREFIX, STATE_TOPIC, Event, RunInfo
from cosim.recording import scene, varint
from cosim.recording.mcap_blocks import _MAX_BLOCK_NS, BlockWriter
from cosim.recording.mcap_format import ChunkJob, McapFile
from cosim.recording.mcap_records import MAGIC, OP_HEADER, OP_MESSAGE, record, string, string_map
from cosim.recording.mcap_records import MESSAGE_RECORD_HEAD as MSG_HEAD
from cosim.recording.memory import check_block
from cosim.recording.plan import (
    DIGEST_KEY,
    FIELDS_KEY,
    RESERVED_RECORDS,
    RUN_RECORD,
    SUMMARY_RECORD,
    display_topics,
    signal_topics,
)
from cosim.recording.schemas import FixedLayout, TimestampEncoder

__all__ = [
    "DIGEST_KEY",
    "CHUNK_COMPRESSION",
    "FIELDS_KEY",
    "HULL_TOPIC",
    "LOG_TOPIC",
    "PATH_TOPIC",
    "RUN_RECORD",
    "SUMMARY_RECORD",
    "TF_TOPIC",
    "THREAD_MIN_CPUS",
    "McapRecorder",
    "usable_cpus",
]

_SEQ_TIMES = struct.Struct("<IQQ")  # sequence, log time, publish time

#: Default zstd parameters of the chunks: zstd's level-3 strategy (dfast) with 4-byte
#: matches and a 4 MiB window (level 3 uses 5-byte matches and 2 MiB). The shorter
#: matches catch the leading bytes a double shares with the same field one frame
#: earlier: ratio 2.36 against 2.19 for level 1 on a real run. Hash tables of 2^16 and
#: 2^14 entries (level 3: 2^17 and 2^16) stay in the CPU's cache: on a 600 s run's chunks
#: 3.5 instead of 4.1 us per sample (zstd is the largest part of a compiled closed-loop
#: step) for 0.9 % more bytes (492 against 487 B per sample). The optimal parsers (btopt
#: and up, ratio 2.8) compress at 10-20 MB/s and would slow a run down about twofold.
#: ``benchmarks/bench_recording.py --size`` prints the comparison.
CHUNK_COMPRESSION = zstandard.ZstdCompressionParameters(
    strategy=zstandard.STRATEGY_DFAST,
    window_log=22,
    hash_log=16,
    chain_log=14,
    search_log=1,
    min_match=4,
    target_length=0,
)

#: CPUs a process needs before the chunks go to a worker thread by default.
THREAD_MIN_CPUS = 3


def usable_cpus() -> int:
    """Return the CPUs this process may run on (its affinity where the OS tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class _Template:
    """The frame of one sample for one timestamp length ``ts_len`` (see module docstring).

    A frame is ``var.join(items)``: ``var`` holds what changes with every message of a
    sample (sequence, log time, publish time, the encoded timestamp); ``items`` are
    slices of one buffer holding the constant record heads and the message bodies.
    The doubles of all signal channels are written into that buffer with one indexed
    assignment through a float64 view of stride 1 byte (their byte offsets are
    arbitrary, hence the unusual stride).
    """

    def __init__(
        self, layouts: list[FixedLayout[Any]], channel_ids: list[int], ts_len: int
    ) -> None:
        parts: list[bytes] = []
        rel, body_at, cuts = [], [], [0]
        pos_frame = pos_buf = 0
        for layout, cid in zip(layouts, channel_ids, strict=True):
            data_len = ts_len + len(layout.body)
            head = struct.pack("<BQH", OP_MESSAGE, 22 + data_len, cid)
            rel.append(pos_frame)
            pos_frame += 31 + data_len
            parts += [head, layout.body]
            pos_buf += len(head)
            cuts.append(pos_buf)  # var goes here, between the head and the body
            body_at.append(pos_buf)
            pos_buf += len(layout.body)
        cuts.append(pos_buf)
        self.size = pos_frame
        #: offset of each message record within the frame
        self.rel = np.asarray(rel, dtype=np.int64)
        self.buf = bytearray(b"".join(parts))
        mv = memoryview(self.buf)
        self.items = [mv[a:b] for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
        #: float64 view with a stride of one byte: element i is the double at byte i
        self.bytewise = np.ndarray(
            (len(self.buf) - 7,), dtype="<f8", buffer=self.buf, offset=0, strides=(1,)
        )
        #: byte offsets of the signal channels' doubles, channels in order
        self.positions = np.concatenate(
            [at + lay.offsets for at, lay in zip(body_at, layouts, strict=True)]
        ).astype(np.intp)


#: Room in a chunk buffer beyond chunk_size (the sample that fills the chunk) [B].
_CHUNK_SLACK = 1 << 16
#: Tag of ``SceneUpdate.entities`` (field 2, length-delimited): the hull's one entity.
_HULL_ENTITY = b"\x12"


def _timestamp_field(t_ns: int) -> bytes:
    """Encode field 1 ``google.protobuf.Timestamp timestamp`` as protobuf does (t_ns >= 0).

    Zero ``seconds`` or ``nanos`` are left out (proto3), unlike :class:`TimestampEncoder`,
    which writes both; this is the encoding of the foxglove messages serialized by protobuf.
    """
    s, ns = divmod(t_ns, 1_000_000_000)
    inner = (b"\x08" + varint.encode(s) if s else b"") + (
        b"\x10" + varint.encode(ns) if ns else b""
    )
    return b"\x0a" + bytes((len(inner),)) + inner


class McapRecorder:
    """Record a run to an MCAP file (implements :class:`cosim.observer.Recorder`).

    Parameters
    ----------
    path : str or Path
        Output file (overwritten).
    chunk_size : int, optional
        Uncompressed bytes after which the open chunk is closed [B].
    flush_interval_s : float, optional
        Wall time between flushes (close the open chunk, flush the file) [s].
    compression_level : int or None, optional
        zstd level of the chunks; None (default) uses :data:`CHUNK_COMPRESSION`,
        parameters tuned for these files (see ``benchmarks/bench_recording.py``).
    tf_rate_hz : float, optional
        Rate of the vehicle's transforms on ``/tf`` (ned -> auv, world -> auv_level),
        a display topic: every ``max(1, round(1 / (tf_rate_hz * dt)))``-th sample
        (34 Hz at dt = 0.01 s with the default 30 Hz). Every signal topic keeps
        every recorded sample.
    every : int, optional
        Record every ``every``-th sample only (k = 0, every, 2·every, ...); 1 keeps
        all. Replay reads such files; ``--verify`` needs every sample.
    republish_period_s : float, optional
        Simulation time between republications of the static world -> ned
        transform and the hull model [s] (late joiners see them).
    path_period_s : float, optional
        Simulation time between republications of the planned path [s]; it is also
        published at the first sample.
    max_path_poses : int, optional
        Upper bound of the planned path's pose count.
    compress_in_thread : bool or None, optional
        Compress and write closed chunks on a worker thread (zstd and the file
        writes release the GIL, so they overlap the simulation when a core is free).
        None (default): a worker thread only when this process may use more than
        :data:`THREAD_MIN_CPUS` - 1 CPUs; on two shared cores the thread's hand-offs
        cost more than they overlap (``benchmarks/bench_cosim.py`` prints both).
        Chunks are written in order either way, the same bytes.

    Notes
    -----
    Topics: one per channel (protobuf ``auv_cosim.<Name>``, a ``timestamp`` and one
    double per field), ``/tf`` (``foxglove.FrameTransform``: world -> ned static,
    ned -> auv and world -> auv_level from eta at ``tf_rate_hz``),
    ``/auv/hull`` (``foxglove.SceneUpdate``),
    ``/auv/planned_path`` (``foxglove.PosesInFrame``), ``/log`` (``foxglove.Log``,
    one per event). log_time = publish_time = ``info.time_ns(k)`` = every
    message's own ``timestamp``.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_size: int = 4 << 20,
        flush_interval_s: float = 1.0,
        compression_level: int | None = None,
        tf_rate_hz: float = 30.0,
        every: int = 1,
        republish_period_s: float = 1.0,
        path_period_s: float = 10.0,
        max_path_poses: int = 1000,
        compress_in_thread: bool | None = None,
    ) -> None:
        for name, value in (
            ("chunk_size", chunk_size),
            ("flush_interval_s", flush_interval_s),
            ("republish_period_s", republish_period_s),
            ("path_period_s", path_period_s),
            ("max_path_poses", max_path_poses),
            ("tf_rate_hz", tf_rate_hz),
        ):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise RecordingError(
                    f"McapRecorder: {name} must be a finite number > 0, got {value!r}"
                )
        self.path = Path(path)
        self.chunk_size = int(chunk_size)
        self.flush_interval_s = float(flush_interval_s)
        self.republish_period_s = float(republish_period_s)
        self.path_period_s = float(path_period_s)
        self.max_path_poses = int(max_path_poses)
        if not (isinstance(every, int) and not isinstance(every, bool) and every >= 1):
            raise RecordingError(f"McapRecorder: every must be an integer >= 1, got {every!r}")
        self.compression_level = None if compression_level is None else int(compression_level)
        self.tf_rate_hz = float(tf_rate_hz)
        self.every = every
        if compress_in_thread is None:
            compress_in_thread = usable_cpus() >= THREAD_MIN_CPUS
        self.compress_in_thread = bool(compress_in_thread)
        self._out: McapFile | None = None
        self._info: RunInfo | None = None
        #: block path: None = the kernel when compiled, else numpy; True/False force one
        self._use_kernel: bool | None = None
        self._last_k: float = math.inf  # sample() refuses every k until start()

    # ------------------------------------------------------------------ Recorder
    def start(self, info: RunInfo) -> None:
        """Open the file and write header, metadata, attachments, schemas, channels."""
        if self._out is not None:
            raise RecordingError(f"{self.path}: start() called twice")
        if not info.channels or info.channels[0].topic != STATE_TOPIC:
            raise RecordingError(f"{self.path}: channels[0] must be {STATE_TOPIC!r}")
        if tuple(info.channels[0].fields[:12]) != STATE_FIELDS_PREFIX:
            raise RecordingError(
                f"{self.path}: the first 12 fields of {STATE_TOPIC} must be {STATE_FIELDS_PREFIX}"
            )
        topics = [ch.topic for ch in info.channels]
        reserved = {TF_TOPIC, HULL_TOPIC, PATH_TOPIC, LOG_TOPIC}
        if len(set(topics)) != len(topics) or reserved & set(topics):
            raise RecordingError(
                f"{self.path}: channel topics must be unique and not one of {sorted(reserved)}"
            )
        for name, rec in info.metadata.items():
            if name in RESERVED_RECORDS:
                raise RecordingError(f"{self.path}: metadata name {name!r} is reserved")
            if not all(isinstance(k, str) and isinstance(v, str) for k, v in rec.items()):
                raise RecordingError(f"{self.path}: metadata record {name!r} must map str to str")
        for name, data in info.attachments.items():
            if not isinstance(data, bytes | bytearray | memoryview):
                raise RecordingError(f"{self.path}: attachment {name!r} must be bytes")
        dt_ns = round(info.dt * 1e9)
        if dt_ns <= 0 or info.time_ns(0) < 0:
            raise RecordingError(f"{self.path}: need dt >= 1 ns and a log time >= 0 at t0")
        out = McapFile(
            self.path,
            compression=(
                CHUNK_COMPRESSION if self.compression_level is None else self.compression_level
            ),
            compress_in_thread=self.compress_in_thread,
        )
        out.open()
        self._out = out
        try:
            self._begin(info, dt_ns)
        except BaseException:
            out.close()
            self._out = None
            raise

    def _begin(self, info: RunInfo, dt_ns: int) -> None:
        """Write everything before the first chunk (the file is open)."""
        out = self._out
        assert out is not None
        topics = [ch.topic for ch in info.channels]
        self._info = info
        self._loose: dict[int, list[Any]] = {}  # (t, offset) tuples or (n, 2) arrays
        self._n_samples = 0
        self._n_events = 0
        self._first_time: int | None = None
        self._last_time = 0
        self._last_k = -1
        self._dt_ns = dt_ns
        self._base_ns = info.time_ns(0)
        self._ts = TimestampEncoder()

        out.write(MAGIC)
        out.write(record(OP_HEADER, string("") + string(f"auv-cosim/{__version__}")))
        out.add_metadata(
            RUN_RECORD,
            {
                "name": info.name,
                "t0": repr(float(info.t0)),
                "dt": repr(float(info.dt)),
                "n_steps": str(int(info.n_steps)),
                "epoch_ns": str(int(info.epoch_ns)),
                "topics": json.dumps(topics),
                "writer": f"auv-cosim {__version__}",
                # the sample stride, so a reader can check k = 0, every, 2·every, ...
                **({"every": str(self.every)} if self.every != 1 else {}),
            },
        )
        for name, rec in info.metadata.items():
            out.add_metadata(name, dict(rec))
        for name, data in info.attachments.items():
            out.add_attachment(name, bytes(data), self._base_ns)

        # one message type per channel, then the display topics (the topic plan)
        layouts: list[FixedLayout[Any]] = []
        frame_cids: list[int] = []
        for sig in signal_topics(info):
            sid = self._schema(sig.schema_name, sig.schema)
            frame_cids.append(self._channel(sig.topic, sid, sig.metadata))
            layouts.append(sig.layout)
        cids = {}
        for disp in display_topics():
            sid = self._schema(disp.schema_name, disp.schema)
            cids[disp.topic] = self._channel(disp.topic, sid)
        self._tf_cid, self._hull_cid = cids[TF_TOPIC], cids[HULL_TOPIC]
        self._path_cid, self._log_cid = cids[PATH_TOPIC], cids[LOG_TOPIC]

        self._layouts = layouts
        self._frame_cids = frame_cids
        self._templates: dict[int, _Template] = {}
        self._n_channels = len(info.channels)
        self._cat = np.empty(sum(len(ch.fields) for ch in info.channels), dtype=np.float64)
        self._path_msg = scene.planned_path(info.path_ned, self.max_path_poses)
        self._hull_msg = SceneUpdate.FromString(scene.hull_scene_update(0))
        self._rep_templates = self._republished_templates()
        self._republish_every = max(1, round(self.republish_period_s / info.dt))
        self._path_every = max(1, round(self.path_period_s / info.dt))
        self._next_republish = 0
        self._next_path = 0
        self._tf_every = max(1, round(1.0 / (self.tf_rate_hz * info.dt)))
        self._next_tf = 0
        self._blocks = BlockWriter(self)  # the block path (sample_block)
        out.frame_cids = frame_cids
        self._open_chunk()
        out.flush_now()
        self._last_flush = time.monotonic()
        out.start_worker()

    def _schema(self, name: str, data: bytes) -> int:
        assert self._out is not None
        return self._out.add_schema(name, data)

    def _channel(self, topic: str, schema_id: int, meta: dict[str, str] | None = None) -> int:
        assert self._out is not None
        cid = self._out.add_channel(topic, schema_id, meta)
        self._loose[cid] = []
        return cid

    def _open_chunk(self) -> None:
        # the open chunk's records are written into one buffer, reused from chunk to
        # chunk (see McapFile.chunk_buffer); the frame index is the per-sample lists
        # below, preceded by the segments (lists or arrays) sealed in chunk order when a
        # block was written
        assert self._out is not None
        self._buf = self._out.chunk_buffer(self.chunk_size + _CHUNK_SLACK)
        self._mv = memoryview(self._buf)
        self._chunk_len = 0
        self._frame_segs: list[tuple[Any, Any, Any]] = []
        self._frames_t: list[int] = []
        self._frames_off: list[int] = []
        self._frames_len: list[int] = []
        self._chunk_t0: int | None = None
        self._chunk_t1 = 0
        self._loose = {cid: [] for cid in self._loose}

    def _loose_message(self, cid: int, t_ns: int, data: bytes, seq: int = 0) -> None:
        """Append one message outside the frame to the open chunk."""
        off = self._chunk_len
        head = MSG_HEAD.pack(OP_MESSAGE, 22 + len(data), cid, seq & 0xFFFFFFFF, t_ns, t_ns)
        self._put(head)
        self._put(data)
        self._loose[cid].append((t_ns, off))
        self._out.counts[cid] += 1  # type: ignore[union-attr]
        self._note_time(t_ns)

    def _put(self, data: bytes | memoryview) -> None:
        """Append ``data`` to the open chunk."""
        at = self._chunk_len
        end = at + len(data)
        if end > len(self._buf):
            self._grow(end)
        self._mv[at:end] = data
        self._chunk_len = end

    def _grow(self, size: int) -> None:
        """Move the open chunk to a buffer of at least ``size`` bytes (events overflowing it)."""
        buf = bytearray(max(size, 2 * len(self._buf)))
        buf[: self._chunk_len] = self._mv[: self._chunk_len]
        self._buf, self._mv = buf, memoryview(buf)

    def _note_time(self, t_ns: int) -> None:
        """Widen the time ranges of the open chunk and of the file to ``t_ns``."""
        self._chunk_t0 = t_ns if self._chunk_t0 is None else min(self._chunk_t0, t_ns)
        self._chunk_t1 = max(self._chunk_t1, t_ns)
        self._first_time = t_ns if self._first_time is None else min(self._first_time, t_ns)
        self._last_time = max(self._last_time, t_ns)

    def _close_chunk(self) -> None:
        """Hand the open chunk to the chunk writer (worker thread or inline)."""
        if not self._chunk_len:
            return
        rel_by_len = np.zeros(
            (max(self._templates, default=0) + 1, len(self._frame_cids)), np.uint64
        )
        for L, tpl in self._templates.items():
            rel_by_len[L] = tpl.rel
        job = ChunkJob(
            raw=self._mv[: self._chunk_len],
            buffer=self._buf,
            t0=self._chunk_t0 or 0,
            t1=self._chunk_t1,
            frames=[*self._frame_segs, (self._frames_t, self._frames_off, self._frames_len)],
            rel_by_len=rel_by_len,
            loose=self._loose,
        )
        self._open_chunk()
        assert self._out is not None
        self._out.submit(job)

    def flush(self) -> None:
        """Close the open chunk and flush the file (complete chunks survive a crash).

        With the chunk writer thread the flush happens as soon as the thread has
        written the chunks handed to it before.
        """
        if self._out is None:
            return
        self._close_chunk()
        self._out.flush()
        self._last_flush = time.monotonic()

    def _template(self, ts_len: int) -> _Template:
        tpl = _Template(self._layouts, self._frame_cids, ts_len)
        self._templates[ts_len] = tpl
        return tpl

    def sample(self, k: int, values: Sequence[np.ndarray]) -> None:
        """Write sample ``k``: one message per channel (and the vehicle's transforms in turn).

        Parameters
        ----------
        k : int
            Sample index, strictly increasing; log time ``info.time_ns(k)``.
        values : sequence of (n_fields,) ndarray
            One row per channel, in the order of ``info.channels``.
        """
        if k <= self._last_k:
            if self._out is None:
                raise RecordingError(f"{self.path}: sample() called outside start() ... finish()")
            raise RecordingError(f"{self.path}: sample k={k} after k={self._last_k}")
        if k % self.every:
            return
        t_ns = self._base_ns + k * self._dt_ns
        if k >= self._next_republish:
            self._republish(k, t_ns)
        ts = self._ts(t_ns)
        tpl = self._templates.get(len(ts)) or self._template(len(ts))
        var = _SEQ_TIMES.pack(k & 0xFFFFFFFF, t_ns, t_ns) + ts
        try:
            tpl.bytewise[tpl.positions] = np.concatenate(values, out=self._cat)
        except (ValueError, IndexError, TypeError) as exc:
            self._check_values(values)
            raise RecordingError(f"{self.path}: bad sample k={k}: {exc}") from exc
        self._frames_t.append(t_ns)
        self._frames_off.append(self._chunk_len)
        self._frames_len.append(len(ts))
        end = self._chunk_len + tpl.size
        if end > len(self._buf):
            self._grow(end)
        self._mv[self._chunk_len : end] = var.join(tpl.items)
        self._chunk_len = end
        if self._chunk_t0 is None or t_ns < self._chunk_t1:
            self._note_time(t_ns)
        else:
            self._chunk_t1 = self._last_time = t_ns
        self._n_samples += 1
        self._last_k = k
        if k >= self._next_tf:
            body, level = scene.vehicle_transforms(t_ns, values[0][:6].tolist())
            self._loose_message(self._tf_cid, t_ns, body)
            self._loose_message(self._tf_cid, t_ns, level)
            self._next_tf = k + self._tf_every
        if self._chunk_len >= self.chunk_size:
            self._close_chunk()
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def sample_block(self, k0: int, block: np.ndarray) -> None:
        """Write samples ``k0 .. k0 + m - 1``, one per row of ``block``.

        The file is byte for byte the one ``sample(k0 + i, rows_i)`` for each row in
        order would write (``rows_i`` the channels' slices of ``block[i]``), with one
        difference: the wall-clock flush check (``flush_interval_s``) is made once, after
        the block. Calls of :meth:`sample`, :meth:`sample_block` and :meth:`event` may
        be mixed.

        Parameters
        ----------
        k0 : int
            Sample index of the first row; greater than every k written before.
        block : (m, n_fields) ndarray of float64, C-contiguous
            One row per sample, the fields of ``info.channels`` side by side in order.
        """
        if self._out is None:
            raise RecordingError(f"{self.path}: sample_block() called outside start() ... finish()")
        k0 = check_block(str(self.path), k0, block, self._cat.size)
        if k0 <= self._last_k:
            raise RecordingError(f"{self.path}: sample_block k0={k0} after k={self._last_k}")
        every = self.every
        first = -k0 % every
        rows = block[first::every]  # the samples written (k % every == 0)
        if not len(rows):
            return
        k_first = k0 + first
        if self._base_ns + (k_first + every * (len(rows) - 1)) * self._dt_ns > _MAX_BLOCK_NS:
            splits = np.cumsum([len(ch.fields) for ch in self._info.channels])[:-1]  # type: ignore[union-attr]
            for i, row in enumerate(rows):
                self.sample(k_first + i * every, np.split(row, splits))
            return
        self._blocks.write(self, k_first, rows)
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def _check_values(self, values: Sequence[np.ndarray]) -> None:
        assert self._info is not None
        if len(values) != self._n_channels:
            raise RecordingError(
                f"{self.path}: expected {self._n_channels} channel rows, got {len(values)}"
            )
        for ch, row in zip(self._info.channels, values, strict=True):
            if np.shape(row) != (len(ch.fields),):
                raise RecordingError(
                    f"{self.path}: channel {ch.topic} expects shape ({len(ch.fields)},), "
                    f"got {np.shape(row)}"
                )

    def _republish(self, k: int, t_ns: int) -> None:
        for cid, data in self._republish_messages(k, t_ns):
            self._loose_message(cid, t_ns, data)

    def _republish_messages(self, k: int, t_ns: int) -> list[tuple[int, bytes]]:
        """Return the display messages republished at sample ``k`` (channel, data)."""
        tpl = self._rep_templates
        if tpl is not None:  # the bytes protobuf writes (_republished_templates checks)
            ts = _timestamp_field(t_ns)
            entity = ts + tpl[1]
            ned, hull = ts + tpl[0], _HULL_ENTITY + varint.encode(len(entity)) + entity
        else:
            ned, hull = scene.world_to_ned(t_ns), self._hull_bytes(t_ns)
        msgs = [(self._tf_cid, ned), (self._hull_cid, hull)]
        self._next_republish = k + self._republish_every
        if k >= self._next_path:
            if tpl is not None:
                msgs.append((self._path_cid, ts + tpl[2]))
            else:
                msgs.append((self._path_cid, self._path_bytes(t_ns)))
            self._next_path = k + self._path_every
        return msgs

    def _hull_bytes(self, t_ns: int) -> bytes:
        hull = self._hull_msg
        hull.entities[0].timestamp.seconds, hull.entities[0].timestamp.nanos = divmod(
            t_ns, 1_000_000_000
        )
        return hull.SerializeToString()

    def _path_bytes(self, t_ns: int) -> bytes:
        msg = self._path_msg
        msg.timestamp.seconds, msg.timestamp.nanos = divmod(t_ns, 1_000_000_000)
        return msg.SerializeToString()

    def _republished_templates(self) -> tuple[bytes, bytes, bytes] | None:
        """Return the republished messages as constant bytes after the timestamp, or None.

        Protobuf writes the fields in number order and ``timestamp`` is field 1 of
        ``foxglove.FrameTransform``, ``foxglove.PosesInFrame`` and the hull's
        ``foxglove.SceneEntity``, so each message is its timestamp field followed by the
        bytes of the message without it (the hull: field 2 of ``SceneUpdate`` around the
        entity). Checked here against protobuf at a few times; None if they differ.
        """
        ned = FrameTransform.FromString(scene.world_to_ned(0))
        ned.ClearField("timestamp")
        hull = SceneUpdate()
        hull.CopyFrom(self._hull_msg)
        if len(hull.entities) != 1 or hull.deletions:
            return None
        hull.entities[0].ClearField("timestamp")
        path = PosesInFrame()
        path.CopyFrom(self._path_msg)
        path.ClearField("timestamp")
        tpl = (
            ned.SerializeToString(),
            hull.entities[0].SerializeToString(),
            path.SerializeToString(),
        )
        for t_ns in (0, 1, 10**9, 10**9 + 1, 127 * 10**9 + 16383, 1_700_000_000_123_456_789):
            ts = _timestamp_field(t_ns)
            entity = ts + tpl[1]
            if (
                ts + tpl[0] != scene.world_to_ned(t_ns)
                or _HULL_ENTITY + varint.encode(len(entity)) + entity != self._hull_bytes(t_ns)
                or ts + tpl[2] != self._path_bytes(t_ns)
            ):
                return None
        return tpl

    def event(self, event: Event) -> None:
        """Write one ``foxglove.Log`` on ``/log`` at the log time of sample ``event.k``."""
        if self._out is None:
            raise RecordingError(f"{self.path}: event() called before start()")
        if event.level not in scene.LOG_LEVELS:
            raise RecordingError(
                f"{self.path}: event level {event.level!r} is not one of {sorted(scene.LOG_LEVELS)}"
            )
        t_ns = self._base_ns + event.k * self._dt_ns
        self._loose_message(
            self._log_cid, t_ns, scene.log_message(t_ns, event.level, event.message), self._n_events
        )
        self._n_events += 1

    def finish(self, status: str, message: str = "") -> None:
        """Write the run summary record, the summary section and the footer; close."""
        out = self._out
        if out is None:
            return
        try:
            self._close_chunk()
            out.stop_worker()
            out.raise_worker_error()
            summary = {
                "status": status,
                "message": message,
                "samples": str(self._n_samples),
                "events": str(self._n_events),
                "last_k": str(self._last_k),
            }
            # the digest covers every CRC-less record before this one and this one's own items
            digest = out.digest.copy()
            digest.update(string(SUMMARY_RECORD) + string_map(summary))
            summary[DIGEST_KEY] = digest.hexdigest()
            out.add_metadata(SUMMARY_RECORD, summary)
            counts_by_channel = dict(out.counts)
            for cid in self._frame_cids:
                counts_by_channel[cid] += self._n_samples
            out.finish(counts_by_channel, self._first_time or 0, self._last_time)
        finally:
            out.close()
            self._out = None
            self._last_k = math.inf
            self._blocks.release()  # the block path's scratch
