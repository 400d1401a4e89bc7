"""The live server's bounds, class by class, against real protocol clients (``websockets``).

Each test runs a synthetic run through :class:`cosim.live.LiveRecorder` (held at a sample
while the clients act, so the server is up however fast the machine is) and checks what
the server did: whom it admitted, what it queued, sent, dropped and printed. Where a
test draws its inputs, it is seeded.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from fuzz_live import hostile_frames, live_campaign
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import ClientConnection, connect
from ws_client import SUBPROTOCOLS, connect_with_retry

from cosim.live import Limits, LiveRecorder
from cosim.live.notices import Notices
from cosim.recording.synthetic import drive, synthetic_run_info

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "results" / "scenarios" / "triangle_pd.toml"
SCENE = ("/tf", "/auv/hull", "/auv/planned_path")


def _notices() -> tuple[Notices, io.StringIO]:
    buf = io.StringIO()
    return Notices("live view: ", stream=lambda: buf), buf


class _End(Exception):
    """Raised into the driven run to end it early."""


@contextlib.contextmanager
def serving(live: LiveRecorder, *, n_steps: int = 400, hold_at: int | None = 20,
            realtime: float | None = None) -> Iterator[str]:
    """Drive a synthetic run through ``live`` in a thread; yield the server's URL.

    With ``hold_at`` the run waits at that sample until the block ends (the server keeps
    serving); without it the run goes on until its end or the block's end, whichever
    comes first. The block's exit checks that the run finished (a hang guard, not a
    speed test).
    """
    started, release = threading.Event(), threading.Event()
    real_start = live.start

    def start(info):  # noqa: ANN001, ANN202
        real_start(info)
        started.set()

    def on_sample(k: int) -> None:
        if k == hold_at:
            release.wait(120)
        elif release.is_set():
            raise _End

    live.start = start  # type: ignore[method-assign]
    if realtime is not None:
        live.realtime = realtime
    errors: list[BaseException] = []

    def run() -> None:
        try:
            drive([live], synthetic_run_info(n_steps), on_sample=on_sample)
        except _End:
            live.finish("interrupted")
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            errors.append(exc)
            started.set()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    assert started.wait(60), "the live server did not start"
    assert not errors, errors
    try:
        yield f"ws://127.0.0.1:{live.port}"
    finally:
        release.set()
        t.join(120)
    assert not t.is_alive(), "the run did not finish: the server held it up"
    assert not errors, errors


def _open(stack: contextlib.ExitStack, url: str, **kw) -> ClientConnection:  # noqa: ANN003
    """A connection that ``stack`` closes (websockets wants connections used as contexts)."""
    return stack.enter_context(connect_with_retry(url, **kw))


def _advertised(ws: ClientConnection) -> list[dict]:
    """Read frames until the advertise; return its channels."""
    while True:
        frame = ws.recv(timeout=10)
        if isinstance(frame, str) and json.loads(frame)["op"] == "advertise":
            return json.loads(frame)["channels"]


def _subscribe(ws: ClientConnection, channels: list[dict], topics=None, first_id: int = 0):  # noqa: ANN001, ANN202
    subs = [{"id": first_id + i, "channelId": ch["id"]} for i, ch in enumerate(channels)
            if topics is None or ch["topic"] in topics]
    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
    return subs


class Reader:
    """Read a connection in a thread: count message frames per subscription and statuses."""

    def __init__(self, ws: ClientConnection) -> None:
        self.ws = ws
        self.by_sub: dict[int, int] = {}
        self.times: list[int] = []
        self.statuses: list[dict] = []
        self.closed = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            for frame in self.ws:
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "status":
                        self.statuses.append(msg)
                elif frame[0] == 1:
                    sid = int.from_bytes(frame[1:5], "little")
                    self.by_sub[sid] = self.by_sub.get(sid, 0) + 1
                elif frame[0] == 2:
                    self.times.append(int.from_bytes(frame[1:9], "little"))
        except (ConnectionClosed, OSError):
            pass
        self.closed = True

    def count(self, subs: list[dict], channel_ids: set[int]) -> int:
        return sum(self.by_sub.get(s["id"], 0) for s in subs if s["channelId"] in channel_ids)


def _wait_for(cond, timeout: float = 10.0) -> bool:  # noqa: ANN001
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return bool(cond())


@pytest.mark.parametrize("seed", [3, 4])
def test_client_limit_admits_n_refuses_the_rest_with_503_and_one_line(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, extra = int(rng.integers(1, 5)), int(rng.integers(1, 4))
    notices, buf = _notices()
    live = LiveRecorder(port=0, max_clients=n, notices=notices)
    with serving(live) as url, contextlib.ExitStack() as stack:
        admitted: list[ClientConnection] = []
        refused: list[int] = []
        for _ in range(n + extra):
            time.sleep(float(rng.uniform(0, 0.02)))
            try:
                admitted.append(stack.enter_context(
                    connect(url, subprotocols=SUBPROTOCOLS, open_timeout=5)))
            except InvalidStatus as exc:
                refused.append(exc.response.status_code)
        assert len(admitted) == n and refused == [503] * extra
        for ws in admitted:  # every admitted client is served
            assert json.loads(ws.recv(timeout=5))["op"] == "serverInfo"
        admitted.pop().close()  # a viewer leaves: its place is free again

        def join() -> bool:
            try:
                admitted.append(stack.enter_context(
                    connect(url, subprotocols=SUBPROTOCOLS, open_timeout=5)))
            except InvalidStatus:
                return False
            return True

        assert _wait_for(join, 5)
    lines = buf.getvalue().splitlines()
    assert live.server.stats["refused_full"] == extra
    assert sum("--max-clients" in line for line in lines) == 1, lines
    assert f"{n} viewers are connected" in "\n".join(lines)


def _stuck_client(stack: contextlib.ExitStack, url: str) -> tuple[ClientConnection, socket.socket]:
    """A client that subscribes to everything and then reads nothing (4 KB receive buffer)."""
    host, port = url.removeprefix("ws://").split(":")
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((host, int(port)))
    ws = stack.enter_context(
        connect(url, sock=sock, subprotocols=SUBPROTOCOLS, max_queue=1, open_timeout=5,
                close_timeout=0.5))
    _subscribe(ws, _advertised(ws))
    return ws, sock


def test_slow_client_is_bounded_then_dropped_and_holds_up_nobody() -> None:
    notices, buf = _notices()
    limits = Limits(queue_bytes=256 << 10, stall_s=1.0)
    live = LiveRecorder(port=0, rate_hz=500.0, limits=limits, notices=notices)
    # at 10x with 500 ticks per wall second: ~0.5 MB/s to a client of every topic, which
    # fills the stuck client's socket buffers and queue in a few seconds
    with contextlib.ExitStack() as stack, serving(
        live, n_steps=100_000, hold_at=None, realtime=10.0
    ) as url:
        fast = _open(stack, url)
        fast_subs = _subscribe(fast, _advertised(fast), topics={"/auv/state"})
        reader = Reader(fast)
        stuck, sock = _stuck_client(stack, url)
        fast_name = f"client 127.0.0.1:{fast.socket.getsockname()[1]}"
        stuck_name = f"client 127.0.0.1:{sock.getsockname()[1]}"
        assert _wait_for(lambda: live.server.stats["stalled"] >= 1, 60)
    reader.thread.join(10)
    stats = live.server.stats
    departed = {name: dropped for name, dropped, _ in live.server.departed}
    assert stats["queue_high_water"] <= limits.queue_bytes  # memory: bounded per client
    assert departed[stuck_name] > 0 and stats["dropped_messages"] == departed[stuck_name]
    assert departed[fast_name] == 0  # the reading client lost nothing
    assert reader.by_sub[fast_subs[0]["id"]] > 100
    text = buf.getvalue()
    assert f"disconnected {stuck_name}: it took no data for 1 s" in text
    assert f"{stuck_name} reads slower than the run publishes" in text
    assert len(text.splitlines()) <= 3, text


def test_subscribe_churn_catches_up_the_churner_only_and_at_most_once_per_interval() -> None:
    rng = np.random.default_rng(7)
    limits = Limits(catch_up_s=0.5, messages_per_s=5000.0)  # the server keeps pace
    live = LiveRecorder(port=0, latch_period_s=1e9, limits=limits)  # no periodic re-send
    with contextlib.ExitStack() as stack, serving(live) as url:
        steady = _open(stack, url)
        channels = _advertised(steady)
        steady_subs = _subscribe(steady, channels)
        steady_reader = Reader(steady)
        churner = _open(stack, url)
        subs = _subscribe(churner, _advertised(churner))
        reader = Reader(churner)
        scene_ids = {ch["id"] for ch in channels if ch["topic"] in SCENE}
        scene_subs = [s for s in subs if s["channelId"] in scene_ids]
        t0 = time.monotonic()
        n = int(rng.integers(150, 300))
        next_id = 1000
        for _ in range(n):
            churner.send(json.dumps({"op": "unsubscribe",
                                     "subscriptionIds": [s["id"] for s in scene_subs]}))
            scene_subs = [{"id": next_id + i, "channelId": s["channelId"]}
                          for i, s in enumerate(scene_subs)]
            next_id += len(scene_subs)
            subs += scene_subs
            churner.send(json.dumps({"op": "subscribe", "subscriptions": scene_subs}))
            time.sleep(float(rng.uniform(0, 0.01)))
        time.sleep(limits.catch_up_s + 0.3)  # the last deferred catch-up goes out
        elapsed = time.monotonic() - t0
        churner.close()
        steady.close()
    steady_reader.thread.join(10)
    reader.thread.join(10)
    bound = 2 + math.ceil(elapsed / limits.catch_up_s)
    for topic in ("/auv/hull", "/auv/planned_path"):
        cid = {next(ch["id"] for ch in channels if ch["topic"] == topic)}
        got = reader.count(subs, cid)
        assert 2 <= got <= bound, (topic, got, bound, n)  # caught up again, but rate-limited
        assert steady_reader.count(steady_subs, cid) == 1, topic  # not resent to others


def test_invalid_message_flood_prints_one_line_and_replies_rate_limited() -> None:
    rng = np.random.default_rng(11)
    notices, buf = _notices()
    limits = Limits(messages_per_s=2000.0)
    live = LiveRecorder(port=0, limits=limits, notices=notices)
    frames = hostile_frames(rng, 1500)
    with contextlib.ExitStack() as stack, serving(live, hold_at=50) as url:
        watcher = _open(stack, url)
        _subscribe(watcher, _advertised(watcher), topics={"/auv/state"})
        watch = Reader(watcher)
        flooder = _open(stack, url)
        name = f"client 127.0.0.1:{flooder.socket.getsockname()[1]}"
        replies = Reader(flooder)
        t0 = time.monotonic()
        for f in frames:
            flooder.send(f)
        assert _wait_for(lambda: live.server.stats["invalid_messages"] >= len(frames), 30)
        elapsed = time.monotonic() - t0
        big = _open(stack, url)  # an oversized message closes only its own connection
        big.send("x" * (limits.max_message_bytes + 1))
        with pytest.raises(ConnectionClosed):
            for _ in range(100):
                big.recv(timeout=5)
        assert big.close_code == 1009
        flooder.close()
        watcher.close()
    watch.thread.join(10)
    replies.thread.join(10)
    assert live.server.stats["invalid_messages"] == len(frames)
    lines = buf.getvalue().splitlines()
    about = [line for line in lines if name in line]
    assert len(about) == 1 and "sent an invalid message" in about[0], lines
    assert re.search(rf"not printed: .*{len(frames) - 1} invalid messages", lines[-1]), lines
    assert len(lines) <= 4, lines
    assert 1 <= len(replies.statuses) <= elapsed / 0.2 + 2  # status replies, rate-limited
    assert all(s["level"] in (1, 2) for s in replies.statuses)
    assert watch.times, "the other client was served throughout"


def test_a_client_s_messages_are_read_at_most_at_the_rate_limit() -> None:
    """Faster senders wait in TCP: what the server has read never runs ahead of the budget."""
    limits = Limits(messages_per_s=100.0)
    live = LiveRecorder(port=0, limits=limits, notices=_notices()[0])
    with contextlib.ExitStack() as stack, serving(live) as url:
        ws = _open(stack, url)
        Reader(ws)
        t0 = time.monotonic()
        for i in range(400):  # as fast as the socket takes them
            ws.send(f"not json {i}")
        seen = []
        while live.server.stats["invalid_messages"] < 400 and time.monotonic() - t0 < 30:
            seen.append((time.monotonic() - t0, live.server.stats["invalid_messages"]))
            time.sleep(0.05)
    assert live.server.stats["invalid_messages"] == 400  # all read, in the end
    for elapsed, read in seen:  # burst (one second's worth) plus the rate since
        assert read <= limits.messages_per_s * (1 + elapsed) + 2, (elapsed, read)
    assert seen[-1][0] >= (400 - limits.messages_per_s) / limits.messages_per_s - 0.5


@pytest.mark.slow
def test_cli_run_survives_an_invalid_frame_flood_with_stderr_an_unread_pipe() -> None:
    """The foxglove-sdk server stalled here once ~64 KB of error lines filled the pipe."""
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.Popen(
        [sys.executable, "-m", "cosim.cli", "run", str(SCENARIO), "--duration", "60",
         "--live", "--port", str(port), "--realtime", "15"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )
    sent = 0
    try:
        with connect_with_retry(f"ws://127.0.0.1:{port}", timeout=60) as ws:
            with contextlib.suppress(ConnectionClosed, OSError):
                while sent < 200_000:
                    ws.send(f"not json {sent}")
                    sent += 1
        rc = run.wait(timeout=180)  # stderr is not read until the run is over
    finally:
        if run.poll() is None:
            run.kill()
    assert run.stderr is not None
    with run.stderr:
        err = run.stderr.read().decode()
    assert rc == 0, err
    assert sent > 500  # far more than a line each would fit in a 64 KB pipe
    lines = err.splitlines()
    assert len(lines) <= 4 and "Traceback" not in err, lines
    assert any("sent an invalid message" in line for line in lines)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


ACCEPTED = (None, "http://localhost:3000", "https://127.0.0.1", "http://127.4.5.6:80",
            "http://[::1]:8080", "HTTP://LocalHost", "file://")
REFUSED = ("https://evil.example", "null", "http://localhost.evil.example",
           "http://127.0.0.1.evil.example", "https://app.foxglove.dev", "http://10.0.0.5:3000",
           "http://localhost:3000/path", "chrome-extension://abcdef")


def test_foreign_origins_are_refused_with_403_and_one_line_each() -> None:
    rng = np.random.default_rng(5)
    attempts = [(o, True) for o in ACCEPTED] + [(o, False) for o in REFUSED]
    attempts = [attempts[i] for i in rng.permutation(len(attempts))] * 2
    notices, buf = _notices()
    live = LiveRecorder(port=0, notices=notices, max_clients=2)
    with serving(live) as url:
        for origin, ok in attempts:
            try:
                with connect(url, subprotocols=SUBPROTOCOLS, origin=origin,
                             open_timeout=5) as ws:
                    assert json.loads(ws.recv(timeout=5))["op"] == "serverInfo"
                    got = True
            except InvalidStatus as exc:
                assert exc.response.status_code == 403, origin
                got = False
            assert got == ok, origin
    lines = buf.getvalue().splitlines()
    assert live.server.stats["refused_origin"] == 2 * len(REFUSED)
    for origin in REFUSED:
        mine = [line for line in lines if f"a page of {origin} " in line]
        assert len(mine) == 1 and f"--allow-origin {origin}" in mine[0], (origin, lines)

    # --allow-origin lets one named origin in (and * every one)
    for allow, origin in ((["https://app.foxglove.dev"], "https://app.foxglove.dev"),
                          (["*"], "https://evil.example")):
        live = LiveRecorder(port=0, allow_origins=allow, notices=_notices()[0])
        with serving(live) as url, connect(url, subprotocols=SUBPROTOCOLS, origin=origin) as ws:
            assert json.loads(ws.recv(timeout=5))["op"] == "serverInfo"


def test_cli_rejects_a_malformed_allow_origin_and_live_options_without_live() -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for args, msg in (
        (["--live", "--allow-origin", "app.foxglove.dev"], "--allow-origin: 'app.foxglove.dev'"),
        (["--live", "--max-clients", "0"], "--max-clients: must be >= 1"),
        (["--max-clients", "3"], "--max-clients needs --live"),
        (["--allow-origin", "*"], "--allow-origin needs --live"),
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "cosim.cli", "run", str(SCENARIO), "--duration", "1", *args],
            capture_output=True, text=True, env=env, timeout=120,
        )
        assert proc.returncode == 2 and msg in proc.stderr, (args, proc.stderr)
        assert proc.stderr.count("\n") == 1


def _ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6) as s:
            s.bind(("::1", 0))
    except OSError:
        return False
    return True


@pytest.mark.parametrize("host", ["0", "0.0.0.0", "::"])
def test_cli_host_0_prints_addresses_a_viewer_can_open(host: str) -> None:
    if host == "::" and not _ipv6_loopback():
        pytest.fail("this machine has no IPv6 loopback; '--host ::' cannot be checked")
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.Popen(
        [sys.executable, "-m", "cosim.cli", "run", str(SCENARIO), "--duration", "60",
         "--live", "--host", host, "--port", str(port), "--realtime", "20"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    try:
        assert run.stderr is not None
        line = run.stderr.readline()
        urls = re.findall(r"ws://[^\s;()]+", line)
        assert urls and urls[0] == f"ws://localhost:{port}", line
        assert not any(re.match(r"ws://(0(\.0\.0\.0)?|\[::\]|::):", u) for u in urls), line
        assert f"from other machines: ws://{socket.gethostname()}:{port}" in line
        for url in urls:  # each printed address takes a viewer
            with connect_with_retry(url, timeout=20) as ws:
                assert json.loads(ws.recv(timeout=10))["op"] == "serverInfo"
    finally:
        run.kill()
        run.communicate(timeout=30)


def test_fuzz_live_server() -> None:
    """The live surface of the seeded fuzz campaign (``fuzz_campaign.py --live N``)."""
    tally = live_campaign(100, seed=12)
    print(dict(tally.outcomes))
    assert not tally.bad, "\n".join(tally.bad[:5])
    assert sum(tally.outcomes.values()) == 100
    kinds = {k.split(":")[1].strip() for k in tally.outcomes}
    assert kinds == {"raw", "handshake", "frames", "oversized", "vanish", "stop reading"}
    assert tally.outcomes["live: handshake: refused 403"] > 0
    assert tally.outcomes["live: oversized: closed 1009"] > 0


def test_readme_states_the_live_bounds_the_code_uses() -> None:
    from cosim.live import DEFAULT_MAX_CLIENTS

    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("### Live view"):readme.index("### Scenarios")]
    lim = Limits()
    assert f"| viewers at once | {DEFAULT_MAX_CLIENTS} (a {DEFAULT_MAX_CLIENTS + 1}th" in section
    assert f"| data waiting for one viewer | {lim.queue_bytes >> 20} MiB" in section
    assert f"disconnected after {lim.stall_s:g} s" in section
    assert "once per wall second" in section and lim.catch_up_s == 1.0
    assert f"read at most {lim.messages_per_s:g} per second" in section
    assert f"each at most {lim.max_message_bytes >> 10} KiB" in section
    assert f"(the last {lim.history})" in section
