"""Live view: serve a run over the Foxglove WebSocket protocol while it simulates.

:class:`LiveRecorder` is an observer of the run (:class:`cosim.observer.Recorder`)
that publishes to channels of the official ``foxglove-sdk`` WebSocket server
(``foxglove.start_server``); Foxglove or Lichtblick connect with "Open connection" →
Foxglove WebSocket → ``ws://localhost:8765``. It publishes the same topics, schemas
and timestamps as the MCAP recording (the topic plan of
:mod:`cosim.recording.plan`; message bytes identical to the file's):

- the signal topics and the vehicle's ``/tf`` transforms at most ``rate_hz`` times per
  second of wall time (30 Hz by default, what a viewer draws; every sample's state is
  in the recording, if one is written);
- ``/log``: every event;
- latched: the static world -> ned transform, the hull and the planned path, sent to
  a client as soon as it subscribes to them, and again once a second of wall time;
- the server time (``Time`` capability) follows the simulation time, so a viewer's
  clock shows simulated time.

Pacing: ``realtime=None`` runs as fast as the simulation goes; ``realtime=F`` sleeps
so that simulated time advances F times as fast as wall time (1: real time, 10: ten
times faster). The server binds to 127.0.0.1 unless told otherwise (other machines
cannot connect); it stops when the run finishes.

:func:`serve_recording` serves a recording the same way (``auv-cosim replay --live``).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove.websocket import Capability, ChannelView, Client, ServerListener

from cosim.channels import HULL_TOPIC, LOG_TOPIC, PATH_TOPIC, REFERENCE_TOPIC, TF_TOPIC
from cosim.errors import LiveViewError
from cosim.observer import Channel, Event, Recorder, RunData, RunInfo
from cosim.recording import scene
from cosim.recording.plan import display_topics, signal_topics
from cosim.recording.schemas import TimestampEncoder

__all__ = [
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "LIVE_RATE_HZ",
    "LiveRecorder",
    "run_info_of",
    "serve_recording",
]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
#: Most messages per second of wall time on each live signal topic.
LIVE_RATE_HZ = 30.0
#: Wall time between republications of the latched topics [s].
_LATCH_PERIOD_S = 1.0


class LiveRecorder:
    """Publish a run to a Foxglove WebSocket server (implements the Recorder protocol).

    Parameters
    ----------
    host : str
        Interface to bind (default 127.0.0.1: this machine only).
    port : int
        TCP port (default 8765; 0 picks a free one, see :attr:`port`).
    realtime : float or None
        Pace: simulated seconds per wall second; None: as fast as possible.
    rate_hz : float
        Most publications of the signal topics and ``/tf`` per wall second.
    max_path_poses : int
        Upper bound of the planned path's pose count.
    latch_period_s : float
        Wall time between republications of the latched topics [s].
    clock, sleep : callable
        Wall clock [s] and sleep (tests may replace them).
    """

    def __init__(
        self,
        *,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        realtime: float | None = None,
        rate_hz: float = LIVE_RATE_HZ,
        max_path_poses: int = 1000,
        latch_period_s: float = _LATCH_PERIOD_S,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if realtime is not None and not (math.isfinite(realtime) and realtime > 0):
            raise LiveViewError(f"realtime factor must be a finite number > 0, got {realtime!r}")
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise LiveViewError(f"rate_hz must be a finite number > 0, got {rate_hz!r}")
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise LiveViewError(f"port must be an integer in 0..65535, got {port!r}")
        self.host = host
        self.requested_port = port
        self.realtime = realtime
        self.rate_hz = float(rate_hz)
        self.max_path_poses = int(max_path_poses)
        self.latch_period_s = float(latch_period_s)
        self._clock = clock
        self._sleep = sleep
        self._server: Any = None
        self._lock = threading.Lock()

    @property
    def port(self) -> int:
        """The port the server listens on (after :meth:`start`)."""
        if self._server is None:
            raise LiveViewError("the live view is not running")
        return int(self._server.port)

    # ------------------------------------------------------------------ Recorder
    def start(self, info: RunInfo) -> None:
        """Create the channels and start the WebSocket server."""
        if self._server is not None:
            raise LiveViewError("live view: start() called twice")
        self._info = info
        self._base_ns = info.time_ns(0)
        self._dt_ns = round(info.dt * 1e9)
        self._ts = TimestampEncoder()
        ctx = foxglove.Context()
        self._context = ctx

        def channel(topic: str, name: str, data: bytes, meta: dict[str, str] | None) -> Any:
            schema = foxglove.Schema(name=name, encoding="protobuf", data=data)
            return foxglove.Channel(
                topic, schema=schema, message_encoding="protobuf", context=ctx, metadata=meta
            )

        self._signals = signal_topics(info)
        self._signal_channels = [
            channel(s.topic, s.schema_name, s.schema, s.metadata) for s in self._signals
        ]
        self._display = {
            d.topic: channel(d.topic, d.schema_name, d.schema, None) for d in display_topics()
        }
        self._path_msg = scene.planned_path(info.path_ned, self.max_path_poses)
        self._latched: dict[str, list[bytes]] = {}
        self._last_t_ns = self._base_ns
        self._make_latched(self._base_ns)
        listener = _Listener(self)
        try:
            self._server = foxglove.start_server(
                name=f"auv-cosim: {info.name}",
                host=self.host,
                port=self.requested_port,
                capabilities=[Capability.Time],
                server_listener=listener,
                context=ctx,
            )
        except RuntimeError as exc:
            reason = str(exc).removeprefix("FoxgloveError: ")
            raise LiveViewError(
                f"cannot serve the live view on {self.host}:{self.requested_port}: {reason}"
            ) from exc
        self._listener = listener
        self._wall0: float | None = None
        self._k0 = 0
        self._last_pub = -math.inf
        self._last_latch = self._clock()

    def _make_latched(self, t_ns: int) -> None:
        msg = self._path_msg
        msg.timestamp.seconds, msg.timestamp.nanos = divmod(t_ns, 1_000_000_000)
        latched = {
            TF_TOPIC: [scene.world_to_ned(t_ns)],
            HULL_TOPIC: [scene.hull_scene_update(t_ns)],
            PATH_TOPIC: [msg.SerializeToString()],
        }
        with self._lock:
            self._latched = latched

    def resend_latched(self, topic: str) -> None:
        """Publish the latched message(s) of ``topic`` again (a client subscribed)."""
        with self._lock:
            messages = list(self._latched.get(topic, ()))
            t_ns = self._last_t_ns
        for data in messages:
            self._display[topic].log(data, log_time=t_ns)

    def _publish_latched(self, t_ns: int) -> None:
        self._make_latched(t_ns)
        for topic in (TF_TOPIC, HULL_TOPIC, PATH_TOPIC):
            self.resend_latched(topic)

    def sample(self, k: int, values: Sequence[np.ndarray]) -> None:
        """Pace the run (``realtime``) and publish sample ``k`` if its turn has come."""
        if self._server is None:
            raise LiveViewError("live view: sample() called outside start() ... finish()")
        t_ns = self._base_ns + k * self._dt_ns
        now = self._clock()
        if self._wall0 is None:
            self._wall0, self._k0 = now, k
        elif self.realtime is not None:
            ahead = self._wall0 + (k - self._k0) * self._info.dt / self.realtime - now
            if ahead > 0:
                self._sleep(ahead)
                now = self._clock()
        if now - self._last_pub < 1.0 / self.rate_hz:
            return
        self._last_pub = now
        with self._lock:
            self._last_t_ns = t_ns
        ts = self._ts(t_ns)
        for sig, ch, row in zip(self._signals, self._signal_channels, values, strict=True):
            ch.log(sig.encode(ts, row), log_time=t_ns)
        body, level = scene.vehicle_transforms(t_ns, values[0][:6].tolist())
        tf = self._display[TF_TOPIC]
        tf.log(body, log_time=t_ns)
        tf.log(level, log_time=t_ns)
        self._server.broadcast_time(t_ns)
        if now - self._last_latch >= self.latch_period_s:
            self._last_latch = now
            self._publish_latched(t_ns)

    def event(self, event: Event) -> None:
        """Publish one ``foxglove.Log`` on ``/log``."""
        if self._server is None:
            raise LiveViewError("live view: event() called before start()")
        t_ns = self._base_ns + event.k * self._dt_ns
        data = scene.log_message(t_ns, event.level, event.message)
        self._display[LOG_TOPIC].log(data, log_time=t_ns)

    def finish(self, status: str, message: str = "") -> None:
        """Stop the server (clients see the connection close)."""
        server, self._server = self._server, None
        if server is not None:
            server.stop()


class _Listener(ServerListener):
    """Server callbacks: re-send the latched topics to a client that subscribes."""

    def __init__(self, live: LiveRecorder) -> None:
        self._live = live

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        if channel.topic in (TF_TOPIC, HULL_TOPIC, PATH_TOPIC):
            self._live.resend_latched(channel.topic)


def run_info_of(data: RunData, run: dict[str, str]) -> RunInfo:
    """Rebuild the :class:`RunInfo` of a recording from its arrays and its run record.

    ``run`` is the ``auv_cosim.run`` metadata record (name, t0, dt, epoch_ns). The
    planned path for display is the recorded reference position (x_d, y_d, z_d).
    """
    if len(data.t) == 0:
        raise LiveViewError("the recording holds no samples")
    path = np.zeros((0, 3))
    names = data.fields.get(REFERENCE_TOPIC, ())
    if all(n in names for n in ("x_d", "y_d", "z_d")):
        ref = data.signals[REFERENCE_TOPIC]
        cols = [names.index(n) for n in ("x_d", "y_d", "z_d")]
        path = ref[:: max(1, len(ref) // 2000)][:, cols]
    return RunInfo(
        name=run.get("name", "recording"),
        t0=float(run["t0"]),
        dt=float(run["dt"]),
        n_steps=int(run.get("n_steps", len(data.t) - 1)),
        epoch_ns=int(run["epoch_ns"]),
        channels=tuple(Channel(topic, data.fields[topic]) for topic in data.signals),
        path_ned=path,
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
    info = run_info_of(data, read_run_record(path))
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
