"""MCAP recorder: what a run's file holds and when each part is written.

This is the recorder policy: which topics (the plan of :mod:`cosim.recording.plan`),
what goes in them, when a chunk closes and the file is flushed. It writes through
:class:`cosim.recording.mcap_format.McapFile` (header, profile ""; the run metadata
record ``auv_cosim.run``, the scenario metadata records and attachments, schemas and
channels, then zstd-compressed chunks with their message indexes) and one
:class:`~cosim.recording.mcap_format.OpenChunk`, the chunk being filled. At
:meth:`McapRecorder.finish`: the run summary metadata record ``auv_cosim.summary``, the
data end record, the summary section, footer and closing magic.

Integrity: MCAP gives chunks, attachments and the summary section a CRC but not the
schema, channel and metadata records, so the summary record carries ``describing_sha256``
(:data:`DIGEST_KEY`): the SHA-256 of every record that says what the data is (schema,
channel, metadata and attachment records: opcode, length and content, in file order; this
writer puts none of them inside chunks) written before it, followed by the summary
record's own content without that entry. :func:`cosim.recording.read_run` recomputes it.
It detects damage and splices; it does not authenticate (anyone can recompute it).

Crash safety: everything before the first chunk is flushed at ``start``; the open
chunk is closed and the file flushed about once per ``flush_interval_s`` of wall
time, so a writer killed with SIGKILL leaves a file whose complete chunks
:func:`cosim.recording.read_run` recovers.

Speed: each sample writes one message per signal channel (the vehicle's ``/tf``
transforms only every few samples, at ``tf_rate_hz``; the other display topics now and
then: :class:`~cosim.recording.display.DisplaySchedule`). Their wire layout is fixed, so
a sample is one frame (:class:`~cosim.recording.frames.FrameTemplate`): its doubles go
into a preallocated buffer with one indexed numpy assignment, and the frame's bytes are
``var.join(items)``, ``var`` being the bytes that change per message (sequence, log
time, publish time, encoded timestamp) and ``items`` the constant record heads and the
bodies. Message indexes are derived from the frame offsets, and the chunk compressed and
written, on a worker thread (zstd and file writes release the GIL) or inline. This is
about 6x faster than protobuf objects written with ``mcap.writer.Writer.add_message``
(see ``benchmarks/bench_recording.py``).

:meth:`McapRecorder.sample_block` writes many samples at once (a C-contiguous (m, 82)
float64 block from the master's compiled loop) and gives the same file: it checks the
block, picks the samples written (``every``), writes them per sample if a log time
exceeds int64 ns, and otherwise hands them to :class:`cosim.recording.mcap_blocks.BlockWriter`,
which lays them out and writes them into the same open chunk, from the same frame
templates and display schedule.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import zstandard

from cosim import __version__
from cosim.channels import (
    DISPLAY_TOPICS,
    HULL_TOPIC,
    LOG_TOPIC,
    PATH_TOPIC,
    TF_LEVEL_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
)
from cosim.errors import RecordingError
from cosim.observer import STATE_FIELDS_PREFIX, STATE_TOPIC, Event, RunInfo
from cosim.recording import scene
from cosim.recording.display import DisplaySchedule
from cosim.recording.frames import FrameTemplates
from cosim.recording.mcap_blocks import MAX_BLOCK_NS, BlockWriter
from cosim.recording.mcap_format import McapFile, OpenChunk
from cosim.recording.mcap_records import MAX_CHUNK_BYTES, MESSAGE_SEQ_TIMES, string, string_map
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

#: Default zstd parameters of the chunks: zstd's fastest strategy (that of levels 1 and
#: below) with 4-byte matches, a 4 MiB window and a hash table of 2^14 entries (level 1:
#: 6-byte matches, 2^13 entries). The short matches catch the leading bytes a double shares
#: with the same field one frame earlier. On a 600 s run's chunks (1169 raw bytes per
#: sample), in one run: 534 B per sample at 2.3 us of zstd; level 1 591 B at 2.0 us; the
#: same with 2^16 entries 514 B at 2.6 us; the level-3 strategy (dfast) with 2^16 entries
#: 500 B at 3.3 us. That last was the default until the chunk writer thread (below) made
#: zstd the pace of a recording run on two cores: a thread slower than the simulation
#: holds the run back at its end (``benchmarks/bench_cosim.py``). The optimal parsers
#: (btopt and up, ratio 2.8) compress at 10-20 MB/s. ``benchmarks/bench_recording.py
#: --size`` prints a comparison.
CHUNK_COMPRESSION = zstandard.ZstdCompressionParameters(
    strategy=zstandard.STRATEGY_FAST,
    window_log=22,
    hash_log=14,
    chain_log=14,
    search_log=1,
    min_match=4,
    target_length=0,
)

#: CPUs a process needs before the chunks go to a worker thread by default.
THREAD_MIN_CPUS = 2


def usable_cpus() -> int:
    """Return the CPUs this process may run on (its affinity where the OS tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


#: Room in a chunk buffer beyond chunk_size (the sample that fills the chunk) [B].
_CHUNK_SLACK = 1 << 16
#: Media type of an attachment by its name's suffix (else application/octet-stream).
_MEDIA_TYPES = {
    ".toml": "application/toml",
    ".xml": "application/xml",
    ".json": "application/json",
    ".txt": "text/plain",
    ".csv": "text/csv",
    ".md": "text/markdown",
}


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
        Rate of the vehicle's transforms on ``/tf`` (ned -> auv) and ``/tf_level``
        (world -> auv_level), display topics: every
        ``max(1, round(1 / (tf_rate_hz * dt)))``-th sample (34 Hz at dt = 0.01 s with the
        default 30 Hz). Every signal topic keeps every recorded sample.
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
        None (default): a worker thread when this process may use at least
        :data:`THREAD_MIN_CPUS` CPUs. The master's compiled loop runs without the GIL,
        so the thread's Python parts (message indexes, records) run beside it; on one
        CPU the thread would only take turns with the simulation
        (``benchmarks/bench_cosim.py`` prints both).
        Chunks are written in order either way, the same bytes.

    Notes
    -----
    Topics: one per channel (protobuf ``auv_cosim.<Name>``, a ``timestamp`` and one
    double per field), ``foxglove.FrameTransform`` one pair per topic (``/tf_static``
    world -> ned, republished; ``/tf`` ned -> auv and ``/tf_level`` world -> auv_level from
    eta at ``tf_rate_hz``),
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
        if chunk_size + _CHUNK_SLACK > MAX_CHUNK_BYTES:
            raise RecordingError(f"McapRecorder: chunk_size must be at most "
                                 f"{MAX_CHUNK_BYTES - _CHUNK_SLACK} (the reader's "
                                 f"MAX_CHUNK_BYTES), got {chunk_size!r}")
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
        self._blocks: BlockWriter | None = None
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
        reserved = set(DISPLAY_TOPICS)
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
        self._n_samples = 0
        self._n_events = 0
        self._last_k = -1
        self._dt_ns = dt_ns
        self._base_ns = info.time_ns(0)
        self._ts = TimestampEncoder()

        out.add_header("", f"auv-cosim/{__version__}")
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
            media = _MEDIA_TYPES.get(Path(name).suffix.lower(), "application/octet-stream")
            out.add_attachment(name, media, bytes(data), self._base_ns)

        # one message type per channel, then the display topics (the topic plan)
        layouts: list[FixedLayout[Any]] = []
        frame_cids: list[int] = []
        for sig in signal_topics(info):
            sid = out.add_schema(sig.schema_name, sig.schema)
            frame_cids.append(out.add_channel(sig.topic, sid, sig.metadata))
            layouts.append(sig.layout)
        cids = {}
        for disp in display_topics():
            sid = out.add_schema(disp.schema_name, disp.schema)
            cids[disp.topic] = out.add_channel(disp.topic, sid)
        self._log_cid = cids[LOG_TOPIC]

        self._frames = FrameTemplates(layouts, frame_cids)
        self._n_channels = len(info.channels)
        self._cat = np.empty(sum(len(ch.fields) for ch in info.channels), dtype=np.float64)
        self._display = DisplaySchedule(
            dt=info.dt,
            tf_rate_hz=self.tf_rate_hz,
            republish_period_s=self.republish_period_s,
            path_period_s=self.path_period_s,
            path=scene.planned_path(info.path_ned, self.max_path_poses),
            tf_cid=cids[TF_TOPIC],
            level_cid=cids[TF_LEVEL_TOPIC],
            static_cid=cids[TF_STATIC_TOPIC],
            hull_cid=cids[HULL_TOPIC],
            path_cid=cids[PATH_TOPIC],
        )
        self._chunk = OpenChunk(
            out.buffers, self.chunk_size + _CHUNK_SLACK, [*frame_cids, *cids.values()], frame_cids
        )
        self._blocks = BlockWriter(
            chunk=self._chunk,
            frames=self._frames,
            display=self._display,
            close_chunk=self._close_chunk,
            chunk_size=self.chunk_size,
            every=self.every,
            base_ns=self._base_ns,
            dt_ns=dt_ns,
            where=str(self.path),
        )
        out.flush_now()
        self._last_flush = time.monotonic()
        out.start_worker()

    def _close_chunk(self) -> None:
        """Hand the open chunk to the chunk writer (worker thread or inline)."""
        closed = self._chunk.seal(self._frames.rel_by_len())
        if closed is not None:
            assert self._out is not None
            self._out.submit(closed)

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
        ts = self._ts(t_ns)
        tpl = self._frames.get(len(ts))
        try:
            tpl.bytewise[tpl.positions] = np.concatenate(values, out=self._cat)
        except (ValueError, IndexError, TypeError) as exc:
            self._check_values(values)
            raise RecordingError(f"{self.path}: bad sample k={k}: {exc}") from exc
        display, chunk = self._display, self._chunk
        transforms = self._transforms(k, t_ns, values[0]) if k >= display.next_tf else None
        if k >= display.next_republish:
            for cid, data in display.republished(k, t_ns):
                chunk.add_message(cid, t_ns, data)
        var = MESSAGE_SEQ_TIMES.pack(k & 0xFFFFFFFF, t_ns, t_ns) + ts
        chunk.add_frame(t_ns, var.join(tpl.items), len(ts))
        self._n_samples += 1
        self._last_k = k
        if transforms is not None:
            chunk.add_message(display.tf_cid, t_ns, transforms[0])
            chunk.add_message(display.level_cid, t_ns, transforms[1])
            display.next_tf = k + display.tf_every
        if chunk.length >= self.chunk_size:
            self._close_chunk()
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def _transforms(self, k: int, t_ns: int, state: np.ndarray) -> tuple[bytes, bytes]:
        """Return the two ``/tf`` messages of sample ``k`` (refused for an infinite angle)."""
        try:
            return scene.vehicle_transforms(t_ns, state[:6].tolist())
        except ValueError:
            raise RecordingError(
                f"{self.path}: sample k={k}: an angle of {STATE_TOPIC} is infinite, "
                "/tf cannot be written"
            ) from None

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
        if self._out is None or self._blocks is None:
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
        if self._base_ns + (k_first + every * (len(rows) - 1)) * self._dt_ns > MAX_BLOCK_NS:
            splits = np.cumsum([len(ch.fields) for ch in self._info.channels])[:-1]  # type: ignore[union-attr]
            for i, row in enumerate(rows):
                self.sample(k_first + i * every, np.split(row, splits))
            return
        self._last_k = self._blocks.write(k_first, rows, self._use_kernel)
        self._n_samples += len(rows)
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

    def event(self, event: Event) -> None:
        """Write one ``foxglove.Log`` on ``/log`` at the log time of sample ``event.k``."""
        if self._out is None:
            raise RecordingError(f"{self.path}: event() called before start()")
        if event.level not in scene.LOG_LEVELS:
            raise RecordingError(
                f"{self.path}: event level {event.level!r} is not one of {sorted(scene.LOG_LEVELS)}"
            )
        t_ns = self._base_ns + event.k * self._dt_ns
        self._chunk.add_message(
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
            out.finish()
        finally:
            out.close()
            self._out = None
            self._last_k = math.inf
            if self._blocks is not None:
                self._blocks.release()  # the block path's scratch
