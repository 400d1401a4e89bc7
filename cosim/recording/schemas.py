"""Protobuf schemas of the recorded topics, built from descriptors at run time.

Every signal channel becomes one proto3 message ``auv_cosim.<Name>`` whose field 1 is
a ``google.protobuf.Timestamp`` named ``timestamp`` followed by one ``double`` per
channel field (names sanitized for protobuf). The MCAP schema of a message type is
its serialized ``FileDescriptorSet`` (the file and all its dependencies).

:class:`FixedLayout` is the fast encoder of the per-sample path: a message whose only
varying parts are doubles (and the timestamp) has a constant wire layout, so it is
serialized once by the protobuf library with sentinel values, and each sample only
overwrites the eight bytes of every double in place. The timestamp, whose varint
length varies, is prepended by :class:`TimestampEncoder` (a concatenation of two
protobuf encodings is the encoding of the merged message).
"""

from __future__ import annotations

import re
import struct
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Generic, TypeVar

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2
from google.protobuf.descriptor import Descriptor, FileDescriptor
from google.protobuf.message import Message

from cosim.recording import varint

if TYPE_CHECKING:
    # The C (upb) backend's descriptor types: ``Message.DESCRIPTOR`` is one of these at
    # run time when protobuf uses upb (its default).
    from google._upb._message import Descriptor as _UpbDescriptor
    from google._upb._message import FileDescriptor as _UpbFileDescriptor

__all__ = [
    "FixedLayout",
    "TimestampEncoder",
    "file_descriptor_set",
    "message_name_for_topic",
    "protobuf_field_names",
    "signal_message_classes",
]

PACKAGE = "auv_cosim"
_IDENT = re.compile(r"[^A-Za-z0-9_]")


def _sanitize(name: str) -> str:
    """Return a protobuf identifier for ``name`` (letters, digits, underscores)."""
    ident = _IDENT.sub("_", name)
    if not ident or not ident[0].isalpha():
        ident = "f_" + ident
    return ident


def protobuf_field_names(fields: Sequence[str]) -> tuple[str, ...]:
    """Sanitize and de-duplicate channel field names for protobuf.

    ``timestamp`` is reserved (field 1); collisions get a numeric suffix.

    Parameters
    ----------
    fields : sequence of str
        Channel field names in order.

    Returns
    -------
    tuple of str
        One protobuf field name per channel field, same order.
    """
    taken = {"timestamp"}
    out = []
    for name in fields:
        base = _sanitize(name)
        cand, i = base, 2
        while cand.lower() in taken:
            cand, i = f"{base}_{i}", i + 1
        taken.add(cand.lower())
        out.append(cand)
    return tuple(out)


def message_name_for_topic(topic: str) -> str:
    """Return a message name for a topic: ``/auv/state`` -> ``State``.

    The path components are CamelCased; a leading ``auv`` component is dropped
    (``/controller/fnn`` -> ``ControllerFnn``).
    """
    parts = [p for p in re.split(r"[^A-Za-z0-9]+", topic) if p]
    if len(parts) > 1 and parts[0].lower() == "auv":
        parts = parts[1:]
    name = "".join(p[:1].upper() + p[1:] for p in parts) or "Signal"
    return name if name[0].isalpha() else "S" + name


def signal_message_classes(
    topics: Sequence[str], fields: Sequence[Sequence[str]]
) -> tuple[list[type[Message]], list[str], list[tuple[str, ...]]]:
    """Build one protobuf message class per signal channel.

    Parameters
    ----------
    topics : sequence of str
        Channel topics.
    fields : sequence of sequence of str
        Field names of each channel.

    Returns
    -------
    classes : list of protobuf message classes
    full_names : list of str
        ``auv_cosim.<Name>``, unique.
    pb_fields : list of tuple of str
        The sanitized protobuf field names of each channel.
    """
    pool = descriptor_pool.DescriptorPool()
    pool.AddSerializedFile(timestamp_pb2.DESCRIPTOR.serialized_pb)
    used: set[str] = set()
    classes, full_names, pb_fields = [], [], []
    for topic, flds in zip(topics, fields, strict=True):
        name, i = message_name_for_topic(topic), 2
        base = name
        while name in used:
            name, i = f"{base}{i}", i + 1
        used.add(name)
        names = protobuf_field_names(flds)
        fdp = descriptor_pb2.FileDescriptorProto(
            name=f"{PACKAGE}/{name}.proto",
            package=PACKAGE,
            syntax="proto3",
            dependency=["google/protobuf/timestamp.proto"],
        )
        msg = fdp.message_type.add(name=name)
        msg.field.add(
            name="timestamp",
            number=1,
            label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL,
            type=descriptor_pb2.FieldDescriptorProto.TYPE_MESSAGE,
            type_name=".google.protobuf.Timestamp",
        )
        for j, fname in enumerate(names):
            msg.field.add(
                name=fname,
                number=j + 2,
                label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL,
                type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
            )
        pool.AddSerializedFile(fdp.SerializeToString())
        desc = pool.FindMessageTypeByName(f"{PACKAGE}.{name}")
        classes.append(message_factory.GetMessageClass(desc))
        full_names.append(desc.full_name)
        pb_fields.append(names)
    return classes, full_names, pb_fields


def file_descriptor_set(descriptor: Descriptor | _UpbDescriptor) -> bytes:
    """Serialize the ``FileDescriptorSet`` of a message type (dependencies first).

    Parameters
    ----------
    descriptor : google.protobuf.descriptor.Descriptor
        The message type.

    Returns
    -------
    bytes
        The MCAP schema data for encoding ``protobuf``.
    """
    fds = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: FileDescriptor | _UpbFileDescriptor) -> None:
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        fdp = fds.file.add()
        fd.CopyToProto(fdp)

    add(descriptor.file)
    return fds.SerializeToString()


class TimestampEncoder:
    """Encode field 1 (``google.protobuf.Timestamp timestamp``) for a time in ns.

    Both ``seconds`` and ``nanos`` are always written (valid protobuf; a decoder
    gives the same message as the canonical encoding). Varints are cached, since a
    run at a fixed step revisits the same few ``nanos`` values.
    """

    def __init__(self) -> None:
        self._s = -1
        self._heads: tuple[bytes, ...] = ()
        self._nsec: dict[int, bytes] = {}

    def __call__(self, t_ns: int) -> bytes:
        """Return the bytes of ``timestamp = t_ns`` (t_ns >= 0 [ns])."""
        s, ns = divmod(t_ns, 1_000_000_000)
        if s != self._s:  # field tag, length and seconds for each nanos length 2..6
            sec = b"\x08" + varint.encode(s)
            self._heads = tuple(b"\x0a" + bytes((len(sec) + n,)) + sec for n in range(7))
            self._s = s
        b = self._nsec.get(ns)
        if b is None:
            if len(self._nsec) > 100_000:
                self._nsec.clear()
            b = self._nsec[ns] = b"\x10" + varint.encode(ns)
        return self._heads[len(b)] + b


#: The message type of a :class:`FixedLayout`.
_MessageT = TypeVar("_MessageT", bound=Message)


class FixedLayout(Generic[_MessageT]):
    """Constant wire layout of a message whose varying fields are doubles.

    Parameters
    ----------
    fill : callable(message, values)
        Sets the message's varying double fields from a sequence of floats, in
        the order of the values vector (constant fields are set by ``fill`` too).
    message_class : protobuf message class
    n_values : int
        Length of the values vector.

    Attributes
    ----------
    body : bytes
        Serialized message without the timestamp, sentinel values in place.
    offsets : (n_values,) ndarray of int
        Byte offset within ``body`` of the little-endian double of each value.
    """

    def __init__(
        self,
        fill: Callable[[_MessageT, Sequence[float]], None],
        message_class: type[_MessageT],
        n_values: int,
    ) -> None:
        sentinels = [float.fromhex(f"0x1.{i + 1:05x}5a5a5a5a5p+700") for i in range(n_values)]
        msg = message_class()
        fill(msg, sentinels)
        body = msg.SerializeToString(deterministic=True)
        offsets = []
        for s in sentinels:
            pattern = struct.pack("<d", s)
            at = body.find(pattern)
            if at < 0 or body.find(pattern, at + 1) >= 0:
                raise RuntimeError(f"{message_class.__name__}: no unique slot for a double")
            offsets.append(at)
        self.body = body
        self.offsets = np.asarray(offsets, dtype=np.int64)
        self.message_class = message_class
        self.n_values = n_values

    def packer(self) -> Callable[[bytes, Sequence[float]], bytes]:
        """Return ``pack(ts, values)``: the message bytes (encoded timestamp ``ts`` first).

        One ``struct.pack`` of the values between the constant bytes of :attr:`body`;
        the same bytes as writing the values into a copy of the body.
        """
        offs = self.offsets.tolist()
        order = sorted(range(self.n_values), key=offs.__getitem__)
        fmt, consts, pos = "<", [], 0
        for i in order:
            gap = self.body[pos : offs[i]]
            fmt += f"{len(gap)}sd"
            consts.append(gap)
            pos = offs[i] + 8
        tail = self.body[pos:]
        st = struct.Struct(fmt + f"{len(tail)}s")
        pairs = list(zip(consts, order, strict=True))

        def pack(ts: bytes, values: Sequence[float]) -> bytes:
            args: list[Any] = []
            for gap, i in pairs:
                args += (gap, values[i])
            return ts + st.pack(*args, tail)

        return pack
