"""Read an MCAP recording back into the arrays of a live run.

:func:`read_run` walks the file record by record (it does not need the summary section;
the records are decoded with :mod:`cosim.recording.mcap_records`), so a file whose writer
was killed is read chunk by chunk up to the last complete chunk. It returns the
:class:`~cosim.observer.RunData` that :class:`~cosim.recording.InMemoryRecorder` builds for
the same run: same topics, fields, order and times.

Besides the CRCs of chunks and attachments, the reader checks what costs nothing and
refuses a file that fails as damaged (:class:`~cosim.errors.RecordingError` saying what
is wrong): the samples are consecutive from the run's first, at the log times of
``t0 + k·dt``; a complete file's sample and event counts equal its summary record's; the
schema, channel and metadata records hash to the summary record's ``records_sha256``
(:data:`~cosim.recording.plan.DIGEST_KEY`); the scenario text of the metadata equals the
CRC-checked ``scenario.toml`` attachment and the FMU GUID appears in the
``modelDescription.xml`` attachment. A file cut short (no summary) is still read up to its
last complete chunk, with status "truncated".
"""

from __future__ import annotations

import hashlib
import json
import math
import operator
import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import zstandard
from foxglove_schemas_protobuf.Log_pb2 import Log
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError

from cosim.channels import LOG_TOPIC
from cosim.errors import RecordingError
from cosim.observer import Event, RunData
from cosim.recording import mcap_records as records
from cosim.recording import varint
from cosim.recording.mcap_records import (
    MAGIC,
    MESSAGE,
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_MESSAGE,
    OP_METADATA,
    OP_SCHEMA,
    RECORD_HEAD,
    RecordDecodeError,
)
from cosim.recording.plan import (
    DIGEST_KEY,
    FIELDS_KEY,
    RESERVED_RECORDS,
    RUN_RECORD,
    SUMMARY_RECORD,
)
from cosim.recording.scene import LOG_LEVELS

__all__ = ["read_run", "read_run_record"]

_LEVEL_NAMES = {v: k for k, v in LOG_LEVELS.items()}


class _Walker:
    """Collect schemas, channels, messages and metadata of one file."""

    def __init__(self) -> None:
        self.schemas: dict[int, tuple[str, bytes]] = {}
        self.channels: dict[int, tuple[str, int, dict[str, str]]] = {}
        self.messages: dict[int, list[tuple[int, bytes]]] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        #: names of the metadata records, in file order
        self.metadata_names: list[str] = []
        self.attachments: dict[str, bytes] = {}
        #: damage found in records the reader can step over (a bad attachment)
        self.damaged: list[str] = []
        #: channels whose messages are kept (signals and the log)
        self.wanted: set[int] = set()
        self._dctx = zstandard.ZstdDecompressor()

    def record(self, op: int, body: memoryview) -> None:
        if op == OP_MESSAGE:
            try:
                cid, _seq, log_time, _pub = MESSAGE.unpack_from(body, 0)
            except struct.error as exc:
                raise RecordDecodeError(f"message: {exc}") from exc
            if cid in self.wanted:
                self.messages[cid].append((log_time, bytes(body[MESSAGE.size :])))
        elif op == OP_CHUNK:
            self.chunk(body)
        elif op == OP_SCHEMA:
            sid, name, _enc, schema = records.parse_schema(body)
            self.schemas[sid] = (name, schema)
        elif op == OP_CHANNEL:
            cid, sid, topic, _enc, meta = records.parse_channel(body)
            self.channels[cid] = (topic, sid, meta)
            if FIELDS_KEY in meta or topic == LOG_TOPIC:
                self.wanted.add(cid)
                self.messages.setdefault(cid, [])
        elif op == OP_METADATA:
            name, meta = records.parse_metadata(body)
            self.metadata[name] = meta
            self.metadata_names.append(name)
        elif op == OP_ATTACHMENT:
            name, _media, content, crc_good = records.parse_attachment(body)
            if crc_good:
                self.attachments[name] = bytes(content)
            else:
                self.damaged.append(f"attachment {name!r} fails its CRC")

    def chunk(self, body: memoryview) -> None:
        _t0, _t1, size, crc, compression, data = records.parse_chunk(body)
        if compression == "zstd":
            try:
                raw = self._dctx.decompress(bytes(data), max_output_size=size)
            except zstandard.ZstdError as exc:
                raise RecordDecodeError(f"zstd: {exc}") from exc
        elif compression == "":
            raw = bytes(data)
        else:
            raise RecordDecodeError(f"unsupported chunk compression {compression!r}")
        if len(raw) != size or (crc and zlib.crc32(raw) != crc):
            raise RecordDecodeError("chunk CRC or size mismatch")
        # parse everything first so that a damaged chunk contributes nothing
        inner: list[tuple[int, memoryview]] = []
        found: list[tuple[int, int, bytes]] = []
        view = memoryview(raw)
        wanted = self.wanted
        unpack_head, unpack_msg = RECORD_HEAD.unpack_from, MESSAGE.unpack_from
        head, msg_head = RECORD_HEAD.size, RECORD_HEAD.size + MESSAGE.size
        pos, end = 0, len(raw)
        while pos < end:
            if pos + head > end:
                raise RecordDecodeError("record header runs past the chunk")
            op, length = unpack_head(raw, pos)
            stop = pos + head + length
            if stop > end:
                raise RecordDecodeError("record runs past the chunk")
            if op == OP_MESSAGE:
                if length < MESSAGE.size:
                    raise RecordDecodeError("message record too short")
                cid, _seq, log_time, _pub = unpack_msg(raw, pos + head)
                if cid in wanted:
                    found.append((cid, log_time, raw[pos + msg_head : stop]))
            else:
                inner.append((op, view[pos + head : stop]))
                if op == OP_CHANNEL:  # a channel inside the chunk, before its messages
                    self.record(op, inner.pop()[1])
                    wanted = self.wanted
            pos = stop
        for op, rec in inner:
            self.record(op, rec)
        messages = self.messages
        for cid, log_time, payload in found:
            messages[cid].append((log_time, payload))


def _structural_varint(msg: bytes, pos: int, structural: list[int]) -> tuple[int, int] | None:
    """Decode the varint at ``pos`` (see :func:`varint.decode`); add its bytes to ``structural``."""
    parsed = varint.decode(msg, pos)
    if parsed is not None:
        structural.extend(range(pos, parsed[1]))
    return parsed


def _wire_layout(
    msg: bytes, columns: dict[int, int]
) -> tuple[list[tuple[int, int]], list[int]] | None:
    """Parse one message's wire structure (fixed64 and length-delimited fields only).

    Returns
    -------
    doubles : list of (payload offset, column)
        Where each double field of ``columns`` (field number -> column) sits.
    structural : list of int
        Offsets of every tag and length byte: two messages of the same length whose
        structural bytes agree parse identically.
    None
        If the message has another wire type or is malformed.
    """
    doubles: list[tuple[int, int]] = []
    structural: list[int] = []
    pos, n = 0, len(msg)
    while pos < n:
        parsed = _structural_varint(msg, pos, structural)
        if parsed is None:
            return None
        tag, pos = parsed
        field, wire = tag >> 3, tag & 7
        if wire == 1:
            if pos + 8 > n:
                return None
            if field in columns:
                doubles.append((pos, columns[field]))
            else:
                structural.extend(range(pos, pos + 8))
            pos += 8
        elif wire == 2:
            parsed = _structural_varint(msg, pos, structural)
            if parsed is None:
                return None
            length, pos = parsed
            if pos + length > n:
                return None
            if field != 1:  # only the timestamp's payload may vary
                structural.extend(range(pos, pos + length))
            pos += length
        else:
            return None
    return doubles, structural


def _decode_doubles(msgs: list[bytes], cls, pb_names: list[str]) -> np.ndarray:  # noqa: ANN001
    """Decode messages of ``timestamp`` + double fields into an (n, n_fields) array.

    Messages with the same length and the same structural bytes (see
    :func:`_wire_layout`) are decoded together with numpy; any other message is
    decoded by the protobuf library (the reference for what the bytes mean).
    """
    columns = {f.number: pb_names.index(f.name) for f in cls.DESCRIPTOR.fields if f.number != 1}
    out = np.zeros((len(msgs), len(pb_names)), dtype=np.float64)
    by_len: dict[int, list[int]] = {}
    for i, m in enumerate(msgs):
        by_len.setdefault(len(m), []).append(i)
    slow: list[int] = []
    for length, idx in by_len.items():
        first = msgs[idx[0]]
        layout = _wire_layout(first, columns) if length else None
        if layout is None:
            slow.extend(idx)
            continue
        doubles, structural = layout
        block = np.frombuffer(b"".join(msgs[i] for i in idx), dtype=np.uint8).reshape(-1, length)
        rows = np.asarray(idx)
        if structural:
            same = (block[:, structural] == block[0, structural]).all(axis=1)
            slow.extend(rows[~same].tolist())
            block, rows = block[same], rows[same]
        for off, col in doubles:  # a repeated field: the last occurrence wins
            out[rows, col] = block[:, off : off + 8].copy().view("<f8").ravel()
    if slow:
        get = operator.attrgetter(*pb_names)
        for i in slow:
            row = get(cls.FromString(msgs[i]))
            out[i] = row if len(pb_names) != 1 else (row,)
    return out


def _message_class(name: str, data: bytes):  # noqa: ANN202
    fds = descriptor_pb2.FileDescriptorSet.FromString(data)
    pool = descriptor_pool.DescriptorPool()
    for fdp in fds.file:
        pool.Add(fdp)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def _damaged(path: Path, what: str) -> RecordingError:
    return RecordingError(f"{path}: damaged recording: {what}")


#: The summary record's keys before :data:`DIGEST_KEY` existed (such files are accepted).
_SUMMARY_KEYS = ("status", "message", "samples", "events", "last_k")


def _check_metadata(
    path: Path, walker: _Walker, summary: dict[str, str] | None, digest: Any
) -> None:
    """Refuse metadata that disagrees with the summary's digest or the attachments.

    ``digest`` is the SHA-256 object fed with every schema, channel and metadata record
    before the summary record (None if there is no summary record).
    """
    if summary is not None:
        keys = set(summary) - {DIGEST_KEY}
        if keys != set(_SUMMARY_KEYS):
            raise _damaged(path, f"the {SUMMARY_RECORD!r} record has keys {sorted(summary)}")
        if DIGEST_KEY in summary:
            rest = {k: v for k, v in summary.items() if k != DIGEST_KEY}
            digest.update(records.string(SUMMARY_RECORD) + records.string_map(rest))
            if digest.hexdigest() != summary[DIGEST_KEY]:
                raise _damaged(
                    path,
                    f"the schema, channel and metadata records do not match the {DIGEST_KEY} "
                    "of the summary record (one of them was altered)",
                )
    meta, att = walker.metadata, walker.attachments
    toml = meta.get("scenario", {}).get("toml")
    if toml is not None and "scenario.toml" in att and toml.encode("utf-8") != att["scenario.toml"]:
        raise _damaged(path, "the scenario text of the metadata differs from the scenario.toml "
                             "attachment")
    guid = meta.get("fmu", {}).get("guid")
    xml = att.get("modelDescription.xml")
    # FMI 2.0 names it guid, FMI 3.0 instantiationToken
    if guid is not None and xml is not None and not any(
            f'{key}="{guid}"'.encode() in xml for key in ("guid", "instantiationToken")):
        raise _damaged(path, f"FMU GUID {guid!r} of the metadata is not the one of the "
                             "modelDescription.xml attachment")
    dt_a, dt_b = meta.get(RUN_RECORD, {}).get("dt"), meta.get("run", {}).get("dt")
    if dt_a is not None and dt_b is not None and dt_a != dt_b:
        raise _damaged(path, f"step dt {dt_a!r} of {RUN_RECORD!r} differs from {dt_b!r} of 'run'")


def _check_counts(
    path: Path, summary: dict[str, str], n_samples: int, n_events: int, every: int
) -> None:
    """Refuse a complete file whose samples or events are not the summary record's counts."""
    want = {"samples": n_samples, "events": n_events, "last_k": (n_samples - 1) * every}
    for key, n in want.items():
        if summary.get(key) != str(n):
            raise _damaged(
                path,
                f"the file holds {n} for {key!r} but its summary record says "
                f"{summary.get(key)!r} (chunks lost or duplicated)",
            )


def read_run(path: str | Path, *, recover: bool = True) -> RunData:
    """Read a recording made by :class:`~cosim.recording.McapRecorder`.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file.
    recover : bool, optional
        If True (default), a file that ends early (writer killed) or has a damaged
        chunk is read up to its last complete chunk and gets status "truncated";
        if False such a file raises :class:`~cosim.errors.RecordingError`.

    Returns
    -------
    RunData
        ``t`` (n,) [s], ``signals[topic]`` (n, n_fields), events from ``/log``,
        the scenario metadata, status and message from the run summary record.

    Raises
    ------
    RecordingError
        If the file is missing, empty, not MCAP, not an auv-cosim recording, or
        (with ``recover=False``) incomplete. The message names the file.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingError(f"cannot read recording {path}: {exc.strerror}") from exc
    if not data:
        raise RecordingError(f"{path}: empty file, not an MCAP recording")
    if not data.startswith(MAGIC):
        raise RecordingError(f"{path}: not an MCAP file (bad magic bytes)")
    walker = _Walker()
    view = memoryview(data)
    pos = len(MAGIC)
    complete = False
    problem = ""
    in_summary = False  # after the data end record: copies and indexes for other readers
    digest = hashlib.sha256()  # of the CRC-less records, up to the run summary record
    digest_before_summary: Any = None
    head = RECORD_HEAD.size
    while True:
        if pos + head > len(data):
            problem = f"file ends at byte {len(data)} inside a record header"
            break
        op, length = RECORD_HEAD.unpack_from(data, pos)
        end = pos + head + length
        if end > len(data):
            problem = f"record at byte {pos} (opcode {op}) runs past the end of the file"
            break
        if op == OP_FOOTER:
            complete = data.endswith(MAGIC) and end + len(MAGIC) == len(data)
            if not complete:
                problem = "footer not followed by the closing magic"
            else:
                try:
                    summary_start, _offsets, crc = records.parse_footer(view[pos + head : end])
                except RecordDecodeError as exc:
                    raise _damaged(path, str(exc)) from None
                if summary_start and crc and (
                    summary_start > pos or zlib.crc32(view[summary_start : end - 4]) != crc
                ):
                    raise _damaged(path, "the summary section (the indexes other MCAP readers "
                                         "use) fails its CRC")
            break
        if op == OP_DATA_END:
            in_summary = True
        elif not in_summary:
            try:
                walker.record(op, view[pos + head : end])
            except RecordDecodeError as exc:
                problem = f"damaged record at byte {pos}: {exc}"
                break
            if op == OP_METADATA and walker.metadata_names[-1] == SUMMARY_RECORD:
                if digest_before_summary is None:
                    digest_before_summary = digest.copy()
            elif op in (OP_SCHEMA, OP_CHANNEL, OP_METADATA):
                digest.update(view[pos:end])
        pos = end
    if problem and not recover:
        raise RecordingError(
            f"{path}: incomplete or damaged recording ({problem}); use recover=True"
        )
    run = walker.metadata.get(RUN_RECORD)
    if run is None:
        raise RecordingError(f"{path}: not an auv-cosim recording (no {RUN_RECORD!r} metadata)")
    if walker.damaged:
        raise _damaged(path, "; ".join(walker.damaged))
    summary = walker.metadata.get(SUMMARY_RECORD)
    if complete and summary is None:
        raise _damaged(path, f"a complete file without its {SUMMARY_RECORD!r} record")
    _check_metadata(path, walker, summary, digest_before_summary)
    try:
        t0, dt = float(run["t0"]), float(run["dt"])
        epoch_ns = int(run["epoch_ns"])
        every = int(run.get("every", "1"))
    except (KeyError, ValueError) as exc:
        raise RecordingError(f"{path}: bad {RUN_RECORD!r} metadata record: {exc}") from exc
    if not (math.isfinite(t0) and math.isfinite(dt) and dt > 0.0 and 0 <= epoch_ns < 2**63
            and 1 <= every <= 2**31):
        raise _damaged(path, f"{RUN_RECORD!r}: t0 = {t0!r}, dt = {dt!r}, epoch_ns = {epoch_ns}, "
                             f"every = {every}")
    base_ns = epoch_ns + round(t0 * 1e9)
    dt_ns = round(dt * 1e9)
    if dt_ns < 1 or base_ns < 0:
        raise _damaged(path, f"{RUN_RECORD!r}: dt = {dt!r} s is below 1 ns or t0 before the epoch")

    signals: dict[str, np.ndarray] = {}
    fields: dict[str, tuple[str, ...]] = {}
    times: np.ndarray | None = None
    events: list[Event] = []
    try:
        for cid in sorted(walker.channels):
            topic, sid, meta = walker.channels[cid]
            msgs = walker.messages.get(cid, [])
            if FIELDS_KEY in meta:
                names = tuple(json.loads(meta[FIELDS_KEY]))
                schema_name, schema_data = walker.schemas[sid]
                cls = _message_class(schema_name, schema_data)
                pb_names = [f.name for f in cls.DESCRIPTOR.fields if f.number != 1]
                if len(pb_names) != len(names):
                    raise RecordingError(
                        f"{path}: topic {topic}: schema has {len(pb_names)} fields, "
                        f"channel declares {len(names)}"
                    )
                arr = _decode_doubles([raw for _, raw in msgs], cls, pb_names)
                log = np.fromiter((lt for lt, _ in msgs), dtype=np.int64, count=len(msgs))
                if times is None:
                    times = log
                elif not np.array_equal(times, log):
                    raise RecordingError(f"{path}: topic {topic} has other sample times than state")
                signals[topic] = arr
                fields[topic] = names
            elif topic == LOG_TOPIC:
                for lt, raw in msgs:
                    m = Log.FromString(raw)
                    k = (lt - base_ns) // dt_ns
                    events.append(
                        Event(
                            k=k,
                            t=t0 + k * dt,
                            level=_LEVEL_NAMES.get(m.level, "info"),
                            message=m.message,
                        )
                    )
    except (DecodeError, KeyError, ValueError, TypeError) as exc:
        raise RecordingError(f"{path}: cannot decode messages: {exc}") from exc
    if times is None:
        times = np.zeros(0, dtype=np.int64)
    # sample k is logged at base + k·dt_ns, k = 0, 1, 2, ...: anything else (chunks swapped,
    # a log time altered) is a damaged file, not a run with time running backwards
    # (a file written with McapRecorder(every=K) holds k = 0, K, 2K, ...: its run record says K)
    expected = base_ns + np.arange(times.size, dtype=np.int64) * (every * dt_ns)
    if not np.array_equal(times, expected):
        i = int(np.argmax(times != expected))
        stride = f"{i} * dt" if every == 1 else f"{i} * {every} * dt"
        raise _damaged(
            path,
            f"sample {i} is logged at t = {(int(times[i]) - base_ns) / 1e9 + t0:.9g} s, expected "
            f"{stride} = {t0 + i * every * dt:.9g} s (samples must be consecutive; chunks out of "
            "order or a log time altered)",
        )
    k_samples = (times - base_ns) // dt_ns
    t = t0 + k_samples.astype(np.float64) * dt
    if complete and summary is not None:
        _check_counts(path, summary, times.size, len(events), every)
        status, message = summary.get("status", ""), summary.get("message", "")
    else:
        status = "truncated"
        message = (
            f"recovered {len(t)} samples from the complete chunks of {path.name}: "
            f"{problem or 'no run summary record'}"
        )
    metadata = {n: m for n, m in walker.metadata.items() if n not in RESERVED_RECORDS}
    return RunData(
        t=t,
        signals=signals,
        fields=fields,
        events=events,
        metadata=metadata,
        status=status,
        message=message,
    )


def read_run_record(path: str | Path) -> dict[str, str]:
    """Return the ``auv_cosim.run`` metadata record (name, t0, dt, n_steps, epoch_ns, ...).

    The recorder writes it right after the header, so only the start of the file is read.

    Raises
    ------
    RecordingError
        If the file cannot be read or does not start with that record.
    """
    path = Path(path)
    try:
        with path.open("rb") as f:
            head = f.read(len(MAGIC))
            if head != MAGIC:
                raise RecordingError(f"{path}: not an MCAP file")
            for _ in range(2):  # the header, then the run record
                raw = f.read(RECORD_HEAD.size)
                if len(raw) < RECORD_HEAD.size:
                    break
                op, length = RECORD_HEAD.unpack(raw)
                body = f.read(length)
                if op == OP_METADATA:
                    name, items = records.parse_metadata(body)
                    if name == RUN_RECORD:
                        return items
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror}") from exc
    except RecordDecodeError as exc:
        raise RecordingError(f"{path}: damaged start of file: {exc}") from exc
    raise RecordingError(f"{path}: not an auv-cosim recording (no {RUN_RECORD!r} metadata)")
