"""The live server's surface of the seeded fuzz campaign (``fuzz_campaign.py --live N``).

One live server serves a synthetic run while ``n`` hostile clients act on it one after the
other, each drawn from the seed: raw bytes instead of a handshake, a handshake with a
random subprotocol offer and ``Origin``, invalid frames (the kinds of :func:`hostile_frames`)
mixed with valid and conflicting subscriptions, an oversized message, a client that
subscribes and vanishes without a close, one that subscribes and stops reading.

Each case must end in an expected outcome (served, refused with the right HTTP status,
closed with the right code) and leave the server as it was: a watching client still gets
the run's ticks, no client's queue exceeds its bound, no internal error is noted; at the
end the notices on stderr stay within their rate limit and the run finishes.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import socket
import threading
import time
from typing import Any

import numpy as np
from fuzz_campaign import Tally, _guard

__all__ = ["hostile_frames", "live_campaign"]

#: The hostile clients' own library logs (a client that vanishes makes its reader thread
#: complain); what is checked here is the server.
_QUIET = logging.getLogger("fuzz_live.clients")
_QUIET.propagate = False
_QUIET.addHandler(logging.NullHandler())

SUBPROTOCOL_OFFERS: tuple[tuple[str, ...], ...] = (
    ("foxglove.sdk.v1",), ("foxglove.websocket.v1",), ("foxglove.sdk.v1", "x.v1"), (),
    ("foxglove.websocket.v2",), ("x" * 300,), ("chat", "superchat"),
)
ORIGINS: tuple[str | None, ...] = (
    None, "http://localhost:8080", "file://", "https://evil.example", "null",
    "http://127.0.0.1.evil.example", "https://app.foxglove.dev", "\u00e9vil://x",
)


def hostile_frames(rng: np.random.Generator, n: int) -> list[str | bytes]:
    """``n`` seeded client messages the server must refuse, one of 14 kinds each."""
    kinds = [
        lambda: "not json " + str(rng.integers(1 << 30)),
        lambda: json.dumps([1, 2, 3]),
        lambda: json.dumps({"no": "op"}),
        lambda: json.dumps({"op": int(rng.integers(100))}),
        lambda: json.dumps({"op": "advertise", "channels": []}),
        lambda: json.dumps({"op": "getParameters", "parameterNames": [], "id": "x"}),
        lambda: json.dumps({"op": "subscribe", "subscriptions": "all"}),
        lambda: json.dumps({"op": "subscribe", "subscriptions": [
            {"id": -1, "channelId": 1}, {"id": 2**40, "channelId": 1}, {"id": "a"}, 7,
            {"id": 5, "channelId": 10**6}, {"id": True, "channelId": 1}]}),
        lambda: json.dumps({"op": "unsubscribe", "subscriptionIds": [None, "x", 10**20]}),
        lambda: json.dumps({"op": "unsubscribe"}),
        lambda: "[" * int(rng.integers(2000, 60000)),  # deeper than json can parse
        lambda: bytes([1]) + rng.bytes(int(rng.integers(0, 64))),
        lambda: b"",
        lambda: "\u0000\ud7ff" * 3,
    ]
    return [kinds[int(rng.integers(len(kinds)))]() for _ in range(n)]


def _conflicting(rng: np.random.Generator, channel_ids: list[int]) -> str:
    """A well-formed subscribe or unsubscribe that may reuse ids or name no channel."""
    if rng.random() < 0.5:
        subs = [{"id": int(rng.integers(0, 4)),
                 "channelId": int(rng.choice([*channel_ids, 0, 999]))}
                for _ in range(int(rng.integers(1, 4)))]
        return json.dumps({"op": "subscribe", "subscriptions": subs})
    return json.dumps({"op": "unsubscribe",
                       "subscriptionIds": [int(rng.integers(0, 6)) for _ in range(2)]})


class _Watcher:
    """A well-behaved viewer kept connected through the campaign: it must keep getting ticks."""

    def __init__(self, url: str) -> None:
        from websockets.sync.client import connect

        self._ws = connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=10)
        self._ws.__enter__()
        self.last_tick = time.monotonic()
        self.channels: list[int] = []
        self.ticks = 0
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        from websockets.exceptions import ConnectionClosed

        with contextlib.suppress(ConnectionClosed, OSError):
            for frame in self._ws:
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "advertise":
                        self.channels = [ch["id"] for ch in msg["channels"]]
                        subs = [{"id": i, "channelId": c} for i, c in enumerate(self.channels)]
                        self._ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif frame[:1] == b"\x02":
                    self.ticks += 1
                    self.last_tick = time.monotonic()

    def close(self) -> None:
        self._ws.__exit__(None, None, None)
        self.thread.join(10)


def _case(kind: str, url: str, rng: np.random.Generator, channels: list[int],
          max_bytes: int) -> str:
    """Run one hostile client; return its outcome (raises on an unexpected one)."""
    from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidStatus
    from websockets.sync.client import connect

    host, port = url.removeprefix("ws://").split(":")
    if kind == "raw":
        with socket.create_connection((host, int(port)), timeout=5) as sock:
            junks = [b"GET / HTTP/1.1\r\nHost: x\r\n\r\n", b"GET /" + b"a" * 9000,
                     rng.bytes(int(rng.integers(1, 2000))), b"\r\n\r\n"]
            junk = junks[int(rng.integers(len(junks)))]
            with contextlib.suppress(OSError):
                sock.sendall(junk)
                sock.settimeout(2)
                status = sock.recv(64).split(b"\r\n")[0].split(b" ")
                if len(status) >= 2 and status[0].startswith(b"HTTP/"):
                    return f"raw: HTTP {status[1].decode(errors='replace')[:3]}"
        return "raw: closed"
    if kind == "handshake":
        offer = SUBPROTOCOL_OFFERS[int(rng.integers(len(SUBPROTOCOL_OFFERS)))]
        origin = ORIGINS[int(rng.integers(len(ORIGINS)))]
        try:
            with connect(url, subprotocols=list(offer) or None, origin=origin,  # type: ignore[arg-type]
                         open_timeout=5, logger=_QUIET) as ws:
                first = json.loads(ws.recv(timeout=5))
                if first["op"] != "serverInfo":
                    raise AssertionError(f"first message {first['op']}")
                return f"handshake: served as {ws.subprotocol}"
        except InvalidStatus as exc:
            return f"handshake: refused {exc.response.status_code}"
        except InvalidHandshake as exc:  # a header our client itself will not send
            return f"handshake: not sent ({type(exc).__name__})"
    with connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=5, close_timeout=0.2,
                 max_size=None, logger=_QUIET) as ws:
        if kind == "frames":
            frames: list[str | bytes] = hostile_frames(rng, int(rng.integers(1, 40)))
            frames += [_conflicting(rng, channels) for _ in range(int(rng.integers(0, 10)))]
            for i in rng.permutation(len(frames)).tolist():
                ws.send(frames[i])
            statuses, end = 0, time.monotonic() + 0.3
            with contextlib.suppress(TimeoutError):
                while time.monotonic() < end:
                    frame = ws.recv(timeout=0.3)
                    if isinstance(frame, str) and json.loads(frame)["op"] == "status":
                        statuses += 1
            return "frames: answered with status" if statuses else "frames: no status"
        if kind == "oversized":
            ws.send("x" * (max_bytes + int(rng.integers(1, 4096))))
            try:
                for _ in range(10_000):
                    ws.recv(timeout=5)
            except ConnectionClosed:
                pass
            return f"oversized: closed {ws.close_code}"
        subs = [{"id": i, "channelId": c} for i, c in enumerate(channels)]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        if kind == "vanish":  # no close frame: the TCP connection just ends
            ws.socket.shutdown(socket.SHUT_RDWR)
            return "vanish: gone"
        time.sleep(float(rng.uniform(0.05, 0.3)))  # kind == "stop reading"
        return "stop reading: left"


KINDS = ("raw", "handshake", "frames", "oversized", "vanish", "stop reading")
#: What each kind may end in (anything else is a violation).
EXPECTED = {
    "raw": ("raw: closed", "raw: HTTP 400", "raw: HTTP 414", "raw: HTTP 426"),
    "handshake": ("handshake: served as foxglove.sdk.v1", "handshake: served as "
                  "foxglove.websocket.v1", "handshake: refused 400", "handshake: refused 403",
                  "handshake: not sent (InvalidHeaderValue)"),
    "frames": ("frames: answered with status", "frames: no status"),
    "oversized": ("oversized: closed 1009",),
    "vanish": ("vanish: gone",),
    "stop reading": ("stop reading: left",),
}


def live_campaign(n: int, seed: int) -> Tally:
    """Run ``n`` seeded hostile clients against one live server; count their outcomes."""
    from cosim.live import Limits, LiveRecorder
    from cosim.live.notices import BURST, WINDOW_S, Notices
    from cosim.recording.synthetic import drive, synthetic_run_info

    rng = np.random.default_rng(seed)
    buf = io.StringIO()
    limits = Limits(max_clients=4, messages_per_s=5000.0)
    live = LiveRecorder(port=0, realtime=1.0, limits=limits,
                        notices=Notices("live view: ", stream=lambda: buf))
    started, done = threading.Event(), threading.Event()
    errors: list[BaseException] = []
    real_start = live.start

    def start(info: Any) -> None:
        real_start(info)
        started.set()

    class _Stop(Exception):
        pass

    def on_sample(k: int) -> None:
        if done.is_set():
            raise _Stop

    def run() -> None:
        try:
            drive([live], synthetic_run_info(10**7), on_sample=on_sample)
        except _Stop:
            live.finish("interrupted")
        except BaseException as exc:  # noqa: BLE001 - a violation, reported below
            errors.append(exc)
            started.set()

    live.start = start  # type: ignore[method-assign]
    runner = threading.Thread(target=run, daemon=True)
    t0 = time.monotonic()
    runner.start()
    tally = Tally()
    if not started.wait(60) or errors:
        tally.bad.append(f"live: the server did not start: {errors}")
        return tally
    url = f"ws://127.0.0.1:{live.port}"
    watcher = _Watcher(url)
    for i in range(n):
        kind = KINDS[int(rng.integers(len(KINDS)))]
        label = f"live case {i} ({kind})"

        def one(kind: str = kind, label: str = label) -> str:
            outcome = _case(kind, url, rng, watcher.channels, limits.max_message_bytes)
            if outcome not in EXPECTED[kind]:
                tally.bad.append(f"{label}: unexpected outcome {outcome!r}")
            stats = live.server.stats
            if stats["queue_high_water"] > limits.queue_bytes:
                tally.bad.append(f"{label}: a queue held {stats['queue_high_water']} B")
            ticks = watcher.ticks
            deadline = time.monotonic() + 5
            while watcher.ticks == ticks and time.monotonic() < deadline:
                time.sleep(0.01)
            if watcher.ticks == ticks:
                tally.bad.append(f"{label}: the watching client got no tick for 5 s")
            return f"live: {outcome}"

        _guard(tally, label, one)
    watcher.close()
    done.set()
    runner.join(60)
    elapsed = time.monotonic() - t0
    if runner.is_alive() or errors:
        tally.bad.append(f"live: the run did not finish cleanly ({errors})")
    lines = buf.getvalue().splitlines()
    limit = BURST * (1 + int(elapsed / WINDOW_S)) + 1
    if len(lines) > limit:
        tally.bad.append(f"live: {len(lines)} notice lines in {elapsed:.0f} s (limit {limit})")
    for line in lines:
        if "internal error" in line or "Traceback" in line:
            tally.bad.append(f"live: {line}")
    return tally
