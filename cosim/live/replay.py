"""Serve a recording as the live view serves a run (``auv-cosim replay --live``)."""

from __future__ import annotations

import struct
import threading
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.reader import make_reader

from cosim.channels import PATH_TOPIC, REFERENCE_TOPIC
from cosim.errors import LiveViewError
from cosim.observer import Channel, Recorder, RunData, RunInfo

__all__ = ["recorded_path", "run_info_of", "serve_recording"]


def recorded_path(path: str | Path) -> np.ndarray | None:
    """Return the NED positions of the file's first ``/auv/planned_path`` message, if any.

    The file's own planned path (the whole path, as a viewer that opens the file shows
    it), read with the ``mcap`` library through the file's index (one chunk). None when
    the file has no such message or it cannot be read (then the caller falls back).
    """
    try:
        with Path(path).open("rb") as f:
            for _schema, _channel, message in make_reader(f).iter_messages(topics=[PATH_TOPIC]):
                poses = PosesInFrame.FromString(message.data).poses
                return np.array(
                    [(p.position.x, p.position.y, p.position.z) for p in poses], dtype=np.float64
                ).reshape(-1, 3)
    except (OSError, McapError, DecodeError, ValueError, EOFError, struct.error):
        return None  # read_run has accepted the file; without its path, the reference
    return None


def run_info_of(data: RunData, run: dict[str, str], path_ned: np.ndarray | None = None) -> RunInfo:
    """Rebuild the :class:`RunInfo` of a recording from its arrays and its run record.

    ``run`` is the ``auv_cosim.run`` metadata record (name, t0, dt, epoch_ns). The planned
    path for display is ``path_ned`` (the file's own, :func:`recorded_path`) or, for a file
    without one, the recorded reference position (x_d, y_d, z_d), which covers only the
    part of the path the run got to.
    """
    if len(data.t) == 0:
        raise LiveViewError("the recording holds no samples")
    if path_ned is None:
        path_ned = np.zeros((0, 3))
        names = data.fields.get(REFERENCE_TOPIC, ())
        if all(n in names for n in ("x_d", "y_d", "z_d")):
            ref = data.signals[REFERENCE_TOPIC]
            cols = [names.index(n) for n in ("x_d", "y_d", "z_d")]
            path_ned = ref[:: max(1, len(ref) // 2000)][:, cols]
    return RunInfo(
        name=run.get("name", "recording"),
        t0=float(run["t0"]),
        dt=float(run["dt"]),
        n_steps=int(run.get("n_steps", len(data.t) - 1)),
        epoch_ns=int(run["epoch_ns"]),
        channels=tuple(Channel(topic, data.fields[topic]) for topic in data.signals),
        path_ned=path_ned,
    )


def serve_recording(
    path: str | Path,
    live: Recorder,
    *,
    stop: threading.Event | None = None,
    data: RunData | None = None,
) -> str:
    """Serve a recording through ``live`` (a :class:`LiveRecorder`) sample by sample.

    Returns "completed", or "interrupted" when ``stop`` was set.

    Sample ``i`` is handed over with its recorded index ``k`` (t = t0 + k·dt), so the
    pacing and the timestamps are those of the run; events go out at their samples.
    """
    from cosim.recording import read_run
    from cosim.recording.reader import read_run_record

    data = data if data is not None else read_run(path)
    info = run_info_of(data, read_run_record(path), recorded_path(path))
    k_all = np.rint((data.t - info.t0) / info.dt).astype(np.int64)
    events = sorted(data.events, key=lambda e: e.k)
    rows = [data.signals[ch.topic] for ch in info.channels]
    live.start(info)
    status = "completed"
    try:
        j = 0
        for i, k in enumerate(k_all.tolist()):
            if stop is not None and stop.is_set():
                status = "interrupted"
                break
            live.sample(k, [r[i] for r in rows])
            while j < len(events) and events[j].k <= k:
                live.event(events[j])
                j += 1
    finally:
        live.finish(status)
    return status
