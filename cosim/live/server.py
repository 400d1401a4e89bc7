"""A bounded Foxglove WebSocket protocol server (``websockets`` asyncio, in a thread of its own).

The protocol (github.com/foxglove/ws-protocol, ``docs/spec.md``): JSON text frames
``serverInfo``, ``advertise``, ``status`` from the server and ``subscribe`` /
``unsubscribe`` from the client; binary frames ``0x01`` message data (uint32 subscription
id, uint64 log time, payload) and ``0x02`` time (uint64). Only the ``time`` capability is
offered: viewers watch, they do not publish, call services or set parameters.

Why not the official ``foxglove-sdk`` server (0.30.3, which the live view used before):
measured with ``benchmarks/bench_live.py`` on a full triangle run, 60 slow clients and 2
subscribe/unsubscribe churners took it from 6.6 s and 380 MB to 53.8 s and 1384 MB, and 2
clients sending invalid frames, with stderr a pipe nobody read, stalled the run for good
after 64.5 KB of log lines (``cosim/live/README.md`` has the figures of both servers). What
it lacks, and what this module does instead:

- its Python ``Client`` has no sink id, so ``Channel.log`` cannot address one client: the
  scene a new subscriber needs (25-50 KB of path and hull) went to every subscriber on
  every subscribe, and a new subscriber cannot be sent the run's earlier ``/log`` events
  without repeating them to everyone. Here each client has its own queue, and catching a
  subscriber up (:meth:`LiveServer.set_latched`, :meth:`LiveServer.log`) is sent to it only,
  at most once per ``Limits.catch_up_s`` per channel;
- its per-client backlog counts messages (1024), not bytes, so a queue of scene messages
  holds ~50 MB per client; here it is ``Limits.queue_bytes`` (oldest data dropped first), and
  a client that takes nothing for ``Limits.stall_s`` is disconnected;
- it has no hook before the handshake: no ``Origin`` check, no client limit, and a refused
  subprotocol is logged as "handshake failed" without the reason; here
  :mod:`cosim.live.access` decides, and the reason is one line (:mod:`cosim.live.notices`);
- it logs every invalid frame through Python logging from its own threads (holding the GIL
  while stderr blocks); here a client's first invalid message is printed, the rest counted,
  and a client's messages are read at most ``Limits.messages_per_s`` (a flood waits in TCP).

The simulation thread only hands each tick to the server's event loop
(``call_soon_threadsafe``); the loop builds every client's frames and writes them. If the
loop falls more than :data:`_MAX_PENDING` ticks behind, ticks are dropped (events never).
"""

from __future__ import annotations

import asyncio
import base64
import concurrent.futures
import contextlib
import json
import logging
import os
import socket
import struct
import sys
import threading
import time
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from http import HTTPStatus
from typing import Any

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response
from websockets.typing import Subprotocol

from cosim.errors import LiveViewError
from cosim.live.access import SUBPROTOCOLS, OriginPolicy, bind_address, choose_subprotocol
from cosim.live.client import Client, InvalidMessage, parse
from cosim.live.notices import Notices

__all__ = ["ChannelSpec", "Limits", "LiveServer"]

_DATA = struct.Struct("<BIQ")  # opcode 0x01, subscription id, log time [ns]
_TIME = struct.Struct("<BQ")  # opcode 0x02, time [ns]
#: Ticks handed to the loop and not yet sent out, beyond which ticks are dropped.
_MAX_PENDING = 64
#: Control messages (server info, advertise, status) a client may leave unread.
_MAX_CONTROL = 64
#: Least wall time between two status replies to one client [s].
_STATUS_INTERVAL_S = 0.2
#: Kernel send buffer of a client's socket [B] (Linux doubles it). Set, it no longer grows
#: with TCP autotuning (up to ``net.ipv4.tcp_wmem``, 4 MB by default) for a client that
#: does not read; 256 KiB still carries 250 MB/s at 1 ms and 2.5 MB/s at 100 ms round trip,
#: against the ~0.1 MB/s a viewer is sent.
_SEND_BUFFER = 1 << 18
#: Clients remembered after they leave (``departed``).
_DEPARTED = 64


@dataclass(frozen=True)
class ChannelSpec:
    """One advertised channel (protobuf messages; ``schema`` is a FileDescriptorSet)."""

    id: int
    topic: str
    schema_name: str
    schema: bytes
    metadata: dict[str, str] = field(default_factory=dict)

    def advertised(self) -> dict[str, Any]:
        """Return the channel as the ``advertise`` message lists it."""
        ch: dict[str, Any] = {
            "id": self.id,
            "topic": self.topic,
            "encoding": "protobuf",
            "schemaName": self.schema_name,
            "schema": base64.b64encode(self.schema).decode("ascii"),
            "schemaEncoding": "protobuf",
        }
        if self.metadata:
            ch["metadata"] = dict(self.metadata)
        return ch


@dataclass(frozen=True)
class Limits:
    """The server's bounds (every one is per client unless it says otherwise).

    Attributes
    ----------
    max_clients : int
        Clients connected at once (all of them); one more is refused (HTTP 503). Each
        costs ~3 ms of CPU per wall second and at most ~1.8 MB (its queue, a 32 KiB write
        buffer, a 256 KiB kernel send buffer that Linux doubles, 4 incoming messages).
    queue_bytes : int
        Data waiting to be sent [B]; past it the oldest messages are dropped. About 12 s
        of a run's live topics (~80 KB/s with the scene), so a viewer that falls that far
        behind sees gaps rather than ever older data.
    stall_s : float
        A client that takes no byte for this long while data waits is disconnected [s].
    catch_up_s : float
        Least wall time between two catch-ups (latched messages, history) of one channel [s].
    history : int
        Messages kept per history channel (``/log``) for new subscribers.
    messages_per_s : float
        Client messages read per second; faster senders wait (TCP backpressure).
    max_message_bytes : int
        Largest client message [B] (a subscribe to every channel is ~0.3 KB).
    """

    max_clients: int = 8
    queue_bytes: int = 1 << 20
    stall_s: float = 10.0
    catch_up_s: float = 1.0
    history: int = 1000
    messages_per_s: float = 200.0
    max_message_bytes: int = 1 << 16

    def __post_init__(self) -> None:
        if not (isinstance(self.max_clients, int) and self.max_clients >= 1):
            raise LiveViewError(f"max_clients must be an integer >= 1, got {self.max_clients!r}")


class LiveServer:
    """Serve channels over the Foxglove WebSocket protocol, within :class:`Limits`.

    Every method but :meth:`start` may be called from any thread and returns at once.

    Parameters
    ----------
    name : str
        The server name viewers show.
    channels : sequence of ChannelSpec
        Channels to advertise (ids unique).
    host, port : str, int
        Interface and TCP port (0: any free port, see :attr:`port`).
    origins : OriginPolicy
        Which browser origins may connect.
    limits : Limits
        The bounds.
    notices : Notices
        Where one-line notices for the user go (stderr, rate-limited).
    """

    def __init__(
        self,
        name: str,
        channels: Sequence[ChannelSpec],
        *,
        host: str,
        port: int,
        origins: OriginPolicy | None = None,
        limits: Limits | None = None,
        notices: Notices | None = None,
    ) -> None:
        self.name = name
        self.channels = {c.id: c for c in channels}
        if len(self.channels) != len(channels):
            raise LiveViewError("live view: channel ids must be unique")
        self.host, self.requested_port = host, port
        self.origins = origins or OriginPolicy()
        self.limits = limits or Limits()
        self.notices = notices or Notices("live view: ")
        self._advertise = json.dumps(
            {"op": "advertise", "channels": [c.advertised() for c in channels]}
        )
        self._server_info = json.dumps({
            "op": "serverInfo",
            "name": name,
            "capabilities": ["time"],
            "supportedEncodings": [],
            "metadata": {},
            "sessionId": str(time.time_ns()),
        })
        self._clients: list[Client] = []
        self._latched: dict[int, tuple[int, list[bytes]]] = {}
        self._history: dict[int, deque[tuple[int, bytes]]] = {}
        self._time_ns: int | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._server: Server | None = None
        self._port = 0
        self._handed = 0  # ticks handed to the loop (written by the publishing thread only)
        self._sent = 0  # ticks the loop has sent out (written by the loop only)
        self._stopped = False
        #: The last clients that left: (name, messages dropped for it, invalid messages).
        self.departed: deque[tuple[str, int, int]] = deque(maxlen=_DEPARTED)
        #: Counters for the user (and the tests): refused handshakes by reason, messages
        #: dropped for slow clients, clients disconnected, invalid client messages.
        #: ``ticks`` counts the ticks sent out, ``queue_high_water`` the most bytes that
        #: waited in one client's queue.
        self.stats: dict[str, int] = {
            "connected": 0, "refused_origin": 0, "refused_subprotocol": 0, "refused_full": 0,
            "dropped_messages": 0, "dropped_ticks": 0, "stalled": 0, "invalid_messages": 0,
            "ticks": 0, "queue_high_water": 0,
        }

    # ------------------------------------------------------------------ thread API
    @property
    def port(self) -> int:
        """The port the server listens on (after :meth:`start`)."""
        return self._port

    def start(self) -> int:
        """Bind and start serving in a thread of its own; return the port.

        Raises :class:`LiveViewError` when the address cannot be bound (port in use, ...).
        """
        if self._thread is not None:
            raise LiveViewError("live view: start() called twice")
        loop = asyncio.new_event_loop()
        loop.set_exception_handler(self._loop_exception)
        bound: concurrent.futures.Future[int] = concurrent.futures.Future()

        def run() -> None:
            asyncio.set_event_loop(loop)
            loop.create_task(self._boot(bound))
            loop.run_forever()
            tasks = asyncio.all_tasks(loop)
            for task in tasks:
                task.cancel()
            loop.run_until_complete(asyncio.gather(*tasks, return_exceptions=True))
            loop.run_until_complete(loop.shutdown_asyncgens())
            loop.close()

        self._loop = loop
        self._thread = threading.Thread(target=run, name="live-server", daemon=True)
        self._thread.start()
        try:
            self._port = bound.result(timeout=30)
        except OSError as exc:
            self._thread.join(5)
            self._thread = self._loop = None
            reason = os.strerror(exc.errno).lower() if exc.errno else (str(exc) or "timed out")
            raise LiveViewError(
                f"cannot serve the live view on {self.host}:{self.requested_port}: {reason}"
            ) from exc
        return self._port

    def publish(self, t_ns: int, messages: Sequence[tuple[int, bytes]]) -> None:
        """Send the time ``t_ns`` [ns] and then ``messages`` (channel id, payload) at it."""
        loop = self._loop
        if loop is None or self._stopped:
            return
        if self._handed - self._sent >= _MAX_PENDING:
            self.stats["dropped_ticks"] += 1
            return
        self._handed += 1
        loop.call_soon_threadsafe(self._fan_out, t_ns, list(messages))

    def log(self, channel_id: int, t_ns: int, payload: bytes) -> None:
        """Send one message to the channel's subscribers and keep it for later ones."""
        if self._loop is not None and not self._stopped:
            self._loop.call_soon_threadsafe(self._add_history, channel_id, t_ns, payload)

    def set_latched(self, channel_id: int, t_ns: int, payloads: Iterable[bytes]) -> None:
        """Make ``payloads`` the channel's latched messages and send them to its subscribers.

        A new subscriber gets them at once; one that had them less than
        ``Limits.catch_up_s`` ago gets them when that time is up.
        """
        if self._loop is not None and not self._stopped:
            self._loop.call_soon_threadsafe(self._relatch, channel_id, t_ns, list(payloads))

    def stop(self, flush_s: float = 0.5) -> None:
        """Send what is queued (for at most ``flush_s``), close every client, stop."""
        loop, thread = self._loop, self._thread
        if loop is None or thread is None or self._stopped:
            return
        self._stopped = True
        try:
            asyncio.run_coroutine_threadsafe(self._shutdown(flush_s), loop).result(timeout=10)
        except (concurrent.futures.TimeoutError, RuntimeError):
            pass
        loop.call_soon_threadsafe(loop.stop)
        thread.join(5)
        self.notices.close()

    # ------------------------------------------------------------------ event loop
    async def _boot(self, bound: concurrent.futures.Future[int]) -> None:
        host = bind_address(self.host)
        where: dict[str, Any] = {"host": host, "port": self.requested_port}
        try:
            if host is None:  # every interface: one socket for IPv6 and IPv4 where possible
                family = socket.AF_INET6 if socket.has_dualstack_ipv6() else socket.AF_INET
                where = {"sock": socket.create_server(
                    ("::" if family == socket.AF_INET6 else "0.0.0.0", self.requested_port),
                    family=family, dualstack_ipv6=family == socket.AF_INET6,
                )}
            self._server = await serve(
                self._serve_client,
                **where,
                process_request=self._admit,
                subprotocols=[Subprotocol(p) for p in SUBPROTOCOLS],
                compression=None,
                open_timeout=5,
                close_timeout=1,
                max_size=self.limits.max_message_bytes,
                max_queue=4,
                logger=_NoticeLogger(self.notices),
            )
        except OSError as exc:
            bound.set_exception(exc)
            asyncio.get_running_loop().stop()
            return
        bound.set_result(int(next(iter(self._server.sockets)).getsockname()[1]))
        asyncio.get_running_loop().create_task(self._watch_stalls())

    def _loop_exception(self, loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        exc = context.get("exception")
        what = f"{type(exc).__name__}: {exc}" if exc is not None else context.get("message")
        self.notices.say(f"internal error in the server: {what}", key=("internal", str(what)))

    def _admit(self, ws: ServerConnection, request: Request) -> Response | None:
        """Refuse a handshake from a foreign origin, without our subprotocol, or when full."""
        who = _peer(ws)
        origins = request.headers.get_all("Origin")
        origin = origins[0][:200] if origins else None
        if len(origins) > 1 or not self.origins.allows(origin):
            self.stats["refused_origin"] += 1
            self.notices.say(
                f"refused {who}: a page of {origin} (only this machine's pages may connect; "
                f"to allow it: --allow-origin {origin})",
                key=("origin", origin), kind="refused origins",
            )
            return ws.respond(HTTPStatus.FORBIDDEN, f"origin {origin} is not allowed\n")
        offered = _offered(request.headers)
        if choose_subprotocol(offered) is None:
            self.stats["refused_subprotocol"] += 1
            said = ", ".join(offered) if offered else "no subprotocol"
            self.notices.say(
                f"refused {who}: it offers {said}; this server speaks "
                f"{' or '.join(SUBPROTOCOLS)} (the Foxglove WebSocket protocol)",
                key=("subprotocol", tuple(offered)), kind="refused handshakes",
            )
            return ws.respond(
                HTTPStatus.BAD_REQUEST,
                f"offered {said}; this server speaks {', '.join(SUBPROTOCOLS)}\n",
            )
        if len(self._clients) >= self.limits.max_clients:
            return self._refuse_full(ws, who)
        return None

    def _refuse_full(self, ws: ServerConnection, who: str) -> Response:
        self.stats["refused_full"] += 1
        n = self.limits.max_clients
        self.notices.say(
            f"refused {who}: {n} viewers are connected, the most allowed (--max-clients)",
            key=("full",), kind="refused viewers",
        )
        return ws.respond(HTTPStatus.SERVICE_UNAVAILABLE, f"{n} viewers are connected\n")

    async def _serve_client(self, ws: ServerConnection) -> None:
        loop = asyncio.get_running_loop()
        lim = self.limits
        if len(self._clients) >= lim.max_clients:  # two handshakes raced past _admit
            self._refuse_full(ws, _peer(ws))
            await ws.close(1013, "too many viewers")
            return
        c = Client(ws, _peer(ws), loop.time(), lim.messages_per_s)
        sock = ws.transport.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, _SEND_BUFFER)
        self._clients.append(c)
        self.stats["connected"] += 1
        c.control.extend((self._server_info, self._advertise))
        if self._time_ns is not None:
            self._push(c, _TIME.pack(2, self._time_ns))
        writer = loop.create_task(self._write(c))
        c.wake.set()
        try:
            async for message in ws:
                await c.throttle(loop)
                self._receive(c, message, loop)
        except ConnectionClosed:
            pass
        finally:
            self._clients.remove(c)
            self.departed.append((c.name, c.dropped, c.invalid))
            for handle in c.timers.values():
                handle.cancel()
            writer.cancel()

    async def _write(self, c: Client) -> None:
        loop = asyncio.get_running_loop()
        ws = c.ws
        try:
            while True:
                if c.control:
                    frame: str | bytes = c.control.popleft()
                elif c.data:
                    frame = c.data.popleft()
                    c.data_bytes -= len(frame)
                else:
                    c.wake.clear()
                    await c.wake.wait()
                    continue
                c.sending_since = loop.time()
                await ws.send(frame)
                c.sending_since = None
        except ConnectionClosed:
            pass

    async def _watch_stalls(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            await asyncio.sleep(min(1.0, self.limits.stall_s / 4))
            now = loop.time()
            for c in list(self._clients):
                if c.sending_since is not None and now - c.sending_since > self.limits.stall_s:
                    self.stats["stalled"] += 1
                    self.notices.say(
                        f"disconnected {c.name}: it took no data for {self.limits.stall_s:g} s",
                        key=("stalled", c.name), kind="disconnected viewers",
                    )
                    c.sending_since = None
                    c.ws.transport.abort()

    def _push(self, c: Client, frame: bytes) -> None:
        dropped = c.push(frame, self.limits.queue_bytes)
        if dropped:
            self.stats["dropped_messages"] += dropped
            if c.dropped == dropped:  # the first time
                self.notices.say(
                    f"{c.name} reads slower than the run publishes: its oldest messages are "
                    "dropped", key=("slow", c.name), kind="slow-viewer notices",
                )
        if c.data_bytes > self.stats["queue_high_water"]:
            self.stats["queue_high_water"] = c.data_bytes

    def _fan_out(self, t_ns: int, messages: list[tuple[int, bytes]]) -> None:
        self._sent += 1
        self.stats["ticks"] += 1
        self._time_ns = t_ns
        tick = _TIME.pack(2, t_ns)
        for c in self._clients:
            self._push(c, tick)  # the time first: a viewer stamps what follows with it
            sub_of = c.sub_of
            for cid, payload in messages:
                sid = sub_of.get(cid)
                if sid is not None:
                    self._push(c, _DATA.pack(1, sid, t_ns) + payload)
            c.wake.set()

    def _add_history(self, cid: int, t_ns: int, payload: bytes) -> None:
        kept = self._history.get(cid)
        if kept is None:
            kept = self._history[cid] = deque(maxlen=self.limits.history)
        kept.append((t_ns, payload))
        ahead = self._time_ns is None or t_ns > self._time_ns
        if ahead:  # an event between two published ticks: the clock goes to it first
            self._time_ns = t_ns
        tick = _TIME.pack(2, t_ns)
        for c in self._clients:
            if ahead:
                self._push(c, tick)
            sid = c.sub_of.get(cid)
            if sid is not None:
                self._push(c, _DATA.pack(1, sid, t_ns) + payload)
            c.wake.set()

    def _relatch(self, cid: int, t_ns: int, payloads: list[bytes]) -> None:
        self._latched[cid] = (t_ns, payloads)
        for c in self._clients:
            if cid in c.sub_of:
                self._catch_up(c, cid)

    def _catch_up(self, c: Client, cid: int) -> None:
        """Send ``c`` the channel's latched messages and history, or schedule it."""
        loop = asyncio.get_running_loop()
        now = loop.time()
        due = c.caught_up.get(cid, -float("inf")) + self.limits.catch_up_s
        if now < due:
            if cid not in c.timers:
                c.timers[cid] = loop.call_at(due, self._caught_up_due, c, cid)
            return
        sid = c.sub_of.get(cid)
        if sid is None:
            return
        c.caught_up[cid] = now
        for t_ns, payload in self._history.get(cid, ()):
            self._push(c, _DATA.pack(1, sid, t_ns) + payload)
        if cid in self._latched:
            t_ns, payloads = self._latched[cid]
            for payload in payloads:
                self._push(c, _DATA.pack(1, sid, t_ns) + payload)
        c.wake.set()

    def _caught_up_due(self, c: Client, cid: int) -> None:
        c.timers.pop(cid, None)
        if c in self._clients and cid in c.sub_of:
            self._catch_up(c, cid)

    # ------------------------------------------------------------------ client messages
    def _receive(self, c: Client, message: str | bytes, loop: asyncio.AbstractEventLoop) -> None:
        try:
            op, items = parse(message)
        except InvalidMessage as exc:
            return self._invalid(c, str(exc), loop)
        if op == "subscribe":
            added, problems = c.subscribe(items, self.channels)
            for cid in added:
                if cid in self._latched or cid in self._history:
                    self._catch_up(c, cid)
            if problems:
                self._status(c, 1, "subscribe: " + "; ".join(problems[:5]), loop)
        else:
            unknown = c.unsubscribe(items)
            if unknown:
                self._status(c, 1, f"unsubscribe: no subscription {', '.join(unknown[:5])}", loop)

    def _invalid(self, c: Client, reason: str, loop: asyncio.AbstractEventLoop) -> None:
        c.invalid += 1
        self.stats["invalid_messages"] += 1
        self.notices.say(
            f"{c.name} sent an invalid message ({reason[:120]}); later ones are only counted",
            key=("invalid", c.name), kind="invalid messages",
        )
        self._status(c, 2, f"invalid message: {reason[:200]}", loop)

    def _status(self, c: Client, level: int, text: str, loop: asyncio.AbstractEventLoop) -> None:
        now = loop.time()
        if now - c.last_status < _STATUS_INTERVAL_S:
            return
        c.last_status = now
        if len(c.control) >= _MAX_CONTROL:
            c.ws.transport.abort()  # it sends but never reads
            return
        c.control.append(json.dumps({"op": "status", "level": level, "message": text}))
        c.wake.set()

    async def _shutdown(self, flush_s: float) -> None:
        loop = asyncio.get_running_loop()
        deadline = loop.time() + flush_s
        while loop.time() < deadline and any(c.control or c.data for c in self._clients):
            await asyncio.sleep(0.01)
        if self._server is not None:
            self._server.close()
            try:
                await asyncio.wait_for(self._server.wait_closed(), timeout=3)
            except TimeoutError:
                for c in list(self._clients):
                    c.ws.transport.abort()


class _NoticeLogger(logging.LoggerAdapter):
    """The ``websockets`` library's warnings and errors, as rate-limited one-line notices."""

    def __init__(self, notices: Notices) -> None:
        super().__init__(logging.getLogger("cosim.live.transport"), {})
        self._notices = notices

    def isEnabledFor(self, level: int) -> bool:  # noqa: N802 - the logging API's name
        """Only warnings and errors (debug logging would cost every frame)."""
        return level >= logging.WARNING

    def log(self, level: int, msg: object, *args: object, **kwargs: Any) -> None:
        """Say a warning or an error in one line, without its traceback."""
        if level < logging.WARNING:
            return
        text = str(msg) % args if args else str(msg)
        exc = kwargs.get("exc_info")
        if exc is True:
            exc = sys.exc_info()[1]
        elif isinstance(exc, tuple):
            exc = exc[1]
        if isinstance(exc, BaseException):
            text += f": {type(exc).__name__}: {exc}"
        self._notices.say(text[:200], key=("transport", str(msg)), kind="transport notices")


def _offered(headers: Headers) -> list[str]:
    return [
        p.strip()
        for value in headers.get_all("Sec-WebSocket-Protocol")
        for p in value.split(",")
        if p.strip()
    ][:8]


def _peer(ws: ServerConnection) -> str:
    addr = ws.remote_address
    if isinstance(addr, tuple) and len(addr) >= 2:
        host = f"[{addr[0]}]" if ":" in str(addr[0]) else str(addr[0])
        return f"client {host}:{addr[1]}"
    return "a client"

