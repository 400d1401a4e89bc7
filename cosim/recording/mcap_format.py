"""Writing an MCAP file: the open chunk, the closed chunk's records, the file around them.

:class:`OpenChunk` is the chunk being filled, the one object both sample paths write
through (:meth:`cosim.recording.McapRecorder.sample` and
:class:`cosim.recording.mcap_blocks.BlockWriter`): its records' bytes in one buffer, its
message index (the frames, by time, offset and timestamp length; every other message by
time and offset) and its time range. :meth:`OpenChunk.seal` hands that on as a
:class:`ClosedChunk` and starts the next chunk in a reused buffer (:class:`BufferPool`);
:meth:`ClosedChunk.write` turns it into records: the zstd-compressed chunk record with its
CRC, its message index records and its entry of the chunk index.

:class:`McapFile` is the file: schemas, channels, metadata and attachments as records,
closed chunks written in order (inline or on a worker thread), and at the end the data end
record, the summary section (schemas, channels, statistics summed from the chunks, chunk,
attachment and metadata indexes, summary offsets), the footer and the closing magic. The
bytes of every record come from :mod:`cosim.recording.mcap_records`. What goes into a
chunk and when it closes is the recorder's business (:mod:`cosim.recording.mcap_writer`).
"""

from __future__ import annotations

import contextlib
import hashlib
import queue
import threading
import zlib
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
import zstandard

from cosim.errors import RecordingError, RecordingWriteError
from cosim.recording import mcap_records as records
from cosim.recording.mcap_records import MESSAGE, MESSAGE_RECORD_HEAD, OP_MESSAGE

__all__ = ["COMPRESSION", "BufferPool", "ClosedChunk", "IndexPart", "McapFile", "OpenChunk"]

#: The chunks' compression (the MCAP name).
COMPRESSION = "zstd"

#: Index entries as the chunk collects them: a list of ints or an integer ndarray
#: (frames), a list of (log time, offset) tuples or an (n, 2) integer ndarray (others).
IndexPart = Sequence[Any] | np.ndarray


class BufferPool:
    """Chunk buffers, reused from chunk to chunk.

    Reusing buffers spares the page faults of a fresh multi-megabyte allocation per chunk;
    a closed chunk gives its buffer back once it is written (``list.append`` and ``pop``
    are atomic, so the chunk writer thread may give while the recording thread takes).
    """

    def __init__(self) -> None:
        self._free: list[bytearray] = []

    def take(self, size: int) -> bytearray:
        """Return a buffer of at least ``size`` bytes (a written chunk's if any)."""
        while self._free:
            buf = self._free.pop()
            if len(buf) >= size:
                return buf
        return bytearray(size)

    def give(self, buf: bytearray) -> None:
        """Take back the buffer of a written chunk."""
        self._free.append(buf)


class OpenChunk:
    """The chunk being filled: its records' bytes, message index and time range.

    Parameters
    ----------
    pool : BufferPool
        Where the chunk's buffers come from.
    capacity : int
        Size of a fresh buffer [B]; a chunk outgrowing it moves to a larger one.
    channel_ids : sequence of int
        Every channel of the file (each gets a message index when it has messages).
    frame_ids : sequence of int
        The channels of a frame (one message each, see :mod:`cosim.recording.frames`),
        in frame order.

    Attributes
    ----------
    length : int
        Bytes written so far [B]; also the offset in the chunk of the next record.
    t0, t1 : int or None, int
        Earliest and latest log time of the chunk's messages [ns] (t0 None while empty).

    Notes
    -----
    Messages go in three ways: :meth:`add_message` (one record, indexed as it is written),
    :meth:`add_frame` (one sample's frame), or written by the caller in place
    (:meth:`reserve`, :meth:`put`, :meth:`commit`) and then indexed with
    :meth:`index_frames`, :meth:`index_messages` and :meth:`widen`.
    """

    def __init__(
        self, pool: BufferPool, capacity: int, channel_ids: Iterable[int], frame_ids: Sequence[int]
    ) -> None:
        self._pool = pool
        self._capacity = capacity
        self._channel_ids = list(channel_ids)
        self.frame_ids = list(frame_ids)
        self._start()

    def _start(self) -> None:
        self.buf = self._pool.take(self._capacity)
        self._mv = memoryview(self.buf)
        self.length = 0
        self.t0: int | None = None
        self.t1 = 0
        # the frame index: segments (lists or arrays) sealed in chunk order, then the
        # per-sample lists (add_frame)
        self._segments: list[tuple[IndexPart, IndexPart, IndexPart]] = []
        self._frames_t: list[int] = []
        self._frames_off: list[int] = []
        self._frames_len: list[int] = []
        self._loose: dict[int, list[Any]] = {cid: [] for cid in self._channel_ids}

    # ------------------------------------------------------------------ bytes
    def reserve(self, n: int) -> bytearray:
        """Make room for ``n`` more bytes; return the buffer (valid until the next call).

        The caller may write ``buf[length : length + n]`` and then :meth:`commit` them.
        """
        end = self.length + n
        if end > len(self.buf):
            self._grow(end)
        return self.buf

    def commit(self, n: int) -> None:
        """Count ``n`` bytes written in place after :attr:`length` as part of the chunk."""
        self.length += n

    def put(self, data: bytes | bytearray | memoryview) -> None:
        """Append ``data``."""
        at = self.length
        end = at + len(data)
        if end > len(self.buf):
            self._grow(end)
        self._mv[at:end] = data
        self.length = end

    def write_at(self, at: int, data: bytes) -> None:
        """Overwrite ``data`` at offset ``at`` of the reserved or written bytes."""
        self._mv[at : at + len(data)] = data

    def _grow(self, size: int) -> None:
        """Move the chunk to a buffer of at least ``size`` bytes (records overflowing it)."""
        buf = bytearray(max(size, 2 * len(self.buf)))
        buf[: self.length] = self._mv[: self.length]
        self.buf, self._mv = buf, memoryview(buf)

    # ------------------------------------------------------------------ messages
    def add_message(self, cid: int, t_ns: int, data: bytes, seq: int = 0) -> None:
        """Append one message record (log time = publish time = ``t_ns``) and index it."""
        off = self.length
        self.put(
            MESSAGE_RECORD_HEAD.pack(
                OP_MESSAGE, MESSAGE.size + len(data), cid, seq & 0xFFFFFFFF, t_ns, t_ns
            )
        )
        self.put(data)
        self._loose[cid].append((t_ns, off))
        self.widen(t_ns, t_ns)

    def add_frame(self, t_ns: int, frame: bytes, ts_len: int) -> None:
        """Append one sample's frame (its timestamps ``ts_len`` bytes long) and index it."""
        at = self.length
        self.put(frame)
        self._frames_t.append(t_ns)
        self._frames_off.append(at)
        self._frames_len.append(ts_len)
        if self.t0 is None or t_ns < self.t1:
            self.widen(t_ns, t_ns)
        else:
            self.t1 = t_ns

    def index_frames(self, t: IndexPart, offsets: IndexPart, ts_len: IndexPart) -> None:
        """Index frames written in place: their log times, offsets and timestamp lengths."""
        if self._frames_t:
            self._segments.append((self._frames_t, self._frames_off, self._frames_len))
            self._frames_t, self._frames_off, self._frames_len = [], [], []
        self._segments.append((t, offsets, ts_len))

    def index_messages(self, cid: int, entries: Iterable[Any]) -> None:
        """Index messages of ``cid`` written in place, in chunk order.

        ``entries``: (log time, offset) tuples and (n, 2) integer arrays of them.
        """
        self._loose[cid].extend(entries)

    def widen(self, t_first: int, t_last: int) -> None:
        """Widen the time range to messages at ``t_first`` .. ``t_last`` [ns]."""
        self.t0 = t_first if self.t0 is None else min(self.t0, t_first)
        self.t1 = max(self.t1, t_last)

    # ------------------------------------------------------------------ close
    def seal(self, rel_by_len: np.ndarray) -> ClosedChunk | None:
        """Close the chunk (None if it is empty) and start the next one.

        ``rel_by_len``: the offset of each frame message within a frame, by timestamp
        length (:meth:`cosim.recording.frames.FrameTemplates.rel_by_len`).
        """
        if not self.length:
            return None
        closed = ClosedChunk(
            raw=self._mv[: self.length],
            buffer=self.buf,
            pool=self._pool,
            t0=self.t0 or 0,
            t1=self.t1,
            frames=[*self._segments, (self._frames_t, self._frames_off, self._frames_len)],
            rel_by_len=rel_by_len,
            frame_ids=self.frame_ids,
            loose=self._loose,
        )
        self._start()
        return closed


def _as_entries(items: list[Any]) -> np.ndarray:
    """(n, 2) uint64 array of index entries given as tuples and (n, 2) arrays."""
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


class ClosedChunk:
    """A closed chunk on its way to the file: its records and what its indexes need.

    ``raw`` is the chunk's records (a view of ``buffer``, which goes back to ``pool`` once
    the chunk is compressed). ``frames`` describes the frames in chunk order: segments of
    (log times, offsets in the chunk, timestamp lengths); ``rel_by_len`` the offset of
    each frame message within a frame by timestamp length. ``loose`` holds the (log time,
    offset) entries of every other message, by channel, in chunk order.
    """

    def __init__(
        self, *, raw: memoryview, buffer: bytearray, pool: BufferPool, t0: int, t1: int,
        frames: list[tuple[IndexPart, IndexPart, IndexPart]], rel_by_len: np.ndarray,
        frame_ids: list[int], loose: dict[int, list[Any]],
    ) -> None:  # fmt: skip
        self.raw, self._buffer, self._pool = raw, buffer, pool
        self.t0, self.t1 = t0, t1
        self._frames, self._rel_by_len, self._frame_ids = frames, rel_by_len, frame_ids
        self._loose = loose

    def message_indexes(self) -> dict[int, np.ndarray]:
        """(n, 2) uint64 (log time, offset) entries of every channel, sorted by offset.

        The frames' entries are derived from the frame offsets, the others were recorded
        as written.
        """
        per_channel = {cid: _as_entries(v) for cid, v in self._loose.items()}
        frames = [seg for seg in self._frames if len(seg[0])]
        if frames:
            t = _as_column([seg[0] for seg in frames])
            off = _as_column([seg[1] for seg in frames])
            rel = self._rel_by_len[_as_column([seg[2] for seg in frames]).astype(np.intp)]
            for j, cid in enumerate(self._frame_ids):
                frame_entries = np.empty((len(t), 2), dtype=np.uint64)
                frame_entries[:, 0] = t
                np.add(off, rel[:, j], out=frame_entries[:, 1])
                if len(per_channel[cid]):
                    both = np.concatenate([per_channel[cid], frame_entries])
                    per_channel[cid] = both[np.argsort(both[:, 1], kind="stable")]
                else:
                    per_channel[cid] = frame_entries
        return per_channel

    def write(
        self, write: Callable[[bytes | bytearray | memoryview], int],
        compressor: zstandard.ZstdCompressor,
    ) -> tuple[bytes, dict[int, int]]:  # fmt: skip
        """Compress the chunk and write its record, then its message index records.

        ``write(data)`` appends to the file and returns the offset the data starts at.
        The buffer goes back to the pool. Returns the chunk's chunk index record and its
        message count by channel.
        """
        raw = self.raw
        per_channel = self.message_indexes()
        compressed = compressor.compress(raw)
        head = records.chunk_head(
            self.t0, self.t1, len(raw), zlib.crc32(raw), COMPRESSION, len(compressed)
        )
        # the chunk record is written as its head and the compressed data (the same
        # bytes as one record, without copying the data twice)
        chunk_at = write(head)
        write(compressed)
        index_offsets = []
        index_bytes = bytearray()
        counts = {}
        for cid in sorted(per_channel):
            entries = per_channel[cid]
            counts[cid] = len(entries)
            if not len(entries):
                continue
            index_offsets.append((cid, len(index_bytes)))
            arr = np.ascontiguousarray(entries, dtype="<u8").tobytes()
            index_bytes += records.message_index(cid, arr)
        index_at = write(index_bytes)
        raw_len = len(raw)
        raw.release()  # written: the buffer may hold the next chunk
        self._pool.give(self._buffer)
        entry = records.chunk_index(
            self.t0, self.t1, chunk_at, len(head) + len(compressed),
            [(cid, index_at + off) for cid, off in index_offsets], len(index_bytes),
            COMPRESSION, len(compressed), raw_len,
        )  # fmt: skip
        return entry, counts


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
    Call order: :meth:`open`, then records (:meth:`add_header`, :meth:`add_metadata`,
    :meth:`add_attachment`, :meth:`add_schema`, :meth:`add_channel`), then
    :meth:`start_worker` and chunks (:meth:`submit`, :meth:`flush`), then :meth:`finish`
    and :meth:`close`. Every failure of the file is a :class:`~cosim.errors.RecordingError`;
    one on the worker thread surfaces at the next :meth:`submit` or at :meth:`finish`.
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
        #: buffers of written chunks, for the next ones
        self.buffers = BufferPool()
        self.pos = 0
        self._data_crc = 0
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        #: messages per channel in the chunks written
        self._counts: dict[int, int] = {}
        self._first_time: int | None = None
        self._last_time = 0
        self._chunk_index: list[bytes] = []
        self._metadata_index: list[bytes] = []
        self._attachment_index: list[bytes] = []
        self.n_chunks = 0
        #: SHA-256 over the records MCAP gives no CRC (metadata, schemas, channels), in file order
        self.digest = hashlib.sha256()

    def open(self) -> None:
        """Create the file (and its folder) and write the magic."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise RecordingError(f"cannot open recording {self.path}: {exc.strerror}") from exc
        self.write(records.MAGIC)

    def write(self, data: bytes | bytearray | memoryview) -> int:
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

    def add_header(self, profile: str, library: str) -> None:
        """Write the header record."""
        self.write(records.header(profile, library))

    def add_metadata(self, name: str, items: dict[str, str]) -> None:
        """Write a metadata record (and remember its index entry)."""
        record = records.metadata(name, items)
        self.digest.update(record)
        at = self.write(record)
        self._metadata_index.append(records.metadata_index(at, len(record), name))

    def add_attachment(self, name: str, media: str, data: bytes, t_ns: int) -> None:
        """Write an attachment record of media type ``media``."""
        record = records.attachment(name, media, data, t_ns)
        at = self.write(record)
        self._attachment_index.append(
            records.attachment_index(at, len(record), t_ns, len(data), name, media)
        )

    def add_schema(self, name: str, data: bytes, encoding: str = "protobuf") -> int:
        """Write a schema record; return its id."""
        sid = len(self._schemas) + 1
        record = records.schema(sid, name, encoding, data)
        self._schemas.append(record)
        self.digest.update(record)
        self.write(record)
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
        record = records.channel(cid, schema_id, topic, encoding, meta or {})
        self._channels.append(record)
        self.digest.update(record)
        self.write(record)
        self._counts[cid] = 0
        return cid

    # ------------------------------------------------------------------ chunks
    def start_worker(self) -> None:
        """Start the chunk writer thread (if ``compress_in_thread``)."""
        if not self.compress_in_thread:
            return
        self._jobs: queue.Queue[ClosedChunk | object | None] = queue.Queue(maxsize=8)
        self._worker = threading.Thread(
            target=self._work, name=f"mcap-chunks:{self.path.name}", daemon=True
        )
        self._worker.start()

    def submit(self, chunk: ClosedChunk) -> None:
        """Hand a closed chunk to the chunk writer (worker thread or inline)."""
        self.n_chunks += 1
        if self._worker is None:
            self.raise_worker_error()
            try:
                self._write_chunk(chunk)
            except Exception as exc:  # kept and raised as from the worker thread
                self._worker_error = exc
                self.raise_worker_error()
        else:
            self.raise_worker_error()
            self._jobs.put(chunk)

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

    def _write_chunk(self, chunk: ClosedChunk) -> None:
        """Write one chunk and its message indexes; count its messages (chunk writer side)."""
        entry, counts = chunk.write(self.write, self._zstd)
        self._chunk_index.append(entry)
        for cid, n in counts.items():
            self._counts[cid] += n
        self._first_time = chunk.t0 if self._first_time is None else min(self._first_time, chunk.t0)
        self._last_time = max(self._last_time, chunk.t1)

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
                if isinstance(job, ClosedChunk):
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
    def finish(self) -> None:
        """Write the data end record, the summary section, the footer and the magic.

        Call it after the last chunk is written (:meth:`stop_worker`) and the last
        metadata record added.
        """
        assert self.file is not None
        self.write(records.data_end(self._data_crc))
        summary_start = self.pos
        stats = records.statistics(
            self._counts,
            len(self._schemas),
            len(self._channels),
            len(self._attachment_index),
            len(self._metadata_index),
            self.n_chunks,
            self._first_time or 0,
            self._last_time,
        )
        groups = [
            (records.OP_SCHEMA, b"".join(self._schemas)),
            (records.OP_CHANNEL, b"".join(self._channels)),
            (records.OP_STATISTICS, stats),
            (records.OP_CHUNK_INDEX, b"".join(self._chunk_index)),
            (records.OP_ATTACHMENT_INDEX, b"".join(self._attachment_index)),
            (records.OP_METADATA_INDEX, b"".join(self._metadata_index)),
        ]
        try:
            self.file.write(records.summary_section(groups, summary_start))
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
