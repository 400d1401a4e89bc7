"""When the recorder writes the display topics, and the republished messages' bytes.

The display topics (``/tf``, ``/auv/hull``, ``/auv/planned_path``) are for viewers, not
signals: the vehicle's two transforms go with every few samples (``tf_rate_hz``), the
static world -> ned transform and the hull are republished every ``republish_period_s``
of simulation time and the planned path every ``path_period_s`` (late joiners of a
viewer see them). :class:`DisplaySchedule` holds that schedule for both sample paths of
:class:`~cosim.recording.McapRecorder` and builds the republished messages.

Protobuf writes a message's fields in number order and ``timestamp`` is field 1 of
``foxglove.FrameTransform``, ``foxglove.PosesInFrame`` and the hull's
``foxglove.SceneEntity``, so each republished message is its timestamp field followed by
constant bytes (the hull: field 2 of ``SceneUpdate`` around the entity). Those templates
are checked against protobuf's own serialization at start; protobuf serializes instead if
they ever differ.
"""

from __future__ import annotations

from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from cosim.recording import scene, varint

__all__ = ["DisplaySchedule", "timestamp_field"]

#: Tag of ``SceneUpdate.entities`` (field 2, length-delimited): the hull's one entity.
_HULL_ENTITY = b"\x12"


def timestamp_field(t_ns: int) -> bytes:
    """Encode field 1 ``google.protobuf.Timestamp timestamp`` as protobuf does (t_ns >= 0).

    Zero ``seconds`` or ``nanos`` are left out (proto3), unlike
    :class:`~cosim.recording.schemas.TimestampEncoder`, which writes both; this is the
    encoding of the foxglove messages serialized by protobuf.
    """
    s, ns = divmod(t_ns, 1_000_000_000)
    inner = (b"\x08" + varint.encode(s) if s else b"") + (
        b"\x10" + varint.encode(ns) if ns else b""
    )
    return b"\x0a" + bytes((len(inner),)) + inner


class DisplaySchedule:
    """The display topics of one run: which sample carries what, and the messages' bytes.

    Parameters
    ----------
    dt : float
        Sample period [s].
    tf_rate_hz, republish_period_s, path_period_s : float
        As for :class:`~cosim.recording.McapRecorder` [Hz, s, s].
    path : PosesInFrame
        The planned path (:func:`cosim.recording.scene.planned_path`), without timestamp.
    tf_cid, hull_cid, path_cid : int
        The channel ids of ``/tf``, ``/auv/hull`` and ``/auv/planned_path``.

    Attributes
    ----------
    tf_every : int
        Samples between the vehicle's transforms (``max(1, round(1 / (tf_rate_hz * dt)))``).
    next_tf : int
        The sample index whose transforms are next.
    next_republish : int
        The sample index at which :meth:`republished` is next due.
    """

    def __init__(
        self, *, dt: float, tf_rate_hz: float, republish_period_s: float,
        path_period_s: float, path: PosesInFrame, tf_cid: int, hull_cid: int, path_cid: int,
    ) -> None:  # fmt: skip
        self.tf_every = max(1, round(1.0 / (tf_rate_hz * dt)))
        self.next_tf = 0
        self._republish_every = max(1, round(republish_period_s / dt))
        self.next_republish = 0
        self._path_every = max(1, round(path_period_s / dt))
        self._next_path = 0
        self.tf_cid, self._hull_cid, self._path_cid = tf_cid, hull_cid, path_cid
        self._path_msg = path
        self._hull_msg = SceneUpdate.FromString(scene.hull_scene_update(0))
        self._templates = self._checked_templates()

    def republished(self, k: int, t_ns: int) -> list[tuple[int, bytes]]:
        """Return the messages republished at sample ``k`` (channel id, data); advance.

        Call it for the first sample at or after :attr:`next_republish`.
        """
        tpl = self._templates
        if tpl is not None:
            ts = timestamp_field(t_ns)
            entity = ts + tpl[1]
            msgs = [
                (self.tf_cid, ts + tpl[0]),
                (self._hull_cid, _HULL_ENTITY + varint.encode(len(entity)) + entity),
            ]
        else:
            msgs = [
                (self.tf_cid, scene.world_to_ned(t_ns)),
                (self._hull_cid, self._hull_bytes(t_ns)),
            ]
        self.next_republish = k + self._republish_every
        if k >= self._next_path:
            path = ts + tpl[2] if tpl is not None else self._path_bytes(t_ns)
            msgs.append((self._path_cid, path))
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

    def _checked_templates(self) -> tuple[bytes, bytes, bytes] | None:
        """Return the republished messages' bytes after the timestamp, None if not protobuf's.

        (world -> ned, hull entity, planned path), checked against protobuf at a few times.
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
            ts = timestamp_field(t_ns)
            entity = ts + tpl[1]
            if (
                ts + tpl[0] != scene.world_to_ned(t_ns)
                or _HULL_ENTITY + varint.encode(len(entity)) + entity != self._hull_bytes(t_ns)
                or ts + tpl[2] != self._path_bytes(t_ns)
            ):
                return None
        return tpl
