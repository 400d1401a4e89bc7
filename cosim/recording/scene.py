"""Foxglove 3-D messages: frames, the vehicle's transforms, hull, planned path, log entries.

Frames: ``world`` is ENU (what 3-D viewers expect), ``ned`` is the navigation frame of
the plant, ``auv`` is the body frame (x forward, y starboard, z down). The static
transform world -> ned is the 180° rotation about (1, 1, 0)/√2, quaternion
(x, y, z, w) = (√½, √½, 0, 0); ned -> auv comes from eta. ``auv_level`` is a display
frame for a following camera: z up, at the vehicle's position, turned by its heading
only (world -> auv_level: ENU translation, yaw π/2 − ψ about z), so a viewer that
follows it shows the scene the right way up while the vehicle pitches and rolls.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol, cast

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf.timestamp_pb2 import Timestamp

from cosim.recording.schemas import FixedLayout, TimestampEncoder

__all__ = [
    "AUV_FRAME",
    "LEVEL_FRAME",
    "LOG_LEVELS",
    "NED_FRAME",
    "WORLD_FRAME",
    "WORLD_TO_NED_QUATERNION",
    "euler_to_quaternion",
    "fill_frame_transform",
    "fill_level_transform",
    "hull_scene_update",
    "log_message",
    "planned_path",
    "transform_layouts",
    "transform_table",
    "transform_values",
    "vehicle_transforms",
    "world_to_ned",
]

WORLD_FRAME = "world"
NED_FRAME = "ned"
AUV_FRAME = "auv"
LEVEL_FRAME = "auv_level"
#: (x, y, z, w) of the world(ENU) -> ned rotation.
WORLD_TO_NED_QUATERNION = (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)
#: Event level -> foxglove.Log.Level value.
LOG_LEVELS = {"debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}


def euler_to_quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of the ZYX Euler angles, R = R_z(psi) R_y(theta) R_x(phi).

    Parameters
    ----------
    phi, theta, psi : float [rad]
        Roll, pitch, yaw of the body frame in NED (Fossen, eq. 2.18).

    Returns
    -------
    tuple of float
        Unit quaternion (x, y, z, w) of the body -> NED rotation.
    """
    (cr, cp, cy), (sr, sp, sy) = _math_trig([0.5 * phi, 0.5 * theta, 0.5 * psi])
    return _quaternion(cr, sr, cp, sp, cy, sy)


def _quaternion(cr: Any, sr: Any, cp: Any, sp: Any, cy: Any, sy: Any) -> tuple[Any, Any, Any, Any]:
    """(x, y, z, w) from the cosines and sines of the half Euler angles (floats or arrays)."""
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def _math_trig(angles: list[float]) -> tuple[list[float], list[float]]:
    """Cosines and sines of ``angles`` with ``math`` (ValueError for an infinite one)."""
    return [math.cos(a) for a in angles], [math.sin(a) for a in angles]


def _math_trig_arrays(angles: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Cosines and sines of equal-length arrays of angles with ``math``, element for element."""
    shape = (len(angles), len(angles[0]))
    flat = np.concatenate(angles).tolist()
    cos = np.fromiter(map(math.cos, flat), np.float64, len(flat)).reshape(shape)
    sin = np.fromiter(map(math.sin, flat), np.float64, len(flat)).reshape(shape)
    return cos, sin


def transform_values(
    eta: Sequence[Any] | np.ndarray,
    trig: Callable[[list[Any]], tuple[Any, Any]] = _math_trig,
) -> tuple[Any, ...]:
    """Return the 14 doubles of the ned -> auv and world -> auv_level transforms of ``eta``.

    The one definition of the vehicle's transforms: :func:`vehicle_transforms` calls it
    with floats, :func:`transform_table` (the recorder's block path) with one array per
    component (a value per sample), so both give the same bits: the same operations in
    the same order, and the sines and cosines from ``math`` either way (``trig`` maps
    ``math.cos`` and ``math.sin`` over the arrays there; numpy's own may differ in the
    last bit on some CPUs).

    Parameters
    ----------
    eta : sequence of 6 floats or of 6 arrays
        x, y, z [m] (NED), phi, theta, psi [rad] (ZYX Euler angles).
    trig : callable, optional
        Maps a list of angles to (their cosines, their sines), element for element.

    Returns
    -------
    tuple of 14 floats or arrays
        ned -> auv (x, y, z, qx, qy, qz, qw: the position and :func:`euler_to_quaternion`),
        then world -> auv_level (the ENU position y, x, -z and the yaw pi/2 - psi about z).

    Raises
    ------
    ValueError
        If an angle is infinite (from ``math``).
    """
    x, y, z, phi, theta, psi = eta[:6]
    halves = [0.5 * phi, 0.5 * theta, 0.5 * psi, 0.5 * (0.5 * math.pi - psi)]
    (cr, cp, cy, c_yaw), (sr, sp, sy, s_yaw) = trig(halves)
    return (x, y, z, *_quaternion(cr, sr, cp, sp, cy, sy), y, x, -z, 0.0, 0.0, s_yaw, c_yaw)


def transform_table(eta: np.ndarray) -> np.ndarray:
    """Return :func:`transform_values` of many poses: (m, 14) for ``eta`` of shape (m, 6).

    The same bits as :func:`transform_values` of each row (``math`` mapped over the
    columns). Raises ValueError if an angle is infinite.
    """
    columns = transform_values(eta.T, _math_trig_arrays)
    out = np.empty((len(eta), len(columns)))
    for i, column in enumerate(columns):
        out[:, i] = column
    return out


def _fill_transform(msg: FrameTransform, parent: str, child: str, values: Sequence[float]) -> None:
    msg.parent_frame_id = parent
    msg.child_frame_id = child
    t, q = msg.translation, msg.rotation
    t.x, t.y, t.z = values[0], values[1], values[2]
    q.x, q.y, q.z, q.w = values[3], values[4], values[5], values[6]


def fill_frame_transform(msg: FrameTransform, values: Sequence[float]) -> None:
    """Set a ned -> auv ``foxglove.FrameTransform`` from (x, y, z, qx, qy, qz, qw)."""
    _fill_transform(msg, NED_FRAME, AUV_FRAME, values)


def fill_level_transform(msg: FrameTransform, values: Sequence[float]) -> None:
    """Set a world -> auv_level ``foxglove.FrameTransform`` from (x, y, z, qx, qy, qz, qw)."""
    _fill_transform(msg, WORLD_FRAME, LEVEL_FRAME, values)


class _Stamped(Protocol):
    """A foxglove message with a ``google.protobuf.Timestamp timestamp`` field."""

    @property
    def timestamp(self) -> Timestamp: ...


def _stamp(msg: _Stamped, t_ns: int) -> None:
    msg.timestamp.seconds, msg.timestamp.nanos = divmod(t_ns, 1_000_000_000)


def world_to_ned(t_ns: int) -> bytes:
    """Serialize the static world(ENU) -> ned ``foxglove.FrameTransform`` at ``t_ns`` [ns]."""
    msg = FrameTransform(parent_frame_id=WORLD_FRAME, child_frame_id=NED_FRAME)
    _stamp(msg, t_ns)
    msg.translation.SetInParent()
    q = msg.rotation
    q.x, q.y, q.z, q.w = WORLD_TO_NED_QUATERNION
    return msg.SerializeToString()


def vehicle_transforms(t_ns: int, eta: Sequence[float]) -> tuple[bytes, bytes]:
    """Serialize the ned -> auv and world -> auv_level transforms for pose ``eta``.

    Parameters
    ----------
    t_ns : int
        Timestamp [ns].
    eta : sequence of 6 float
        x, y, z [m] (NED), phi, theta, psi [rad] (ZYX Euler angles).

    Returns
    -------
    (bytes, bytes)
        The two serialized ``foxglove.FrameTransform`` messages (:func:`transform_values`).
    """
    values = transform_values([float(v) for v in eta[:6]])
    pack_body, pack_level, encode_ts = _transform_packers()
    ts = encode_ts(t_ns)
    return pack_body(ts, values[:7]), pack_level(ts, values[7:])


@functools.cache
def transform_layouts() -> tuple[FixedLayout[FrameTransform], FixedLayout[FrameTransform]]:
    """Return the fixed wire layouts of the ned -> auv and world -> auv_level transforms."""
    return (
        FixedLayout(fill_frame_transform, FrameTransform, 7),
        FixedLayout(fill_level_transform, FrameTransform, 7),
    )


@functools.cache
def _transform_packers() -> tuple[
    Callable[[bytes, Sequence[float]], bytes],
    Callable[[bytes, Sequence[float]], bytes],
    TimestampEncoder,
]:
    """Fast encoders of the two vehicle transforms (fixed wire layouts, built once)."""
    body, level = transform_layouts()
    return body.packer(), level.packer(), TimestampEncoder()


def hull_scene_update(
    t_ns: int, length: float = 5.3, diameter: float = 0.42, scale: float = 1.0
) -> bytes:
    """Serialize a ``foxglove.SceneUpdate`` with a hull model in the ``auv`` frame.

    The body is an ellipsoid plus a cylinder mid-body along x (body frame, z down),
    with four cruciform tail fins and a small sail on top.

    Parameters
    ----------
    t_ns : int [ns]
        Message time.
    length, diameter : float [m]
        Hull length and diameter (NPS AUV II: 5.3 m, ~0.42 m).
    scale : float
        Display scale factor.
    """
    L, D = length * scale, diameter * scale
    hull_color = Color(r=0.95, g=0.75, b=0.1, a=1.0)
    fin_color = Color(r=0.15, g=0.15, b=0.15, a=1.0)
    upd = SceneUpdate()
    ent = upd.entities.add(frame_id=AUV_FRAME, id="hull", frame_locked=True)
    _stamp(ent, t_ns)
    ent.metadata.add(key="model", value=f"AUV hull {length:g} m x {diameter:g} m")
    sph = ent.spheres.add(color=hull_color)
    sph.pose.orientation.w = 1.0
    sph.size.x, sph.size.y, sph.size.z = L, D, D
    cyl = ent.cylinders.add(color=hull_color, bottom_scale=1.0, top_scale=1.0)
    # cylinder axis is its local z: rotate +90° about y so it lies along body x
    cyl.pose.orientation.y, cyl.pose.orientation.w = math.sqrt(0.5), math.sqrt(0.5)
    cyl.size.x, cyl.size.y, cyl.size.z = D, D, 0.6 * L
    x_fin = -0.42 * L
    for y, z, sy, sz in ((0.0, D, 0.02 * L, 0.6 * D), (0.0, -D, 0.02 * L, 0.6 * D)):
        fin = ent.cubes.add(color=fin_color)
        fin.pose.position.x, fin.pose.position.y, fin.pose.position.z = x_fin, y, 0.5 * z
        fin.pose.orientation.w = 1.0
        fin.size.x, fin.size.y, fin.size.z = 0.08 * L, sy, sz
    for y in (D, -D):
        fin = ent.cubes.add(color=fin_color)
        fin.pose.position.x, fin.pose.position.y = x_fin, 0.5 * y
        fin.pose.orientation.w = 1.0
        fin.size.x, fin.size.y, fin.size.z = 0.08 * L, 0.6 * D, 0.02 * L
    sail = ent.cubes.add(color=fin_color)
    sail.pose.position.x, sail.pose.position.z = 0.2 * L, -0.6 * D
    sail.pose.orientation.w = 1.0
    sail.size.x, sail.size.y, sail.size.z = 0.1 * L, 0.03 * L, 0.4 * D
    return upd.SerializeToString()


def planned_path(path_ned: np.ndarray, max_poses: int = 1000) -> PosesInFrame:
    """``foxglove.PosesInFrame`` of the planned NED path, heading along the tangent.

    Parameters
    ----------
    path_ned : (N, 3) ndarray [m]
        Planned path as a NED polyline.
    max_poses : int
        Upper bound of the pose count; longer paths are subsampled evenly (first and
        last points kept).

    Returns
    -------
    PosesInFrame
        Without timestamp (set it before serializing).
    """
    p = np.asarray(path_ned, dtype=np.float64).reshape(-1, 3)
    if len(p) > max_poses:
        idx = np.linspace(0, len(p) - 1, max_poses).round().astype(np.int64)  # sorted
        # drop repeated indices (np.unique would do, but imports numpy.ma: 7 ms of start-up)
        p = p[idx[np.concatenate(([True], idx[1:] != idx[:-1]))]]
    msg = PosesInFrame(frame_id=NED_FRAME)
    if len(p) == 0:
        return msg
    d = np.zeros_like(p)
    d[:, 0] = 1.0
    if len(p) > 1:
        d[:-1] = p[1:] - p[:-1]
        d[-1] = d[-2]
    psi = np.arctan2(d[:, 1], d[:, 0])
    for (x, y, z), yaw in zip(p.tolist(), psi.tolist(), strict=True):
        pose = msg.poses.add()
        pose.position.x, pose.position.y, pose.position.z = x, y, z
        pose.orientation.z, pose.orientation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    return msg


def log_message(t_ns: int, level: str, text: str, name: str = "auv_cosim") -> bytes:
    """Serialize one event as a ``foxglove.Log`` at ``t_ns`` [ns]."""
    msg = Log(level=cast(Any, LOG_LEVELS[level]), message=text, name=name)
    _stamp(msg, t_ns)
    return msg.SerializeToString()
