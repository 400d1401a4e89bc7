"""A small client of the Foxglove WebSocket protocol for the tests.

Written from the protocol specification (github.com/foxglove/ws-protocol, docs/spec.md;
current servers name it ``foxglove.sdk.v1``, the same protocol as the older
``foxglove.websocket.v1``, which the client offers too):
JSON text frames ``serverInfo``, ``advertise``, ``unadvertise``, ``status``, ``subscribe``;
binary frames opcode 0x01 (message data: uint32 subscription id, uint64 log time,
payload) and 0x02 (time: uint64). It uses the ``websockets`` library's synchronous
client; the server under test is in ``cosim/live``.

Each message is kept with the last server time received before it (``server_time``):
what a viewer such as Lichtblick stamps it with as its receive time.
"""

from __future__ import annotations

import base64
import json
import struct
import time
from dataclasses import dataclass, field

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


@dataclass
class Received:
    topic: str
    log_time: int
    data: bytes
    wall: float
    server_time: int | None = None


@dataclass
class Session:
    server_info: dict = field(default_factory=dict)
    channels: dict[int, dict] = field(default_factory=dict)  # channel id -> advertised channel
    messages: list[Received] = field(default_factory=list)
    times: list[int] = field(default_factory=list)
    statuses: list[dict] = field(default_factory=list)
    subprotocol: str | None = None
    closed: bool = False

    def topic(self, name: str) -> list[Received]:
        return [m for m in self.messages if m.topic == name]

    def channel(self, topic: str) -> dict:
        return next(c for c in self.channels.values() if c["topic"] == topic)

    def schema_bytes(self, topic: str) -> bytes:
        ch = self.channel(topic)
        assert ch["schemaEncoding"] == "protobuf" and ch["encoding"] == "protobuf"
        return base64.b64decode(ch["schema"])


def connect_with_retry(url: str, timeout: float = 10.0, *,  # noqa: ANN201
                       subprotocols: list[str] | None = None, origin: str | None = None,
                       **kw):  # noqa: ANN003
    deadline = time.monotonic() + timeout
    while True:
        try:
            return connect(url, subprotocols=subprotocols or SUBPROTOCOLS, open_timeout=2,
                           max_size=None, origin=origin, **kw)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)


def watch(url: str, *, duration: float, timeout: float = 20.0,
          subprotocols: list[str] | None = None, topics: set[str] | None = None,
          subscribe_after_ns: int = 0) -> Session:
    """Connect, subscribe to every advertised channel (or ``topics``), collect for ``duration`` s.

    With ``subscribe_after_ns`` the subscription waits until the server time has advanced
    that much past the first time received (a viewer slow to subscribe). Ends early when
    the server closes the connection.
    """
    s = Session()
    sub_of: dict[int, int] = {}  # subscription id -> channel id
    server_time: int | None = None
    first_time: int | None = None
    pending: list[dict] = []  # subscriptions not yet sent
    with connect_with_retry(url, timeout, subprotocols=subprotocols) as ws:
        s.subprotocol = ws.subprotocol
        assert ws.subprotocol in SUBPROTOCOLS
        start = time.monotonic()
        end = start + duration
        while time.monotonic() < end:
            try:
                frame = ws.recv(timeout=max(0.01, end - time.monotonic()))
            except TimeoutError:
                break
            except ConnectionClosed:
                s.closed = True
                break
            now = time.monotonic()
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "serverInfo":
                    s.server_info = msg
                elif msg["op"] == "status":
                    s.statuses.append(msg)
                elif msg["op"] == "advertise":
                    subs = []
                    for ch in msg["channels"]:
                        s.channels[ch["id"]] = ch
                        if topics is not None and ch["topic"] not in topics:
                            continue
                        sid = len(sub_of) + 1
                        sub_of[sid] = ch["id"]
                        subs.append({"id": sid, "channelId": ch["id"]})
                    pending += subs
            else:
                op = frame[0]
                if op == 0x01:
                    sid, log_time = struct.unpack_from("<IQ", frame, 1)
                    topic = s.channels[sub_of[sid]]["topic"]
                    s.messages.append(
                        Received(topic, log_time, bytes(frame[13:]), now, server_time)
                    )
                elif op == 0x02:
                    server_time = struct.unpack_from("<Q", frame, 1)[0]
                    s.times.append(server_time)
                    first_time = server_time if first_time is None else first_time
            if pending and (not subscribe_after_ns or (
                    first_time is not None and server_time is not None
                    and server_time - first_time >= subscribe_after_ns)):
                ws.send(json.dumps({"op": "subscribe", "subscriptions": pending}))
                pending = []
    return s
