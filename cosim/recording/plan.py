"""The plan of a recording: its topics and the names of its metadata records.

For every topic: its name, schema name, schema bytes (a serialized protobuf
``FileDescriptorSet``, encoding ``protobuf``) and channel metadata; for the signal
topics also the fixed wire layout that encodes one row of doubles
(:class:`~cosim.recording.schemas.FixedLayout`). The MCAP recorder and the live server
both publish exactly these, so a viewer sees the same topics, schemas and bytes either
way; the reader finds the signal topics and the run's records by the names here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from cosim.channels import HULL_TOPIC, LOG_TOPIC, PATH_TOPIC, TF_TOPIC
from cosim.observer import RunInfo
from cosim.recording.schemas import FixedLayout, file_descriptor_set, signal_message_classes

__all__ = [
    "DIGEST_KEY",
    "FIELDS_KEY",
    "RESERVED_RECORDS",
    "RUN_RECORD",
    "SUMMARY_RECORD",
    "DisplayTopic",
    "SignalTopic",
    "display_topics",
    "signal_topics",
]

#: Channel metadata key holding the JSON list of the original field names.
FIELDS_KEY = "auv_cosim.fields"
#: Metadata record written at start: what the reader needs to rebuild sample times.
RUN_RECORD = "auv_cosim.run"
#: Metadata record written at finish: status, message, sample and event counts.
SUMMARY_RECORD = "auv_cosim.summary"
#: The records above, which a run's own metadata may not use.
RESERVED_RECORDS = (RUN_RECORD, SUMMARY_RECORD)
#: Summary record key: SHA-256 of the records MCAP gives no CRC (see
#: :mod:`cosim.recording.mcap_writer`).
DIGEST_KEY = "records_sha256"


@dataclass(frozen=True)
class SignalTopic:
    """One signal channel: a timestamp and one double per field."""

    topic: str
    schema_name: str
    schema: bytes
    metadata: dict[str, str]
    layout: FixedLayout[Any]

    def encode(self, ts: bytes, row: np.ndarray) -> bytes:
        """Return the message bytes for the encoded timestamp ``ts`` and one row of values."""
        buf = bytearray(self.layout.body)
        view = np.ndarray((len(buf) - 7,), dtype="<f8", buffer=buf, offset=0, strides=(1,))
        view[self.layout.offsets] = row
        return ts + bytes(buf)


@dataclass(frozen=True)
class DisplayTopic:
    """One Foxglove display topic (``foxglove.*`` schema)."""

    topic: str
    schema_name: str
    schema: bytes


def signal_topics(info: RunInfo) -> list[SignalTopic]:
    """Return the signal topics of ``info.channels``, in order."""
    topics = [ch.topic for ch in info.channels]
    classes, full_names, pb_fields = signal_message_classes(
        topics, [ch.fields for ch in info.channels]
    )
    out = []
    for ch, cls, full, names in zip(info.channels, classes, full_names, pb_fields, strict=True):

        def fill(msg, values, _names=names):  # noqa: ANN001
            for n, v in zip(_names, values, strict=True):
                setattr(msg, n, v)

        out.append(
            SignalTopic(
                topic=ch.topic,
                schema_name=full,
                schema=file_descriptor_set(cls.DESCRIPTOR),
                metadata={FIELDS_KEY: json.dumps(list(ch.fields))},
                layout=FixedLayout(fill, cls, len(ch.fields)),
            )
        )
    return out


def display_topics() -> list[DisplayTopic]:
    """Return ``/tf``, ``/auv/hull``, ``/auv/planned_path`` and ``/log``, in that order."""
    return [
        DisplayTopic(topic, f"foxglove.{cls.DESCRIPTOR.name}", file_descriptor_set(cls.DESCRIPTOR))
        for topic, cls in (
            (TF_TOPIC, FrameTransform),
            (HULL_TOPIC, SceneUpdate),
            (PATH_TOPIC, PosesInFrame),
            (LOG_TOPIC, Log),
        )
    ]
