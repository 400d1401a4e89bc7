"""The live server's small parts: who may connect, what it prints, what a client may send."""

from __future__ import annotations

import io
import threading

import numpy as np
import pytest

from cosim.errors import LiveViewError
from cosim.live.access import (
    OriginPolicy,
    bind_address,
    choose_subprotocol,
    connect_urls,
    is_wildcard,
)
from cosim.live.client import InvalidMessage, parse
from cosim.live.notices import BURST, WINDOW_S, Notices
from cosim.live.server import Limits


def test_origin_policy_takes_this_machine_and_named_origins_only() -> None:
    default = OriginPolicy()
    for ok in (None, "http://localhost", "https://localhost:3000", "http://127.0.0.1:8080",
               "http://127.255.0.1", "http://[::1]:1234", "HTTPS://LOCALHOST", "file://"):
        assert default.allows(ok), ok
    for bad in ("https://evil.example", "null", "http://localhost.evil.example",
                "http://127.0.0.1.evil.example", "http://evil.example/?localhost",
                "https://app.foxglove.dev", "ws://localhost", "http://localhost:3000/x",
                "http://0.0.0.0", "http://[::]", "", " "):
        assert not default.allows(bad), bad
    named = OriginPolicy(["https://app.foxglove.dev", "null"])
    assert named.allows("https://app.foxglove.dev") and named.allows("null")
    assert not named.allows("https://evil.example")
    assert OriginPolicy(["*"]).allows("https://evil.example")
    for bad in ("app.foxglove.dev", "https://x/y", "", "http://a b"):
        with pytest.raises(LiveViewError, match="--allow-origin"):
            OriginPolicy([bad])


def test_subprotocol_choice_prefers_the_current_name() -> None:
    assert choose_subprotocol(["foxglove.websocket.v1", "foxglove.sdk.v1"]) == "foxglove.sdk.v1"
    assert choose_subprotocol(["foxglove.websocket.v1"]) == "foxglove.websocket.v1"
    assert choose_subprotocol(["foxglove.websocket.v2", "chat"]) is None
    assert choose_subprotocol([]) is None


def test_wildcard_hosts_bind_everything_and_print_connectable_urls() -> None:
    for h in ("0", "0.0.0.0", "::", "", "[::]"):
        assert is_wildcard(h)
        urls = connect_urls(h, 8765)
        assert urls[0] == ("ws://localhost:8765", "this machine")
        assert all("0.0.0.0" not in u and "[::]" not in u and "ws://0:" not in u
                   for u, _ in urls)
    assert bind_address("0") is None and bind_address("::") is None
    assert bind_address("0.0.0.0") == "0.0.0.0"
    assert bind_address("[::1]") == "::1"
    assert connect_urls("127.0.0.1", 1) == [("ws://localhost:1", "this machine")]
    assert connect_urls("192.0.2.7", 9) == [("ws://192.0.2.7:9", "")]
    assert connect_urls("fe80::1", 9) == [("ws://[fe80::1]:9", "")]


def test_client_messages_other_than_subscribe_and_unsubscribe_are_refused() -> None:
    assert parse('{"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 2}]}') == (
        "subscribe", [(1, 2)])
    assert parse('{"op": "unsubscribe", "subscriptionIds": [1, 4294967295]}') == (
        "unsubscribe", [1, 4294967295])
    for bad, why in (
        ("{", "not JSON"), ("[" * 100_000, "nested too deeply"), ("[]", "string 'op'"),
        ('{"op": 3}', "string 'op'"), ('{"op": "advertise"}', "not supported"),
        (b"\x01\x00\x00\x00\x00", "binary opcode 0x01"), (b"", "empty binary"),
        ('{"op": "subscribe", "subscriptions": [{"id": 1}]}', "not a subscription"),
        ('{"op": "subscribe", "subscriptions": [{"id": true, "channelId": 1}]}',
         "not a subscription"),
        ('{"op": "subscribe", "subscriptions": [{"id": 4294967296, "channelId": 1}]}',
         "not a subscription"),
        ('{"op": "unsubscribe", "subscriptionIds": [-1]}', "not a subscription id"),
        ('{"op": "unsubscribe"}', "not a list"),
    ):
        with pytest.raises(InvalidMessage, match=why):
            parse(bad)


def test_limits_refuse_a_client_limit_below_one() -> None:
    with pytest.raises(LiveViewError, match="max_clients"):
        Limits(max_clients=0)


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_notices_print_each_key_once_and_at_most_a_burst_per_window() -> None:
    buf, clock = io.StringIO(), _Clock()
    n = Notices("live view: ", stream=lambda: buf, clock=clock)
    rng = np.random.default_rng(2)
    for _ in range(500):  # one client, many invalid messages: one line
        n.say("client A sent junk", key=("invalid", "A"), kind="invalid messages")
    keys = rng.permutation(3 * BURST)
    for k in keys:  # many distinct keys in one window: BURST lines
        n.say(f"client {k} refused", key=("refused", int(k)), kind="refusals")
    clock.t += WINDOW_S
    n.say("a later window prints again", key="later")
    n.close()
    lines = buf.getvalue().splitlines()
    assert lines[0] == "live view: client A sent junk"
    assert len(lines) == BURST + 2 and lines[-2] == "live view: a later window prints again"
    assert lines[-1] == f"live view: not printed: 499 invalid messages, {2 * BURST + 1} refusals"


def test_notices_never_block_on_a_stuck_stream() -> None:
    gate = threading.Event()

    class Stuck(io.StringIO):
        def write(self, s: str) -> int:
            gate.wait()  # a pipe nobody reads
            return super().write(s)

    stream = Stuck()
    n = Notices(stream=lambda: stream)
    done = threading.Event()

    def flood() -> None:
        for i in range(100_000):
            n.say(f"line {i}", key=i)
        n.close(wait_s=0.1)
        done.set()

    threading.Thread(target=flood, daemon=True).start()
    assert done.wait(30), "say() or close() blocked on the stuck stream"
    assert sum(n.suppressed.values()) >= 100_000 - BURST
    gate.set()


def test_notices_write_what_a_client_chose_without_control_characters() -> None:
    buf = io.StringIO()
    n = Notices("live view: ", stream=lambda: buf)
    n.say("refused a page of http://x\x1b[2J\x9b31m\r\nforged line")
    n.close()
    assert buf.getvalue() == "live view: refused a page of http://x?[2J?31m??forged line\n"
