"""The MCAP file format as the recorder writes it (spec: https://mcap.dev/spec).

What is here knows records, not runs (their names and encoders are in
:mod:`cosim.recording.mcap_records`): :class:`McapFile`, one file being written: schemas,
channels, metadata and attachments as records, closed chunks compressed with zstd and
written with their message indexes (inline or on a worker thread, in order either way),
and at the end the data end record, the summary section (schemas, channels, statistics, chunk,
attachment and metadata indexes, summary offsets), the footer and the closing magic.
Which topics a run has and what goes in them is the recorder's business
(:mod:`cosim.recording.mcap_writer`).
"""

from __future__ import annotations

import contextlib
import hashlib
import queue
import struct
import threading
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
import zstandard

from cosim.errors import RecordingError, RecordingWriteError
from cosim.recording.mcap_records import (
    MAGIC,
    OP_ATTACHMENT,
    OP_ATTACHMENT_INDEX,
    OP_CHANNEL,
    OP_CHUNK,
    OP_CHUNK_INDEX,
    OP_DATA_END,
    OP_FOOTER,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    OP_SUMMARY_OFFSET,
    record,
    string,
    string_map,
)

__all__ = [
    "ChunkJob",
    "McapFile",
]

_U8 = struct.Struct("<Q")
_MEDIA_TYPES = {
    ".toml": "application/toml",
    ".xml": "application/xml",
    ".json": "application/json",
    ".txt": "text/plain",
    ".csv": "text/csv",
    ".md": "text/markdown",
}


#: Index entries as the recorder collects them: a list of ints or an integer ndarray
#: (frames), a list of (log time, offset) tuples or an (n, 2) integer ndarray (loose).
IndexPart = Sequence[Any] | np.ndarray


@dataclass
class ChunkJob:
    """A closed chunk on its way to the file: raw records and what its indexes need.

    ``raw`` is the chunk's records (a view of ``buffer``, which goes back to the pool of
    :meth:`McapFile.chunk_buffer` once the chunk is written). ``frames`` describes the
    messages written as fixed frames (one per sample), in chunk order: segments of (log
    times, offsets in the chunk, template keys), each a list or an integer array;
    ``rel_by_len`` is a table of each frame channel's message offset within a frame by
    template key. ``loose`` holds the (log time, offset) of every other message, by
    channel, in chunk order: tuples or (n, 2) integer arrays of them.
    """

    raw: memoryview
    buffer: bytearray | None
    t0: int
    t1: int
    frames: list[tuple[IndexPart, IndexPart, IndexPart]]
    rel_by_len: np.ndarray
    loose: dict[int, list[Any]]


def _as_entries(items: list[Any]) -> np.ndarray:
    """(n, 2) uint64 array of loose index entries given as tuples and (n, 2) arrays."""
    if all(isinstance(x, tuple) for x in items):  # the per-sample path only: one conversion
        return np.asarray(items, dtype=np.uint64).reshape(-1, 2)
    blocks: list[np.ndarray] = []
    tuples: list[tuple[int, int]] = []
    for x in items:
        if isinstance(x, tuple):
            tuples.append(x)
            continue
        if tuples:
            blocks.append(np.asarray(tuples, dtype=np.uint64).reshape(-1, 2))
            tuples = []
        blocks.append(np.asarray(x).astype(np.uint64, copy=False).reshape(-1, 2))
    if tuples:
        blocks.append(np.asarray(tuples, dtype=np.uint64).reshape(-1, 2))
    return np.concatenate(blocks)


def _as_column(parts: list[IndexPart]) -> np.ndarray:
    """uint64 array of the concatenated frame index segments (lists or arrays)."""
    cols = [np.asarray(p).astype(np.uint64, copy=False) for p in parts]
    return cols[0] if len(cols) == 1 else np.concatenate(cols)


#: Chunk writer request: flush the file.
_FLUSH = object()


class McapFile:
    """One MCAP file being written, record by record.

    Parameters
    ----------
    path : Path
        Output file (overwritten by :meth:`open`).
    compression : int or zstandard.ZstdCompressionParameters
        zstd level or parameters of the chunks.
    compress_in_thread : bool
        Compress and write closed chunks on a worker thread (:meth:`start_worker`).

    Notes
    -----
    Call order: :meth:`open`, then records (:meth:`add_metadata`, :meth:`add_attachment`,
    :meth:`add_schema`, :meth:`add_channel`), then :meth:`start_worker` and chunks
    (:meth:`submit`, :meth:`flush`), then :meth:`finish` and :meth:`close`. Every
    failure of the file is a :class:`~cosim.errors.RecordingError`; one on the worker
    thread surfaces at the next :meth:`submit` or at :meth:`finish`.
    """

    def __init__(
        self,
        path: Path,
        *,
        compression: int | zstandard.ZstdCompressionParameters,
        compress_in_thread: bool,
    ) -> None:
        self.path = path
        if isinstance(compression, int):
            self._zstd = zstandard.ZstdCompressor(level=compression)
        else:
            self._zstd = zstandard.ZstdCompressor(compression_params=compression)
        self.compress_in_thread = compress_in_thread
        self.file: IO[bytes] | None = None
        self._worker: threading.Thread | None = None
        self._worker_error: BaseException | None = None
        #: channel ids of the fixed-frame messages, in frame order (set by the recorder)
        self.frame_cids: list[int] = []
        self.pos = 0
        self._data_crc = 0
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        #: messages per channel outside the frames (the frames are counted at finish)
        self.counts: dict[int, int] = {}
        self._chunk_index: list[bytes] = []
        #: buffers of written chunks, for the next ones (list.append/pop are atomic)
        self._free_buffers: list[bytearray] = []
        self._metadata_index: list[bytes] = []
        self._attachment_index: list[bytes] = []
        self._n_metadata = 0
        self._n_attachments = 0
        self.n_chunks = 0
        #: SHA-256 over the records MCAP gives no CRC (metadata, schemas, channels), in file order
        self.digest = hashlib.sha256()

    def open(self) -> None:
        """Create the file (and its folder)."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise RecordingError(f"cannot open recording {self.path}: {exc.strerror}") from exc

    def write(self, data: bytes | bytearray) -> int:
        """Write to the file; return the offset the data starts at."""
        assert self.file is not None
        at = self.pos
        try:
            self.file.write(data)
        except OSError as exc:
            raise self._write_error(exc) from exc
        self.pos += len(data)
        self._data_crc = zlib.crc32(data, self._data_crc)
        return at

    def add_metadata(self, name: str, items: dict[str, str]) -> None:
        """Write a metadata record (and remember its index entry)."""
        rec = record(OP_METADATA, string(name) + string_map(items))
        self.digest.update(rec)
        at = self.write(rec)
        self._metadata_index.append(
            record(OP_METADATA_INDEX, struct.pack("<QQ", at, len(rec)) + string(name))
        )
        self._n_metadata += 1

    def add_attachment(self, name: str, data: bytes, t_ns: int) -> None:
        """Write an attachment record; the media type follows the name's suffix."""
        media = _MEDIA_TYPES.get(Path(name).suffix.lower(), "application/octet-stream")
        content = (
            struct.pack("<QQ", t_ns, t_ns) + string(name) + string(media)
            + _U8.pack(len(data)) + data
        )  # fmt: skip
        content += struct.pack("<I", zlib.crc32(content))
        rec = record(OP_ATTACHMENT, content)
        at = self.write(rec)
        self._attachment_index.append(
            record(
                OP_ATTACHMENT_INDEX,
                struct.pack("<QQQQQ", at, len(rec), t_ns, t_ns, len(data))
                + string(name)
                + string(media),
            )
        )
        self._n_attachments += 1

    def add_schema(self, name: str, data: bytes, encoding: str = "protobuf") -> int:
        """Write a schema record; return its id."""
        sid = len(self._schemas) + 1
        rec = record(
            OP_SCHEMA,
            struct.pack("<H", sid)
            + string(name)
            + string(encoding)
            + struct.pack("<I", len(data))
            + data,
        )
        self._schemas.append(rec)
        self.digest.update(rec)
        self.write(rec)
        return sid

    def add_channel(
        self,
        topic: str,
        schema_id: int,
        meta: dict[str, str] | None = None,
        encoding: str = "protobuf",
    ) -> int:
        """Write a channel record; return its id."""
        cid = len(self._channels) + 1
        rec = record(
            OP_CHANNEL,
            struct.pack("<HH", cid, schema_id) + string(topic) + string(encoding)
            + string_map(meta or {}),
        )  # fmt: skip
        self._channels.append(rec)
        self.digest.update(rec)
        self.write(rec)
        self.counts[cid] = 0
        return cid

    # ------------------------------------------------------------------ chunks
    def chunk_buffer(self, size: int) -> bytearray:
        """Return a buffer of at least ``size`` bytes for a chunk (a written one's if any).

        Reusing buffers spares the page faults of a fresh multi-megabyte allocation per
        chunk; the chunk writer gives each buffer back when its chunk is written.
        """
        while self._free_buffers:
            buf = self._free_buffers.pop()
            if len(buf) >= size:
                return buf
        return bytearray(size)

    def start_worker(self) -> None:
        """Start the chunk writer thread (if ``compress_in_thread``)."""
        if not self.compress_in_thread:
            return
        self._jobs: queue.Queue[ChunkJob | object | None] = queue.Queue(maxsize=8)
        self._worker = threading.Thread(
            target=self._work, name=f"mcap-chunks:{self.path.name}", daemon=True
        )
        self._worker.start()

    def submit(self, job: ChunkJob) -> None:
        """Hand a closed chunk to the chunk writer (worker thread or inline)."""
        self.n_chunks += 1
        if self._worker is None:
            self.raise_worker_error()
            try:
                self._write_chunk(job)
            except Exception as exc:  # kept and raised as from the worker thread
                self._worker_error = exc
                self.raise_worker_error()
        else:
            self.raise_worker_error()
            self._jobs.put(job)

    def flush(self) -> None:
        """Flush the file once the chunks submitted before are written."""
        if self._worker is None:
            self.flush_now()
        else:
            self.raise_worker_error()
            self._jobs.put(_FLUSH)

    def flush_now(self) -> None:
        """Flush the file from this thread (no chunk writer thread running)."""
        assert self.file is not None
        try:
            self.file.flush()
        except OSError as exc:
            raise self._write_error(exc) from exc

    def _write_error(self, exc: OSError) -> RecordingWriteError:
        reason = exc.strerror or str(exc)
        return RecordingWriteError(f"writing the recording {self.path} failed: {reason}")

    def _write_chunk(self, job: ChunkJob) -> None:
        """Compress one chunk and write it with its message indexes (chunk writer side)."""
        raw = job.raw
        # message indexes: (log_time, offset) per channel; frame messages are derived
        # from the frame offsets, loose ones recorded as written; sorted by offset
        per_channel: dict[int, np.ndarray] = {
            cid: _as_entries(v) for cid, v in job.loose.items()
        }
        frames = [seg for seg in job.frames if len(seg[0])]
        if frames:
            t = _as_column([seg[0] for seg in frames])
            off = _as_column([seg[1] for seg in frames])
            rel = job.rel_by_len[_as_column([seg[2] for seg in frames]).astype(np.intp)]
            for j, cid in enumerate(self.frame_cids):
                frame_entries = np.empty((len(t), 2), dtype=np.uint64)
                frame_entries[:, 0] = t
                np.add(off, rel[:, j], out=frame_entries[:, 1])
                if len(per_channel[cid]):
                    both = np.concatenate([per_channel[cid], frame_entries])
                    per_channel[cid] = both[np.argsort(both[:, 1], kind="stable")]
                else:
                    per_channel[cid] = frame_entries
        compressed = self._zstd.compress(raw)
        head = (
            struct.pack("<QQQI", job.t0, job.t1, len(raw), zlib.crc32(raw))
            + string("zstd")
            + _U8.pack(len(compressed))
        )
        # the chunk record is written as its head and the compressed data (the same
        # bytes as one record, without copying the data twice)
        chunk_len = 9 + len(head) + len(compressed)
        chunk_at = self.write(struct.pack("<BQ", OP_CHUNK, len(head) + len(compressed)) + head)
        self.write(compressed)
        index_offsets = []
        index_bytes = bytearray()
        idx_start = self.pos
        for cid in sorted(per_channel):
            entries = per_channel[cid]
            if not len(entries):
                continue
            arr = np.ascontiguousarray(entries, dtype="<u8").tobytes()
            index_offsets.append((cid, idx_start + len(index_bytes)))
            index_bytes += record(OP_MESSAGE_INDEX, struct.pack("<HI", cid, len(arr)) + arr)
        self.write(index_bytes)
        raw_len = len(raw)
        if job.buffer is not None:  # written: the buffer may hold the next chunk
            raw.release()
            self._free_buffers.append(job.buffer)
        offsets_map = b"".join(struct.pack("<HQ", c, o) for c, o in index_offsets)
        self._chunk_index.append(
            record(
                OP_CHUNK_INDEX,
                struct.pack("<QQQQ", job.t0, job.t1, chunk_at, chunk_len)
                + struct.pack("<I", len(offsets_map))
                + offsets_map
                + _U8.pack(len(index_bytes))
                + string("zstd")
                + struct.pack("<QQ", len(compressed), raw_len),
            )
        )

    def _work(self) -> None:
        """Chunk writer thread: compress and write chunks, flush on request, in order."""
        assert self.file is not None
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if self._worker_error is not None:
                continue  # drain; the error is raised on the recording thread
            try:
                if isinstance(job, ChunkJob):
                    self._write_chunk(job)
                else:  # _FLUSH
                    self.flush_now()
            except BaseException as exc:  # noqa: BLE001 - handed to the recording thread
                self._worker_error = exc

    def raise_worker_error(self) -> None:
        """Raise what failed on the chunk writer thread, if anything did."""
        exc = self._worker_error
        if isinstance(exc, RecordingWriteError):
            raise exc
        if exc is not None:
            raise RecordingError(f"{self.path}: writing a chunk failed: {exc}") from exc

    def stop_worker(self) -> None:
        """Let the chunk writer thread finish its queue and end."""
        if self._worker is not None:
            self._jobs.put(None)
            self._worker.join()
            self._worker = None

    # ------------------------------------------------------------------ end
    def finish(self, counts_by_channel: dict[int, int], first_time: int, last_time: int) -> None:
        """Write the data end record, the summary section, the footer and the magic.

        ``counts_by_channel`` is the message count of every channel (frames included).
        """
        assert self.file is not None
        self.write(record(OP_DATA_END, struct.pack("<I", self._data_crc)))
        summary_start = self.pos
        groups: list[tuple[int, bytes]] = [
            (OP_SCHEMA, b"".join(self._schemas)),
            (OP_CHANNEL, b"".join(self._channels)),
        ]
        counts = b"".join(struct.pack("<HQ", c, n) for c, n in counts_by_channel.items())
        stats = (
            struct.pack(
                "<QHIIIIQQ",
                sum(counts_by_channel.values()),
                len(self._schemas),
                len(self._channels),
                self._n_attachments,
                self._n_metadata,
                self.n_chunks,
                first_time,
                last_time,
            )
            + struct.pack("<I", len(counts))
            + counts
        )
        groups.append((OP_STATISTICS, record(OP_STATISTICS, stats)))
        groups.append((OP_CHUNK_INDEX, b"".join(self._chunk_index)))
        groups.append((OP_ATTACHMENT_INDEX, b"".join(self._attachment_index)))
        groups.append((OP_METADATA_INDEX, b"".join(self._metadata_index)))
        summary = bytearray()
        offsets = bytearray()
        for opcode, data in groups:
            if data:
                offsets += record(
                    OP_SUMMARY_OFFSET,
                    struct.pack("<BQQ", opcode, summary_start + len(summary), len(data)),
                )
                summary += data
        summary_offset_start = summary_start + len(summary)
        summary += offsets
        footer_head = struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        try:
            self.file.write(summary + footer_head + struct.pack("<I", crc) + MAGIC)
        except OSError as exc:
            raise self._write_error(exc) from exc
        self.flush_now()

    def close(self) -> None:
        """Stop the worker and close the file (idempotent).

        A failure to flush what is still buffered is not raised here: :meth:`finish`
        flushes and reports it; after an earlier error the file is closed regardless.
        """
        self.stop_worker()
        if self.file is not None:
            file, self.file = self.file, None
            with contextlib.suppress(OSError):
                file.close()
