"""The live view as an observer of the run: what is published, when, and at what pace."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from cosim.channels import HULL_TOPIC, LOG_TOPIC, PATH_TOPIC, TF_TOPIC
from cosim.errors import LiveViewError
from cosim.live.access import OriginPolicy, connect_urls
from cosim.live.notices import Notices
from cosim.live.server import ChannelSpec, Limits, LiveServer
from cosim.observer import Event, RunInfo
from cosim.recording import scene
from cosim.recording.plan import display_topics, signal_topics
from cosim.recording.schemas import TimestampEncoder

__all__ = [
    "DEFAULT_HOST",
    "DEFAULT_MAX_CLIENTS",
    "DEFAULT_PORT",
    "LIVE_RATE_HZ",
    "LiveRecorder",
]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
#: Viewers connected at once (``--max-clients``): a few people watching one run. Each
#: costs the server about the same CPU (its frames are built and written one by one).
DEFAULT_MAX_CLIENTS = Limits.max_clients
#: Most messages per second of wall time on each live signal topic.
LIVE_RATE_HZ = 30.0
#: Wall time between republications of the latched topics [s].
_LATCH_PERIOD_S = 1.0


class LiveRecorder:
    """Publish a run over the Foxglove WebSocket protocol (implements the Recorder protocol).

    Parameters
    ----------
    host : str
        Interface to bind (default 127.0.0.1: this machine only; ``0``, ``0.0.0.0`` or
        ``::``: every interface).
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
    max_clients : int
        Viewers connected at once.
    allow_origins : iterable of str
        Browser origins allowed besides this machine's pages (``*``: any).
    limits : Limits or None
        Every bound of the server (``max_clients`` overrides its own).
    clock, sleep : callable
        Wall clock [s] and sleep (tests may replace them).
    notices : Notices or None
        Where the server's one-line notices go (default: stderr, rate-limited).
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
        max_clients: int | None = None,
        allow_origins: Iterable[str] = (),
        limits: Limits | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        notices: Notices | None = None,
    ) -> None:
        if realtime is not None and not (math.isfinite(realtime) and realtime > 0):
            raise LiveViewError(f"realtime factor must be a finite number > 0, got {realtime!r}")
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise LiveViewError(f"rate_hz must be a finite number > 0, got {rate_hz!r}")
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise LiveViewError(f"port must be an integer in 0..65535, got {port!r}")
        limits = limits or Limits()
        if max_clients is not None:
            limits = dataclasses.replace(limits, max_clients=max_clients)
        self.host = host
        self.requested_port = port
        self.realtime = realtime
        self.rate_hz = float(rate_hz)
        self.max_path_poses = int(max_path_poses)
        self.latch_period_s = float(latch_period_s)
        self.limits = limits
        self.origins = OriginPolicy(allow_origins)
        self._notices = notices
        self._clock = clock
        self._sleep = sleep
        self._server: LiveServer | None = None
        self._running = False

    @property
    def port(self) -> int:
        """The port the server listens on (after :meth:`start`)."""
        if not self._running or self._server is None:
            raise LiveViewError("the live view is not running")
        return self._server.port

    @property
    def server(self) -> LiveServer:
        """The WebSocket server (after :meth:`start`, also after :meth:`finish`).

        Its counters (clients, refusals, dropped messages) are in ``.stats``.
        """
        if self._server is None:
            raise LiveViewError("the live view was not started")
        return self._server

    def urls(self) -> list[tuple[str, str]]:
        """Return the addresses a viewer can open (after :meth:`start`), each with where from."""
        return connect_urls(self.host, self.port)

    # ------------------------------------------------------------------ Recorder
    def start(self, info: RunInfo) -> None:
        """Create the channels and start the WebSocket server."""
        if self._server is not None:
            raise LiveViewError("live view: start() called twice")
        self._info = info
        self._base_ns = info.time_ns(0)
        self._dt_ns = round(info.dt * 1e9)
        self._ts = TimestampEncoder()
        self._signals = signal_topics(info)
        specs = [
            ChannelSpec(i, s.topic, s.schema_name, s.schema, dict(s.metadata))
            for i, s in enumerate(self._signals, start=1)
        ]
        self._signal_ids = [spec.id for spec in specs]
        self._display: dict[str, int] = {}
        for d in display_topics():
            specs.append(ChannelSpec(len(specs) + 1, d.topic, d.schema_name, d.schema))
            self._display[d.topic] = specs[-1].id
        self._path_msg = scene.planned_path(info.path_ned, self.max_path_poses)
        server = LiveServer(
            f"auv-cosim: {info.name}", specs, host=self.host, port=self.requested_port,
            origins=self.origins, limits=self.limits, notices=self._notices,
        )
        server.start()
        self._server, self._running = server, True
        server.publish(self._base_ns, [])  # the server's clock starts at t0
        self._latch(self._base_ns)
        self._wall0: float | None = None
        self._k0 = 0
        self._last_pub = -math.inf
        self._last_latch = self._clock()

    def _latch(self, t_ns: int) -> None:
        """Stamp the static transform, the hull and the path at ``t_ns`` and send them."""
        assert self._server is not None
        msg = self._path_msg
        msg.timestamp.seconds, msg.timestamp.nanos = divmod(t_ns, 1_000_000_000)
        latched = (
            (TF_TOPIC, scene.world_to_ned(t_ns)),
            (HULL_TOPIC, scene.hull_scene_update(t_ns)),
            (PATH_TOPIC, msg.SerializeToString()),
        )
        for topic, data in latched:
            self._server.set_latched(self._display[topic], t_ns, [data])

    def sample(self, k: int, values: Sequence[np.ndarray]) -> None:
        """Pace the run (``realtime``) and publish sample ``k`` if its turn has come."""
        server = self._server
        if server is None or not self._running:
            raise LiveViewError("live view: sample() called outside start() ... finish()")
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
        t_ns = self._base_ns + k * self._dt_ns
        ts = self._ts(t_ns)
        messages = [
            (cid, sig.encode(ts, row))
            for sig, cid, row in zip(self._signals, self._signal_ids, values, strict=True)
        ]
        body, level = scene.vehicle_transforms(t_ns, values[0][:6].tolist())
        tf = self._display[TF_TOPIC]
        messages += [(tf, body), (tf, level)]
        server.publish(t_ns, messages)  # the time goes out before the messages it covers
        if now - self._last_latch >= self.latch_period_s:
            self._last_latch = now
            self._latch(t_ns)

    def event(self, event: Event) -> None:
        """Publish one ``foxglove.Log`` on ``/log`` (kept for viewers that subscribe later)."""
        if self._server is None or not self._running:
            raise LiveViewError("live view: event() called outside start() ... finish()")
        t_ns = self._base_ns + event.k * self._dt_ns
        data = scene.log_message(t_ns, event.level, event.message)
        self._server.log(self._display[LOG_TOPIC], t_ns, data)

    def finish(self, status: str, message: str = "") -> None:
        """Stop the server (clients see the connection close)."""
        if self._server is not None and self._running:
            self._running = False
            self._server.stop()
