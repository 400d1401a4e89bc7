"""MCAP records (spec: https://mcap.dev/spec): opcodes, layouts, encoders and decoders.

Each record of the format is written down once here, its encoder beside its decoder:
the writer (:mod:`cosim.recording.mcap_format`, :mod:`cosim.recording.frames`) and the
reader (:mod:`cosim.recording.reader`) take opcodes, fixed-size layouts
(:class:`struct.Struct`, little-endian as the spec has it) and field order from here. A
record is ``opcode (uint8), content length (uint64), content``; strings are a uint32 byte
length and UTF-8, maps a uint32 byte length and key/value pairs.

Decoders take a record's content (a ``bytes`` or ``memoryview``) and raise
:class:`RecordDecodeError` when it is cut short or inconsistent.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable

__all__ = [
    "ATTACHMENT_TIMES",
    "CHANNEL_IDS",
    "CHUNK_HEAD",
    "MAGIC",
    "MESSAGE",
    "MESSAGE_RECORD_CHANNEL",
    "MESSAGE_RECORD_HEAD",
    "MESSAGE_SEQ_TIMES",
    "OP_ATTACHMENT",
    "OP_ATTACHMENT_INDEX",
    "OP_CHANNEL",
    "OP_CHUNK",
    "OP_CHUNK_INDEX",
    "OP_DATA_END",
    "OP_FOOTER",
    "OP_HEADER",
    "OP_MESSAGE",
    "OP_MESSAGE_INDEX",
    "OP_METADATA",
    "OP_METADATA_INDEX",
    "OP_SCHEMA",
    "OP_STATISTICS",
    "OP_SUMMARY_OFFSET",
    "RECORD_HEAD",
    "RecordDecodeError",
    "attachment",
    "attachment_index",
    "channel",
    "chunk_head",
    "chunk_index",
    "data_end",
    "footer",
    "header",
    "message_index",
    "metadata",
    "metadata_index",
    "parse_attachment",
    "parse_channel",
    "parse_chunk",
    "parse_footer",
    "parse_metadata",
    "parse_schema",
    "read_string",
    "read_string_map",
    "record",
    "schema",
    "statistics",
    "string",
    "string_map",
    "summary_offset",
    "summary_section",
]

MAGIC = b"\x89MCAP0\r\n"

# opcodes
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX = 7, 8, 9, 10
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 11, 12, 13, 14, 15

#: every record's head: opcode, content length
RECORD_HEAD = struct.Struct("<BQ")
#: a message's content before its data: channel id, sequence, log time, publish time
MESSAGE = struct.Struct("<HIQQ")
#: a whole message record up to its data (record head and :data:`MESSAGE`) ...
MESSAGE_RECORD_HEAD = struct.Struct("<BQHIQQ")
#: ... in two parts: up to the channel id (opcode, length, channel id), ...
MESSAGE_RECORD_CHANNEL = struct.Struct("<BQH")
#: ... and the rest (sequence, log time, publish time)
MESSAGE_SEQ_TIMES = struct.Struct("<IQQ")
#: a chunk's content before its compression: start and end time, uncompressed size and CRC
CHUNK_HEAD = struct.Struct("<QQQI")
#: an attachment's content before its name: log time, create time
ATTACHMENT_TIMES = struct.Struct("<QQ")
#: a channel's content before its topic: channel id, schema id
CHANNEL_IDS = struct.Struct("<HH")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_FOOTER = struct.Struct("<QQI")  # summary start, summary offset start, summary CRC
_CHUNK_INDEX_HEAD = struct.Struct("<QQQQ")  # start and end time, chunk offset and length
_SIZES = struct.Struct("<QQ")
_STATISTICS_HEAD = struct.Struct("<QHIIIIQQ")
_COUNT = struct.Struct("<HQ")  # channel id and a uint64: map entries of counts and offsets
_SUMMARY_OFFSET = struct.Struct("<BQQ")


class RecordDecodeError(Exception):
    """A record's content is cut short or does not add up."""


# ---------------------------------------------------------------- primitives
def string(text: str) -> bytes:
    """Encode an MCAP string (uint32 length, UTF-8 bytes)."""
    raw = text.encode("utf-8")
    return _U32.pack(len(raw)) + raw


def string_map(items: dict[str, str]) -> bytes:
    """Encode an MCAP map of strings (uint32 byte length, key/value strings)."""
    body = b"".join(string(k) + string(v) for k, v in items.items())
    return _U32.pack(len(body)) + body


def record(opcode: int, content: bytes) -> bytes:
    """Frame ``content`` as one record (opcode, uint64 length, content)."""
    return RECORD_HEAD.pack(opcode, len(content)) + content


def read_string(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    """Decode the string at ``pos``: (text, position after it)."""
    try:
        (n,) = _U32.unpack_from(buf, pos)
        end = pos + 4 + n
        if end > len(buf):
            raise RecordDecodeError("string runs past its record")
        return bytes(buf[pos + 4 : end]).decode("utf-8"), end
    except (struct.error, UnicodeDecodeError) as exc:
        raise RecordDecodeError(f"string at byte {pos}: {exc}") from exc


def read_string_map(buf: bytes | memoryview, pos: int) -> tuple[dict[str, str], int]:
    """Decode the map of strings at ``pos``: (items, position after it)."""
    try:
        (n,) = _U32.unpack_from(buf, pos)
    except struct.error as exc:
        raise RecordDecodeError(f"map at byte {pos}: {exc}") from exc
    end = pos + 4 + n
    out: dict[str, str] = {}
    pos += 4
    while pos < end:
        k, pos = read_string(buf, pos)
        v, pos = read_string(buf, pos)
        out[k] = v
    return out, end


def _u64_map(items: Iterable[tuple[int, int]]) -> bytes:
    """Encode a map of uint16 -> uint64 (uint32 byte length, pairs)."""
    body = b"".join(_COUNT.pack(c, n) for c, n in items)
    return _U32.pack(len(body)) + body


# ---------------------------------------------------------------- data section
def header(profile: str, library: str) -> bytes:
    """Encode the header record."""
    return record(OP_HEADER, string(profile) + string(library))


def schema(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    """Encode a schema record."""
    content = _U16.pack(schema_id) + string(name) + string(encoding) + _U32.pack(len(data))
    return record(OP_SCHEMA, content + data)


def parse_schema(body: bytes | memoryview) -> tuple[int, str, str, bytes]:
    """Decode a schema record's content: (id, name, encoding, data)."""
    try:
        (sid,) = _U16.unpack_from(body, 0)
        name, pos = read_string(body, 2)
        encoding, pos = read_string(body, pos)
        (n,) = _U32.unpack_from(body, pos)
    except struct.error as exc:
        raise RecordDecodeError(f"schema: {exc}") from exc
    return sid, name, encoding, bytes(body[pos + 4 : pos + 4 + n])


def channel(
    channel_id: int, schema_id: int, topic: str, encoding: str, meta: dict[str, str]
) -> bytes:
    """Encode a channel record."""
    content = CHANNEL_IDS.pack(channel_id, schema_id) + string(topic) + string(encoding)
    return record(OP_CHANNEL, content + string_map(meta))


def parse_channel(body: bytes | memoryview) -> tuple[int, int, str, str, dict[str, str]]:
    """Decode a channel record's content: (id, schema id, topic, encoding, metadata)."""
    try:
        cid, sid = CHANNEL_IDS.unpack_from(body, 0)
    except struct.error as exc:
        raise RecordDecodeError(f"channel: {exc}") from exc
    topic, pos = read_string(body, 4)
    encoding, pos = read_string(body, pos)
    meta, _ = read_string_map(body, pos)
    return cid, sid, topic, encoding, meta


def metadata(name: str, items: dict[str, str]) -> bytes:
    """Encode a metadata record."""
    return record(OP_METADATA, string(name) + string_map(items))


def parse_metadata(body: bytes | memoryview) -> tuple[str, dict[str, str]]:
    """Decode a metadata record's content: (name, items)."""
    name, pos = read_string(body, 0)
    items, _ = read_string_map(body, pos)
    return name, items


def attachment(name: str, media_type: str, data: bytes, t_ns: int) -> bytes:
    """Encode an attachment record (log time = create time = ``t_ns``) with its CRC."""
    content = (
        ATTACHMENT_TIMES.pack(t_ns, t_ns) + string(name) + string(media_type)
        + _U64.pack(len(data)) + data
    )  # fmt: skip
    return record(OP_ATTACHMENT, content + _U32.pack(zlib.crc32(content)))


def parse_attachment(body: bytes | memoryview) -> tuple[str, str, memoryview, bool]:
    """Decode an attachment record's content: (name, media type, data, CRC good).

    A CRC of 0 means none was written (good).
    """
    name, pos = read_string(body, ATTACHMENT_TIMES.size)
    media_type, pos = read_string(body, pos)
    try:
        (n,) = _U64.unpack_from(body, pos)
        end = pos + 8 + n
        if end + 4 != len(body):
            raise RecordDecodeError(f"attachment {name!r}: data length disagrees with its record")
        (crc,) = _U32.unpack_from(body, end)
    except struct.error as exc:
        raise RecordDecodeError(f"attachment {name!r}: {exc}") from exc
    view = memoryview(body)
    return name, media_type, view[pos + 8 : end], not crc or zlib.crc32(view[:end]) == crc


def chunk_head(
    t0: int, t1: int, size: int, crc: int, compression: str, compressed_size: int
) -> bytes:
    """Encode a chunk record up to its records: record head, times, sizes, CRC, compression.

    The compressed records follow it (written separately, so they are not copied).
    """
    content = CHUNK_HEAD.pack(t0, t1, size, crc) + string(compression) + _U64.pack(compressed_size)
    return RECORD_HEAD.pack(OP_CHUNK, len(content) + compressed_size) + content


def parse_chunk(body: bytes | memoryview) -> tuple[int, int, int, int, str, memoryview]:
    """Decode a chunk record's content: (t0, t1, uncompressed size, CRC, compression, data)."""
    try:
        t0, t1, size, crc = CHUNK_HEAD.unpack_from(body, 0)
        compression, pos = read_string(body, CHUNK_HEAD.size)
        (n,) = _U64.unpack_from(body, pos)
    except struct.error as exc:
        raise RecordDecodeError(f"chunk: {exc}") from exc
    data = memoryview(body)[pos + 8 : pos + 8 + n]
    if len(data) != n:
        raise RecordDecodeError("chunk data runs past its record")
    return t0, t1, size, crc, compression, data


def message_index(channel_id: int, entries: bytes) -> bytes:
    """Encode a message index record; ``entries`` are (log time, offset) uint64 pairs."""
    return record(OP_MESSAGE_INDEX, struct.pack("<HI", channel_id, len(entries)) + entries)


def data_end(crc: int) -> bytes:
    """Encode the data end record (CRC of the data section, 0 for none)."""
    return record(OP_DATA_END, _U32.pack(crc))


# ---------------------------------------------------------------- summary section
def metadata_index(at: int, length: int, name: str) -> bytes:
    """Encode a metadata index record: where the metadata record ``name`` is."""
    return record(OP_METADATA_INDEX, _SIZES.pack(at, length) + string(name))


def attachment_index(
    at: int, length: int, t_ns: int, data_size: int, name: str, media_type: str
) -> bytes:
    """Encode an attachment index record: where the attachment ``name`` is."""
    content = struct.pack("<QQQQQ", at, length, t_ns, t_ns, data_size)
    return record(OP_ATTACHMENT_INDEX, content + string(name) + string(media_type))


def chunk_index(
    t0: int, t1: int, at: int, length: int, index_offsets: Iterable[tuple[int, int]],
    index_length: int, compression: str, compressed_size: int, size: int,
) -> bytes:  # fmt: skip
    """Encode a chunk index record: where the chunk and its message indexes are."""
    return record(
        OP_CHUNK_INDEX,
        _CHUNK_INDEX_HEAD.pack(t0, t1, at, length) + _u64_map(index_offsets)
        + _U64.pack(index_length) + string(compression) + _SIZES.pack(compressed_size, size),
    )  # fmt: skip


def statistics(
    counts: dict[int, int], n_schemas: int, n_channels: int, n_attachments: int,
    n_metadata: int, n_chunks: int, first_time: int, last_time: int,
) -> bytes:  # fmt: skip
    """Encode the statistics record; ``counts`` are the messages of each channel."""
    head = _STATISTICS_HEAD.pack(
        sum(counts.values()), n_schemas, n_channels, n_attachments, n_metadata, n_chunks,
        first_time, last_time,
    )  # fmt: skip
    return record(OP_STATISTICS, head + _u64_map(counts.items()))


def summary_offset(opcode: int, start: int, length: int) -> bytes:
    """Encode a summary offset record: where the group of ``opcode`` records is."""
    return record(OP_SUMMARY_OFFSET, _SUMMARY_OFFSET.pack(opcode, start, length))


def footer(summary: bytes | bytearray, summary_start: int, summary_offset_start: int) -> bytes:
    """Encode the footer record (the CRC of ``summary`` and the footer), then the magic."""
    head = RECORD_HEAD.pack(OP_FOOTER, _FOOTER.size) + _SIZES.pack(
        summary_start, summary_offset_start
    )
    crc = zlib.crc32(head, zlib.crc32(summary))
    return head + _U32.pack(crc) + MAGIC


def summary_section(groups: Iterable[tuple[int, bytes]], summary_start: int) -> bytes:
    """Encode the end of a file: the summary section, its offsets, the footer, the magic.

    ``groups`` are (opcode, records) in file order, empty ones left out; the section
    starts at file offset ``summary_start``.
    """
    summary = bytearray()
    offsets = bytearray()
    for opcode, data in groups:
        if data:
            offsets += summary_offset(opcode, summary_start + len(summary), len(data))
            summary += data
    summary_offset_start = summary_start + len(summary)
    summary += offsets
    return bytes(summary + footer(summary, summary_start, summary_offset_start))


def parse_footer(body: bytes | memoryview) -> tuple[int, int, int]:
    """Decode a footer's content: (summary start, summary offset start, summary CRC)."""
    if len(body) != _FOOTER.size:
        raise RecordDecodeError(f"footer of {len(body)} bytes (MCAP's has {_FOOTER.size})")
    start, offsets, crc = _FOOTER.unpack_from(body, 0)
    return start, offsets, crc
