"""One connected viewer: its subscriptions, its send queue, its budgets, and what it may send.

A client may send ``subscribe`` and ``unsubscribe`` (JSON text frames); anything else is
refused with a reason (:class:`InvalidMessage`), since the server offers only the ``time``
capability. Everything here runs on the server's event loop.
"""

from __future__ import annotations

import asyncio
import json
from collections import deque
from collections.abc import Container
from typing import Any

from websockets.asyncio.server import ServerConnection

__all__ = ["Client", "InvalidMessage", "parse"]

_U32 = 2**32 - 1


class InvalidMessage(ValueError):
    """A client message the server cannot take; the text says why."""


def parse(message: str | bytes) -> tuple[str, list[Any]]:
    """Return ``("subscribe", [(id, channel id), ...])`` or ``("unsubscribe", [id, ...])``.

    Raises :class:`InvalidMessage` for anything else (not JSON, nested too deeply, no
    ``op``, an operation the server does not offer, a binary frame, a subscription or an
    id that is not an unsigned 32-bit integer): such a message is not applied in part.
    """
    if isinstance(message, bytes):
        what = f"binary opcode 0x{message[0]:02x}" if message else "an empty binary frame"
        raise InvalidMessage(f"{what} is not supported: the server offers only 'time'")
    try:
        msg = json.loads(message)
    except ValueError as exc:
        raise InvalidMessage(f"not JSON: {exc}") from None
    except RecursionError:
        raise InvalidMessage("JSON nested too deeply") from None
    if not isinstance(msg, dict) or not isinstance(msg.get("op"), str):
        raise InvalidMessage("not a JSON object with a string 'op'")
    op = msg["op"]
    if op == "subscribe":
        subs = msg.get("subscriptions")
        if not isinstance(subs, list):
            raise InvalidMessage("subscribe: 'subscriptions' is not a list")
        for s in subs:
            if not (isinstance(s, dict) and _is_u32(s.get("id")) and _is_u32(s.get("channelId"))):
                raise InvalidMessage(f"subscribe: not a subscription: {str(s)[:60]}")
        return op, [(s["id"], s["channelId"]) for s in subs]
    if op == "unsubscribe":
        ids = msg.get("subscriptionIds")
        if not isinstance(ids, list):
            raise InvalidMessage("unsubscribe: 'subscriptionIds' is not a list")
        for sid in ids:
            if not _is_u32(sid):
                raise InvalidMessage(f"unsubscribe: not a subscription id: {str(sid)[:20]}")
        return op, ids
    raise InvalidMessage(f"op {op[:40]!r} is not supported: the server offers only 'time'")


def _is_u32(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= _U32


class Client:
    """A connected client (see :class:`~cosim.live.server.Limits` for the bounds it keeps).

    Parameters
    ----------
    ws : ServerConnection
        Its connection.
    name : str
        How notices name it (``client HOST:PORT``).
    now : float
        Loop time at connection [s].
    rate : float
        Messages it may send per second (also the burst).
    """

    __slots__ = (
        "ws", "name", "subs", "sub_of", "control", "data", "data_bytes", "wake", "sending_since",
        "caught_up", "timers", "rate", "tokens", "tokens_at", "last_status", "dropped",
        "invalid",
    )

    def __init__(self, ws: ServerConnection, name: str, now: float, rate: float) -> None:
        self.ws = ws
        self.name = name
        self.subs: dict[int, int] = {}  # subscription id -> channel id
        self.sub_of: dict[int, int] = {}  # channel id -> subscription id
        self.control: deque[str] = deque()  # server info, advertise, status: never dropped
        self.data: deque[bytes] = deque()  # time and message data frames
        self.data_bytes = 0
        self.wake = asyncio.Event()
        self.sending_since: float | None = None  # loop time the send under way began
        self.caught_up: dict[int, float] = {}  # channel id -> last catch-up [loop s]
        self.timers: dict[int, asyncio.TimerHandle] = {}  # channel id -> catch-up due
        self.rate = rate
        self.tokens, self.tokens_at = rate, now
        self.last_status = -float("inf")
        self.dropped = 0
        self.invalid = 0

    def push(self, frame: bytes, limit: int) -> int:
        """Queue a data frame; drop the oldest past ``limit`` bytes; return how many dropped."""
        self.data.append(frame)
        self.data_bytes += len(frame)
        dropped = 0
        while self.data_bytes > limit and len(self.data) > 1:
            self.data_bytes -= len(self.data.popleft())
            dropped += 1
        self.dropped += dropped
        return dropped

    async def throttle(self, loop: asyncio.AbstractEventLoop) -> None:
        """Wait until the client may send one more message (a token bucket of ``rate``/s)."""
        now = loop.time()
        self.tokens = min(self.rate, self.tokens + (now - self.tokens_at) * self.rate)
        self.tokens_at = now
        if self.tokens < 1.0:
            await asyncio.sleep((1.0 - self.tokens) / self.rate)
            self.tokens, self.tokens_at = 1.0, loop.time()
        self.tokens -= 1.0

    def subscribe(
        self, subs: list[tuple[int, int]], channels: Container[int]
    ) -> tuple[list[int], list[str]]:
        """Add (id, channel id) subscriptions; return the channels added and what was wrong."""
        added, problems = [], []
        for sid, cid in subs:
            if sid in self.subs:
                problems.append(f"subscription id {sid} is in use")
            elif cid not in channels:
                problems.append(f"no channel {cid}")
            elif cid in self.sub_of:
                problems.append(f"channel {cid} is subscribed already")
            else:
                self.subs[sid] = cid
                self.sub_of[cid] = sid
                added.append(cid)
        return added, problems

    def unsubscribe(self, ids: list[int]) -> list[str]:
        """Remove subscriptions; return the ids that were not subscriptions."""
        unknown = []
        for sid in ids:
            cid = self.subs.pop(sid, None)
            if cid is None:
                unknown.append(str(sid))
            else:
                del self.sub_of[cid]
        return unknown
