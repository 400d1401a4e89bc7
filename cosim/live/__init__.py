"""Live view: serve a run over the Foxglove WebSocket protocol while it simulates.

:class:`LiveRecorder` is an observer of the run (:class:`cosim.observer.Recorder`) that
publishes through :class:`~cosim.live.server.LiveServer`; Foxglove or Lichtblick connect
with "Open connection" → Foxglove WebSocket → ``ws://localhost:8765``. It publishes the
same topics, schemas and timestamps as the MCAP recording (the topic plan of
:mod:`cosim.recording.plan`; message bytes identical to the file's):

- the signal topics and the vehicle's ``/tf`` transforms at most ``rate_hz`` times per
  second of wall time (30 Hz by default, what a viewer draws; every sample's state is in
  the recording, if one is written), each tick after the server time it is stamped with
  (``time`` capability: a viewer's clock shows simulated time, and a viewer that stamps
  messages with the last time received stamps them right);
- ``/log``: every event, and to each new subscriber the events so far (the last 1000);
- latched: the static world -> ned transform, the hull and the planned path, sent to a
  client as soon as it subscribes to them, and again once a second of wall time.

Pacing: ``realtime=None`` runs as fast as the simulation goes; ``realtime=F`` sleeps so
that simulated time advances F times as fast as wall time. The server binds to 127.0.0.1
unless told otherwise, takes at most 8 viewers, refuses browser pages of other origins
(:mod:`cosim.live.access`), keeps every client within its bounds
(:class:`~cosim.live.server.Limits`) and stops when the run finishes.

:func:`serve_recording` serves a recording the same way (``auv-cosim replay --live``).

Modules: ``recorder.py`` (what is published, when), ``server.py`` (the protocol, the
clients and their bounds), ``access.py`` (origins, subprotocols, addresses), ``notices.py``
(rate-limited lines on stderr), ``replay.py`` (serving a recording).
"""

from cosim.live.recorder import (
    DEFAULT_HOST,
    DEFAULT_MAX_CLIENTS,
    DEFAULT_PORT,
    LIVE_RATE_HZ,
    LiveRecorder,
)
from cosim.live.replay import recorded_path, run_info_of, serve_recording
from cosim.live.server import Limits

__all__ = [
    "DEFAULT_HOST",
    "DEFAULT_MAX_CLIENTS",
    "DEFAULT_PORT",
    "LIVE_RATE_HZ",
    "Limits",
    "LiveRecorder",
    "recorded_path",
    "run_info_of",
    "serve_recording",
]
