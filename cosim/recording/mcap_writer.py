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
float64 block from the master's compiled loop) and gives the same file: it computes
where every message goes with numpy (sizes, chunk closes, the republished messages, the
transforms every few samples), then a kernel (:func:`_write_samples`, numba through
:mod:`controllers.jit` once the kernels are compiled) writes the frames into the open
chunk; without compiled kernels numpy builds them from templates in arrays of units
(:class:`_BlockTemplate`). The transforms' doubles are computed with ``math`` as
:func:`cosim.recording.scene.vehicle_transforms` does, so they are the same bits.
"""

from __future__ import annotations

import functools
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
from cosim.recording import scene
from cosim.recording.mcap_format import (
    MAGIC,
    MSG_HEAD,
    OP_HEADER,
    OP_MESSAGE,
    ChunkJob,
    McapFile,
    record,
    string,
    string_map,
)
from cosim.recording.memory import check_block
from cosim.recording.plan import FIELDS_KEY, display_topics, signal_topics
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

#: Metadata record written at start: what the reader needs to rebuild sample times.
RUN_RECORD = "auv_cosim.run"
#: Metadata record written at finish: status, message, sample and event counts.
SUMMARY_RECORD = "auv_cosim.summary"
RESERVED_RECORDS = (RUN_RECORD, SUMMARY_RECORD)
#: Summary record key: SHA-256 of the records MCAP gives no CRC (see the module docstring).
DIGEST_KEY = "records_sha256"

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


#: Where protobuf varints get one byte longer (values below 2**35 take at most 5).
_VARINT_BOUNDS = np.array([1 << 7, 1 << 14, 1 << 21, 1 << 28], dtype=np.int64)
#: Continuation bits of a varint of n bytes (n = 1..5), packed little-endian.
_VARINT_CONT = np.array([0, 0, 0x80, 0x8080, 0x808080, 0x80808080], dtype=np.uint64)
#: Written samples per pass of :meth:`McapRecorder.sample_block` (bounds its scratch memory).
_BLOCK_ROWS = 4096
#: Room in a chunk buffer beyond chunk_size (the sample that fills the chunk) [B].
_CHUNK_SLACK = 1 << 16
#: Tag of ``SceneUpdate.entities`` (field 2, length-delimited): the hull's one entity.
_HULL_ENTITY = b"\x12"
#: Longest encoded timestamp: 2 + 1 + 5 (seconds) + 1 + 5 (nanos) bytes.
_MAX_TS_LEN = 14
#: Largest log time the block path encodes (int64 arithmetic); later ones go per sample.
_MAX_BLOCK_NS = (1 << 63) - 1


def _varint(value: int) -> bytes:
    """Encode a protobuf varint (value >= 0)."""
    out = bytearray()
    while value > 0x7F:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def _timestamp_field(t_ns: int) -> bytes:
    """Encode field 1 ``google.protobuf.Timestamp timestamp`` as protobuf does (t_ns >= 0).

    Zero ``seconds`` or ``nanos`` are left out (proto3), unlike :class:`TimestampEncoder`,
    which writes both; this is the encoding of the foxglove messages serialized by protobuf.
    """
    s, ns = divmod(t_ns, 1_000_000_000)
    inner = (b"\x08" + _varint(s) if s else b"") + (b"\x10" + _varint(ns) if ns else b"")
    return b"\x0a" + bytes((len(inner),)) + inner


def _varint_len(values: np.ndarray) -> np.ndarray:
    """Bytes of the protobuf varint of each value (0 <= value < 2**35)."""
    return np.searchsorted(_VARINT_BOUNDS, values, side="right") + 1


def _varint_bytes(values: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """(n, 8) uint8: the protobuf varint of each value < 2**35, left-aligned."""
    v = values.astype(np.uint64)
    packed = (
        (v & 0x7F)
        | ((v & (0x7F << 7)) << 1)
        | ((v & (0x7F << 14)) << 2)
        | ((v & (0x7F << 21)) << 3)
        | ((v & (0x7F << 28)) << 4)
        | _VARINT_CONT[lengths]
    )
    return packed.astype("<u8").view(np.uint8).reshape(-1, 8)


@functools.cache
def _tf_layouts() -> tuple[FixedLayout[FrameTransform], FixedLayout[FrameTransform]]:
    """Return the fixed layouts of the ned -> auv and world -> auv_level transforms.

    They are the layouts :func:`cosim.recording.scene.vehicle_transforms` packs with.
    """
    return (
        FixedLayout(scene.fill_frame_transform, FrameTransform, 7),
        FixedLayout(scene.fill_level_transform, FrameTransform, 7),
    )


def _strided_runs(positions: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Split byte positions into runs of constant stride: (first index, count, start, stride)."""
    pos = positions.tolist()
    runs, i = [], 0
    while i < len(pos):
        j = i + 1
        stride = pos[j] - pos[i] if j < len(pos) else 8
        while j < len(pos) and pos[j] - pos[j - 1] == stride:
            j += 1
        runs.append((i, j - i, pos[i], stride))
        i = j
    return runs


class _BlockTemplate:
    """The block path's unit for one timestamp length ``ts_len``: P samples' bytes.

    A unit is ``T(g) F(g+1) ... F(g+P)``: the vehicle's two ``/tf`` messages of a sample
    g that has them (every P-th written sample has), then the frames of the next P
    samples, the last of which has the next transforms. Consecutive units are
    consecutive bytes of the chunk, so a run of samples of one timestamp length with no
    republished message inside is one contiguous byte range of an array of units.
    Every unit is a copy of :attr:`bytes` with the varying parts written in place: the
    var bytes (sequence, log and publish time, timestamp) of each message and the doubles.
    """

    def __init__(self, tpl: _Template, layouts: list[FixedLayout[Any]], tf_cid: int,
                 period: int, ts_len: int) -> None:  # fmt: skip
        L = ts_len
        var_len = 20 + L
        frame = bytes(var_len).join(tpl.items)
        self.frame = len(frame)
        assert self.frame == tpl.size
        #: offset in a frame of each message's var bytes
        self.var_offsets = (tpl.rel + 11).tolist()
        positions = np.concatenate(
            [rel + 31 + L + lay.offsets for rel, lay in zip(tpl.rel, layouts, strict=True)]
        )
        #: offset in a frame of each double, channels in order
        self.positions = positions.astype(np.int64)
        #: the doubles of a frame as strided runs: (first column, count, offset, stride)
        self.runs = _strided_runs(positions)
        self.frame_bytes = frame
        tf_msgs = [
            MSG_HEAD.pack(OP_MESSAGE, 22 + L + len(lay.body), tf_cid, 0, 0, 0) + bytes(L) + lay.body
            for lay in _tf_layouts()
        ]
        self.tf_size = len(tf_msgs[0]) + len(tf_msgs[1])
        #: offset in a unit of the two transforms' times and timestamp (their sequence is 0)
        self.tf_var_offsets = [15, len(tf_msgs[0]) + 15]
        body, level = _tf_layouts()
        #: offset in a unit of the transforms' doubles (ned -> auv, then world -> auv_level)
        self.tf_positions = np.concatenate(
            [31 + L + body.offsets, len(tf_msgs[0]) + 31 + L + level.offsets]
        ).astype(np.intp)
        self.unit = self.tf_size + period * self.frame
        self.tf_bytes = b"".join(tf_msgs)
        self.bytes = np.frombuffer(self.tf_bytes + frame * period, dtype=np.uint8)


def _var_bytes(
    J: np.ndarray, L: int, ls: int, lns: int, seq: np.ndarray, t: np.ndarray,
    svb: np.ndarray, nsvb: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """(J.shape, 20 + L) uint8: sequence, log time, publish time, timestamp of samples J.

    Indices J outside the samples are clipped to the first or last.

    ``ls``, ``lns``: the varint lengths of the timestamp's seconds and nanos (the same for
    every J); ``svb``, ``nsvb``: those varints (:func:`_varint_bytes`).
    """
    out = np.empty((*J.shape, 20 + L), dtype=np.uint8)
    np.take(seq, J, out=out[..., 0:4].view("<u4")[..., 0], mode="clip")
    tt = out[..., 4:12].view("<u8")[..., 0]
    np.take(t, J, out=tt, mode="clip")
    out[..., 12:20].view("<u8")[..., 0] = tt
    out[..., 20:23] = (0x0A, L - 2, 0x08)  # field 1, its length, seconds
    out[..., 23 : 23 + ls] = np.take(svb[:, :ls], J, axis=0, mode="clip")
    out[..., 23 + ls] = 0x10  # nanos
    out[..., 24 + ls :] = np.take(nsvb[:, :lns], J, axis=0, mode="clip")
    return out


def _write_samples(
    out, out64, ts, ts64, fpos, ts_len, has_tf, vals, tf_vals, seq, t, sec, nsec,
    frame_tpl, frame_words, frame_size, var_off, dbl_pos,
    tf_tpl, tf_words, tf_size, tf_var_off, tf_pos,
):  # fmt: skip
    """Write the frames of samples i (and their transforms) at ``out[fpos[i]:]``.

    The block path's kernel (numba once :func:`controllers.jit.compile_kernels` ran,
    see :func:`_samples_kernel`): the frame template of the sample's timestamp length
    ``L = ts_len[i]`` (``frame_tpl[L]``, also as 8-byte words ``frame_words[L]``), the
    var bytes (sequence ``seq``, log and publish time ``t``, the timestamp encoded from
    ``sec`` and ``nsec``) at ``var_off[L]``, the doubles ``vals[i]`` (their bits) at
    ``dbl_pos[L]``; then for a sample with ``has_tf`` the two transforms (``tf_tpl[L]``),
    their times and timestamp at ``tf_var_off[L]`` and doubles (the next row of
    ``tf_vals``) at ``tf_pos[L]``. ``out64`` is ``out`` as uint64 with a stride of one
    byte: ``out64[o] = w`` writes the 8-byte word w at byte o; ``ts``, ``ts64`` are a
    16-byte scratch buffer seen the same two ways. The same bytes as the numpy path
    (:meth:`McapRecorder._fill_units`).
    """
    k = 0
    for i in range(fpos.shape[0]):
        p = fpos[i]
        L = ts_len[i]
        F = frame_size[L]
        for w in range(F >> 3):
            out64[p + 8 * w] = frame_words[L, w]
        for b in range(F & ~7, F):
            out[p + b] = frame_tpl[L, b]
        # the encoded timestamp: field 1, its length, seconds and nanos as varints
        ts[0] = 0x0A
        ts[1] = L - 2
        ts[2] = 0x08
        j = 3
        x = sec[i]
        while x >= 0x80:
            ts[j] = (x & 0x7F) | 0x80
            x >>= 7
            j += 1
        ts[j] = x
        ts[j + 1] = 0x10
        j += 2
        x = nsec[i]
        while x >= 0x80:
            ts[j] = (x & 0x7F) | 0x80
            x >>= 7
            j += 1
        ts[j] = x
        tt = t[i]
        head = seq[i] | (tt << np.uint64(32))  # sequence and the log time's low half
        for c in range(var_off.shape[1]):
            o = p + var_off[L, c]
            out64[o] = head
            out64[o + 4] = tt
            out64[o + 12] = tt
            if L >= 8:  # the timestamp as two (overlapping) words
                out64[o + 20] = ts64[0]
                out64[o + 12 + L] = ts64[L - 8]
            else:
                for b in range(L):
                    out[o + 20 + b] = ts[b]
        for d in range(dbl_pos.shape[1]):
            o = p + dbl_pos[L, d]
            out64[o] = vals[i, d]
        if has_tf[i]:
            p += F
            T = tf_size[L]
            for w in range(T >> 3):
                out64[p + 8 * w] = tf_words[L, w]
            for b in range(T & ~7, T):
                out[p + b] = tf_tpl[L, b]
            for c in range(tf_var_off.shape[1]):  # times and timestamp (sequence 0)
                o = p + tf_var_off[L, c]
                out64[o] = tt
                out64[o + 8] = tt
                if L >= 8:
                    out64[o + 16] = ts64[0]
                    out64[o + 8 + L] = ts64[L - 8]
                else:
                    for b in range(L):
                        out[o + 16 + b] = ts[b]
            for d in range(tf_pos.shape[1]):
                o = p + tf_pos[L, d]
                out64[o] = tf_vals[k, d]
            k += 1


_kernel_registered = False


def _samples_kernel() -> tuple[Any, bool]:
    """Return the block kernel and whether it is compiled (registering it on first use).

    It is registered with :func:`controllers.jit.kernel` here rather than at import, so
    that reading recordings does not import the controllers: a later
    ``compile_kernels()`` replaces :func:`_write_samples` in this module, an earlier
    one makes ``kernel`` return the compiled dispatcher at once.
    """
    global _kernel_registered, _write_samples
    from controllers import jit

    if not _kernel_registered:
        _write_samples = jit.kernel(_write_samples)
        _kernel_registered = True
    return _write_samples, jit.is_compiled()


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
        # the block path (sample_block): transforms every P-th written sample
        self._tf_period = -(-self._tf_every // self.every)
        self._block_tpls: dict[int, _BlockTemplate] = {}
        self._unit_store: dict[int, np.ndarray] = {}  # by timestamp encoding (_fill_units)
        self._vals_store = np.empty(0)
        self._ktables: tuple[np.ndarray, ...] = ()
        self._ktables_for = 0  # block templates the kernel tables were built from
        self._frame_base = sum(31 + len(lay.body) for lay in layouts)  # + ts_len per message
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
        for a in range(0, len(rows), _BLOCK_ROWS):
            self._write_rows(k_first + a * every, rows[a : a + _BLOCK_ROWS])
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def _write_rows(self, k_first: int, rows: np.ndarray) -> None:
        """Write the samples ``k_first + i * every`` of ``rows`` (the block path).

        Computes where every message of the samples goes (republished messages before
        their sample's frame, the vehicle's transforms after it, chunk closes after the
        sample that fills the chunk), then writes the bytes: with the kernels compiled
        (:mod:`controllers.jit`) :func:`_write_samples` writes them into the open chunk,
        else numpy builds them in arrays of units, one per timestamp encoding (see
        :class:`_BlockTemplate`), copied to the chunks slice by slice. Then the index
        entries and time ranges of each chunk's part.
        """
        out = self._out
        assert out is not None
        n, every, P = len(rows), self.every, self._tf_period
        ks = k_first + every * np.arange(n, dtype=np.int64)
        t = self._base_ns + ks * self._dt_ns
        sec, nsec = np.divmod(t, 1_000_000_000)
        len_s, len_ns = _varint_len(sec), _varint_len(nsec)
        ts_len = 4 + len_s + len_ns
        encoding = len_s * 8 + len_ns  # the timestamp's byte layout
        # runs of one encoding (a run is cut again where messages are republished)
        cuts = (np.flatnonzero(encoding[1:] != encoding[:-1]) + 1).tolist()
        encodings = set(encoding[[0, *cuts]].tolist())
        # the vehicle's transforms: every P-th sample from the first at or after _next_tf
        j_tf = max(0, -(-(self._next_tf - k_first) // every))
        assert j_tf < P  # the previous transforms are at most P - 1 written samples back
        tf_js = np.arange(j_tf, n, P)
        tf_values = self._tf_values(rows, tf_js, k_first)  # may refuse: nothing written yet
        for L in sorted({4 + e // 8 + e % 8 for e in encodings}):
            tpl = self._templates.get(L) or self._template(L)
            if L not in self._block_tpls:
                self._block_tpls[L] = _BlockTemplate(tpl, self._layouts, self._tf_cid, P, L)
        # republished display messages, before the frame of their sample
        reps: dict[int, list[tuple[int, bytes]]] = {}
        rep_size = np.zeros(n, dtype=np.int64)
        while (j := max(0, -(-(self._next_republish - k_first) // every))) < n:
            k = k_first + every * j
            t_j = self._base_ns + k * self._dt_ns
            reps[j] = [
                (cid, MSG_HEAD.pack(OP_MESSAGE, 22 + len(d), cid, 0, t_j, t_j) + d)
                for cid, d in self._republish_messages(k, t_j)
            ]
            rep_size[j] = sum(len(r) for _, r in reps[j])
        # bytes of every sample, where each begins, where its frame begins
        has_tf = np.zeros(n, dtype=bool)
        has_tf[tf_js] = True
        tf_len = sum(31 + len(lay.body) for lay in _tf_layouts())
        frame_size = self._frame_base + self._n_channels * ts_len
        size = frame_size + has_tf * (tf_len + 2 * ts_len) + rep_size
        end = np.cumsum(size)
        start = end - size
        fstart = start + rep_size
        # chunk closes: after the sample that brings the open chunk to chunk_size
        closes, limit = [], self.chunk_size - self._chunk_len
        while (j := int(np.searchsorted(end, limit))) < n:
            closes.append(j)
            limit = int(end[j]) + self.chunk_size
        write, compiled = _samples_kernel()
        use_kernel = compiled if self._use_kernel is None else self._use_kernel
        pieces: list[tuple[int, int, Any, int]] = []
        if not use_kernel:  # numpy: arrays of units, copied to the chunks slice by slice
            ra = np.array(sorted({0, *cuts, *reps}), dtype=np.int64)
            pieces = self._block_pieces(
                rows, ra, encoding, reps, j_tf, has_tf, tf_values,
                ks, t, sec, nsec, len_s, len_ns, start, fstart, end,
            )  # fmt: skip
        else:  # the kernel writes each segment's samples in place
            tables = self._kernel_tables()
            vals64, tf64 = rows.view("<u8"), tf_values.view("<u8")
            seq, t64 = (ks & 0xFFFFFFFF).view("<u8"), t.view("<u8")
            ts8 = np.zeros(16, dtype=np.uint8)
            ts64 = np.ndarray((9,), "<u8", buffer=ts8, strides=(1,))
        body_len = len(_tf_layouts()[0].body)
        segments, a = [], 0  # (first, last, close the chunk after it)
        for c in closes:
            segments.append((a, c, True))
            a = c + 1
        if a < n:
            segments.append((a, n - 1, False))
        pi = 0
        for a, b, close in segments:
            S, E = int(start[a]), int(end[b])
            shift = S - self._chunk_len  # stream position -> offset in the open chunk
            lo_tf, hi_tf = np.searchsorted(tf_js, [a, b + 1]).tolist()
            # the bytes (a chunk may close inside a run, never inside a republished record)
            while pi < len(pieces) and pieces[pi][0] < E:
                lo, hi, buf, src = pieces[pi]
                if src < 0:
                    self._put(buf)
                else:
                    self._put(buf[src + max(lo, S) - lo : src + min(hi, E) - lo])
                if hi > E:
                    break
                pi += 1
            if use_kernel:
                need = self._chunk_len + E - S
                if need > len(self._buf):
                    self._grow(need)
                seg = slice(a, b + 1)
                buf = np.frombuffer(self._buf, dtype=np.uint8)
                buf64 = np.ndarray((len(buf) - 7,), "<u8", buffer=self._buf, strides=(1,))
                write(
                    buf, buf64, ts8, ts64, fstart[seg] - shift, ts_len[seg], has_tf[seg],
                    vals64[seg], tf64[lo_tf:hi_tf], seq[seg], t64[seg], sec[seg], nsec[seg],
                    *tables,
                )  # fmt: skip
                for j in (j for j in reps if a <= j <= b):
                    pos = int(start[j]) - shift
                    for _, rec in reps[j]:
                        self._mv[pos : pos + len(rec)] = rec
                        pos += len(rec)
                self._chunk_len = need
            # the frame index
            if self._frames_t:
                self._frame_segs.append((self._frames_t, self._frames_off, self._frames_len))
                self._frames_t, self._frames_off, self._frames_len = [], [], []
            self._frame_segs.append((t[a : b + 1], fstart[a : b + 1] - shift, ts_len[a : b + 1]))
            # the loose index: the vehicle's transforms, the republished messages
            jj = tf_js[lo_tf:hi_tf]
            tf_entries = np.empty((2 * len(jj), 2), dtype=np.int64)
            if len(jj):
                tf_entries[0::2, 0] = tf_entries[1::2, 0] = t[jj]
                off1 = tf_entries[0::2, 1]
                np.add(fstart[jj] - shift, frame_size[jj], out=off1)
                np.add(off1, ts_len[jj] + (31 + body_len), out=tf_entries[1::2, 1])
                out.counts[self._tf_cid] += len(tf_entries)
            tf_items: list[Any] = []
            done = 0  # vehicle transforms placed in tf_items
            for j in (j for j in reps if a <= j <= b):
                # a republished world -> ned goes before its sample's frame and transforms
                cut = 2 * int(np.searchsorted(jj, j))
                if cut > done:
                    tf_items.append(tf_entries[done:cut])
                    done = cut
                pos, t_j = int(start[j]) - shift, int(t[j])
                for cid, rec in reps[j]:
                    if cid == self._tf_cid:
                        tf_items.append((t_j, pos))
                    else:
                        self._loose[cid].append((t_j, pos))
                    out.counts[cid] += 1
                    pos += len(rec)
            if done < len(tf_entries):
                tf_items.append(tf_entries[done:])
            self._loose[self._tf_cid] += tf_items
            # time ranges: what sample() does for each sample, in closed form
            t_a = int(t[a])
            if a in reps:
                self._note_time(t_a)
            if self._chunk_t0 is None or t_a < self._chunk_t1:
                self._note_time(t_a)
            else:
                self._chunk_t1 = self._last_time = t_a
            if has_tf[a]:
                self._note_time(t_a)
            # later samples leave the ranges alone while below the chunk's end time (an
            # event ahead of the samples), then the chunk and the file end at each
            if b > a and (t_b := int(t[b])) >= self._chunk_t1:
                self._chunk_t1 = self._last_time = t_b
            if close:
                self._close_chunk()
        self._n_samples += n
        self._last_k = int(ks[-1])
        if len(tf_js):
            self._next_tf = int(ks[tf_js[-1]]) + self._tf_every

    def _kernel_tables(self) -> tuple[np.ndarray, ...]:
        """Return the block kernel's layout tables by timestamp length (:func:`_write_samples`)."""
        if self._ktables_for != len(self._block_tpls):
            tpls = self._block_tpls
            rows = _MAX_TS_LEN + 1
            any_bt = next(iter(tpls.values()))
            frame_tpl = np.zeros((rows, max(bt.frame for bt in tpls.values())), np.uint8)
            tf_tpl = np.zeros((rows, max(bt.tf_size for bt in tpls.values())), np.uint8)
            frame_size = np.zeros(rows, np.int64)
            tf_size = np.zeros(rows, np.int64)
            var_off = np.zeros((rows, len(any_bt.var_offsets)), np.int64)
            dbl_pos = np.zeros((rows, len(any_bt.positions)), np.int64)
            tf_var_off = np.zeros((rows, 2), np.int64)
            tf_pos = np.zeros((rows, len(any_bt.tf_positions)), np.int64)
            for L, bt in tpls.items():
                frame_tpl[L, : bt.frame] = np.frombuffer(bt.frame_bytes, np.uint8)
                tf_tpl[L, : bt.tf_size] = np.frombuffer(bt.tf_bytes, np.uint8)
                frame_size[L], tf_size[L] = bt.frame, bt.tf_size
                var_off[L], dbl_pos[L] = bt.var_offsets, bt.positions
                tf_var_off[L], tf_pos[L] = bt.tf_var_offsets, bt.tf_positions
            # the templates as 8-byte words too (their tails are copied byte by byte)
            frame_words = frame_tpl[:, : frame_tpl.shape[1] // 8 * 8].copy().view("<u8")
            tf_words = tf_tpl[:, : tf_tpl.shape[1] // 8 * 8].copy().view("<u8")
            self._ktables = (frame_tpl, frame_words, frame_size, var_off, dbl_pos,
                             tf_tpl, tf_words, tf_size, tf_var_off, tf_pos)  # fmt: skip
            self._ktables_for = len(tpls)
        return self._ktables

    def _block_pieces(
        self, rows: np.ndarray, ra: np.ndarray, encoding: np.ndarray,
        reps: dict[int, list[tuple[int, bytes]]], j_tf: int, has_tf: np.ndarray,
        tf_values: np.ndarray, ks: np.ndarray, t: np.ndarray, sec: np.ndarray,
        nsec: np.ndarray, len_s: np.ndarray, len_ns: np.ndarray, start: np.ndarray,
        fstart: np.ndarray, end: np.ndarray,
    ) -> list[tuple[int, int, Any, int]]:  # fmt: skip
        """Return the samples' bytes as pieces in stream order: (lo, hi, buffer, source).

        Run r covers samples ``ra[r]`` up to the next run's first sample.

        ``buffer[source : source + hi - lo]`` holds stream bytes ``lo .. hi``; a
        republished record is a whole ``bytes`` with source -1.
        """
        n, P = len(rows), self._tf_period
        # runs (first samples ra): one timestamp encoding, no republished message inside
        rb = np.append(ra[1:], n) - 1
        g_a, g_b = ra - j_tf, rb - j_tf  # position in the transforms' period
        u_lo = (g_a - 1) // P  # unit of the first frame
        tf_b = has_tf[rb]
        n_units = (g_b - 1) // P + tf_b - u_lo + 1
        q_a, q_b = (g_a - 1) % P, (g_b - 1) % P  # frame slot in its unit
        run_enc = encoding[ra]
        src_lo = np.zeros(len(ra), dtype=np.int64)
        src_hi = np.zeros(len(ra), dtype=np.int64)
        bufs: list[Any] = [None] * len(ra)
        seq = (ks & 0xFFFFFFFF).astype(np.uint32)
        tu = t.astype(np.uint64)
        svb, nsvb = _varint_bytes(sec, len_s), _varint_bytes(nsec, len_ns)
        for enc in sorted(set(run_enc.tolist())):
            sel = np.flatnonzero(run_enc == enc)
            ls, lns = divmod(enc, 8)
            bt = self._block_tpls[4 + ls + lns]
            nr = n_units[sel]
            row0 = np.cumsum(nr) - nr
            unit_u = np.repeat(u_lo[sel] - row0, nr) + np.arange(int(nr.sum()))
            G = self._fill_units(bt, enc, unit_u, j_tf, rows, tf_values, seq, tu, svb, nsvb)
            U, T, F = bt.unit, bt.tf_size, bt.frame
            src_lo[sel] = row0 * U + T + q_a[sel] * F
            last = (row0 + nr - 1) * U + T
            src_hi[sel] = np.where(tf_b[sel], last, last + (q_b[sel] + 1) * F)
            mv = G.reshape(-1).data
            for r in sel.tolist():
                bufs[r] = mv
        lo_s, hi_s = fstart[ra], end[rb]
        assert np.array_equal(src_hi - src_lo, hi_s - lo_s)
        pieces: list[tuple[int, int, Any, int]] = []
        for a, lo, hi, buf, src in zip(
            ra.tolist(), lo_s.tolist(), hi_s.tolist(), bufs, src_lo.tolist(), strict=True
        ):
            if a in reps:
                pos = int(start[a])
                for _, rec in reps[a]:
                    pieces.append((pos, pos + len(rec), rec, -1))
                    pos += len(rec)
            pieces.append((lo, hi, buf, src))
        return pieces

    def _fill_units(
        self, bt: _BlockTemplate, enc: int, unit_u: np.ndarray, j_tf: int, rows: np.ndarray,
        tf_values: np.ndarray, seq: np.ndarray, t: np.ndarray, svb: np.ndarray,
        nsvb: np.ndarray,
    ) -> np.ndarray:  # fmt: skip
        """(R, unit) uint8: units ``unit_u`` (see :class:`_BlockTemplate`) filled in.

        Unit u holds the transforms of written sample ``u * P + j_tf`` and the frames
        of the P samples after it; slots outside the block hold clipped copies (they
        are never handed on). The units live in an array kept per timestamp encoding
        ``enc`` (its constant bytes are written once; everything else is overwritten),
        valid until the next call for the same encoding.
        """
        R, P = len(unit_u), self._tf_period
        ls, lns = divmod(enc, 8)
        U, T, F, L = bt.unit, bt.tf_size, bt.frame, 4 + ls + lns
        store = self._unit_store.get(enc)
        if store is None or len(store) < R:
            store = np.empty((max(R, 2 * len(store) if store is not None else R), U), np.uint8)
            store[:] = bt.bytes
            self._unit_store[enc] = store
        G = store[:R]
        g0 = unit_u * P + j_tf  # the sample of each unit's transforms
        J = g0[:, None] + np.arange(1, P + 1)  # the samples of its frames (clipped below)
        var = _var_bytes(J, L, ls, lns, seq, t, svb, nsvb)
        frames = G[:, T:].reshape(R, P, F)
        for off in bt.var_offsets:
            frames[:, :, off : off + 20 + L] = var
        n_vals = R * P * rows.shape[1]
        if len(self._vals_store) < n_vals:
            self._vals_store = np.empty(max(n_vals, 2 * len(self._vals_store)))
        vals = self._vals_store[:n_vals].reshape(R, P, rows.shape[1])
        np.take(rows, J, axis=0, out=vals, mode="clip")
        for col, count, off, stride in bt.runs:
            dst = np.ndarray(
                (R, P, count), dtype="<f8", buffer=G, offset=T + off, strides=(U, F, stride)
            )
            dst[...] = vals[:, :, col : col + count]
        if len(tf_values):
            tf_var = _var_bytes(g0, L, ls, lns, seq, t, svb, nsvb)[:, 4:]
            for off in bt.tf_var_offsets:
                G[:, off : off + 16 + L] = tf_var
            bytewise = np.ndarray((R, U - 7), dtype="<f8", buffer=G, strides=(U, 1))
            bytewise[:, bt.tf_positions] = np.take(tf_values, unit_u, axis=0, mode="clip")
        return G

    def _tf_values(self, rows: np.ndarray, tf_js: np.ndarray, k_first: int) -> np.ndarray:
        """(n_tf, 14): the doubles of the two transforms of each sample ``tf_js``.

        The same floats as :func:`cosim.recording.scene.vehicle_transforms`: the same
        operations in the same order, and ``math.sin``/``math.cos`` (numpy's may differ
        in the last bit on some CPUs).
        """
        x, y, z, phi, theta, psi = rows[tf_js, :6].T
        m = len(tf_js)
        angles = np.empty((4, m))
        np.multiply(0.5, phi, out=angles[0])
        np.multiply(0.5, theta, out=angles[1])
        np.multiply(0.5, psi, out=angles[2])
        np.multiply(0.5, 0.5 * math.pi - psi, out=angles[3])  # the level frame's half yaw
        flat = angles.ravel().tolist()
        try:
            cos = np.fromiter(map(math.cos, flat), np.float64, 4 * m).reshape(4, m)
            sin = np.fromiter(map(math.sin, flat), np.float64, 4 * m).reshape(4, m)
        except ValueError:
            bad = int(tf_js[np.flatnonzero(np.isinf(rows[tf_js, 3:6]).any(axis=1))[0]])
            raise RecordingError(
                f"{self.path}: sample k={k_first + bad * self.every}: an angle of "
                f"{STATE_TOPIC} is infinite, /tf cannot be written"
            ) from None
        (cr, cp, cy, c_yaw), (sr, sp, sy, s_yaw) = cos, sin
        zero = np.zeros(len(tf_js))
        return np.column_stack(
            [
                x, y, z,
                sr * cp * cy - cr * sp * sy,
                cr * sp * cy + sr * cp * sy,
                cr * cp * sy - sr * sp * cy,
                cr * cp * cy + sr * sp * sy,
                y, x, -z, zero, zero, s_yaw, c_yaw,
            ]
        )  # fmt: skip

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
            ned, hull = ts + tpl[0], _HULL_ENTITY + _varint(len(entity)) + entity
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
                or _HULL_ENTITY + _varint(len(entity)) + entity != self._hull_bytes(t_ns)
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
            self._unit_store, self._vals_store = {}, np.empty(0)  # the block path's scratch
