"""The live server under hostile load: wall time and peak memory of a real run.

    python benchmarks/bench_live.py [--scenario triangle_adaptive] [--duration D]
                                    [--slow 60] [--churn 2] [--flood 2] [--foreign 2]

Runs ``auv-cosim run SCENARIO --live`` (as fast as it goes) once with no client and then
under each load, and prints the run's wall time and peak RSS (``ru_maxrss`` of the
process, from ``wait4``) with the ratio to the quiet run:

- ``viewers``: clients that subscribe to every channel and read all (the normal case);
- ``slow``: clients that subscribe to every channel and then read one frame per second
  (their TCP buffers fill; what a viewer on a congested link or a stopped tab does);
- ``churn``: clients that unsubscribe and resubscribe every channel every 10 ms;
- ``flood``: clients that send invalid text frames as fast as the server takes them,
  with the run's stderr a pipe that nobody reads until the run ends;
- ``foreign``: clients that open the handshake with ``Origin: https://evil.example``
  every 50 ms (a web page of another site).

The load runs in its own process (asyncio ``websockets`` clients), so its CPU time is not
the server's, though both share the machine. A run that does not end within
``--timeout`` s is killed and reported as stalled.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


# -- the load (runs in a child process: python bench_live.py --load ...) -------------------


class Refused(Exception):
    """The server refused the handshake (an HTTP status instead of 101)."""


async def _open(url: str, stats: dict, **kw):  # noqa: ANN003, ANN202
    from websockets.asyncio.client import connect
    from websockets.exceptions import InvalidStatus

    deadline = time.monotonic() + 60
    while True:
        try:
            return await connect(url, subprotocols=SUBPROTOCOLS, max_size=None,
                                 open_timeout=5, **kw)
        except InvalidStatus as exc:
            stats[f"refused_{exc.response.status_code}"] = (
                stats.get(f"refused_{exc.response.status_code}", 0) + 1)
            raise Refused from exc
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.05)


async def _subscribe_all(ws) -> list[dict]:  # noqa: ANN001
    """Read until the advertise; subscribe to every channel; return the subscriptions."""
    while True:
        frame = await ws.recv()
        if isinstance(frame, str) and json.loads(frame).get("op") == "advertise":
            channels = json.loads(frame)["channels"]
            subs = [{"id": i, "channelId": ch["id"]} for i, ch in enumerate(channels)]
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            return subs


async def _slow(url: str, stats: dict) -> None:
    ws = await _open(url, stats, max_queue=1)
    await _subscribe_all(ws)
    stats["slow_connected"] += 1
    try:
        while True:
            await ws.recv()
            await asyncio.sleep(1.0)
    except Exception:  # noqa: BLE001 - the server closed or dropped us
        stats["slow_closed"] += 1


async def _viewer(url: str, stats: dict) -> None:
    ws = await _open(url, stats)
    await _subscribe_all(ws)
    with contextlib.suppress(Exception):
        async for _ in ws:
            stats["viewer_frames"] += 1


async def _churn(url: str, stats: dict, ready: asyncio.Event | None = None) -> None:
    try:
        ws = await _open(url, stats)
        subs = await _subscribe_all(ws)
    finally:
        stats["churn_ready"] += 1
        if ready is not None:
            ready.set()
    ids = [s["id"] for s in subs]

    async def drain() -> None:
        with contextlib.suppress(Exception):
            async for _ in ws:
                stats["churn_frames"] += 1

    reader = asyncio.ensure_future(drain())
    try:
        while not reader.done():
            await ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": ids}))
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            stats["churn_subscribes"] += 1
            await asyncio.sleep(0.01)
    except Exception:  # noqa: BLE001
        pass
    stats["churn_closed"] += 1


async def _flood(url: str, stats: dict) -> None:
    ws = await _open(url, stats)

    async def drain() -> None:
        with contextlib.suppress(Exception):
            async for _ in ws:
                pass

    reader = asyncio.ensure_future(drain())
    i = 0
    try:
        while not reader.done():
            await ws.send(f"not json {i}")
            i += 1
            stats["flood_frames"] += 1
            if i % 100 == 0:
                await asyncio.sleep(0)
    except Exception:  # noqa: BLE001
        pass
    stats["flood_closed"] += 1


async def _foreign(url: str, stats: dict, stop: asyncio.Event) -> None:
    from websockets.asyncio.client import connect

    seen = False
    while not stop.is_set():
        try:
            async with connect(url, subprotocols=SUBPROTOCOLS, origin="https://evil.example",
                               open_timeout=5) as ws:
                stats["foreign_accepted"] += 1
                await ws.recv()
        except OSError:  # nobody listens: not yet, or the run is over
            if seen:
                return
        except Exception:  # noqa: BLE001 - refused (what should happen) or closed
            stats["foreign_refused"] += 1
        seen = seen or stats["foreign_accepted"] + stats["foreign_refused"] > 0
        await asyncio.sleep(0.05)


async def _load(url: str, viewers: int, slow: int, churn: int, flood: int, foreign: int,
                seconds: float) -> dict:
    stats = {k: 0 for k in ("churn_ready", "viewer_frames", "slow_connected", "slow_closed",
                            "churn_subscribes", "churn_frames", "churn_closed", "flood_frames",
                            "flood_closed", "foreign_accepted", "foreign_refused")}
    stop = asyncio.Event()

    async def guarded(coro) -> None:  # noqa: ANN001
        with contextlib.suppress(Refused, OSError):
            await coro

    ready = asyncio.Event()
    tasks = [asyncio.ensure_future(guarded(_churn(url, stats, ready))) for _ in range(churn)]
    while stats["churn_ready"] < churn:  # the churners connect first (a limit admits them)
        ready.clear()
        await asyncio.wait_for(ready.wait(), timeout=90)
    tasks += [asyncio.ensure_future(guarded(_viewer(url, stats))) for _ in range(viewers)]
    tasks += [asyncio.ensure_future(guarded(_slow(url, stats))) for _ in range(slow)]
    tasks += [asyncio.ensure_future(guarded(_flood(url, stats))) for _ in range(flood)]
    tasks += [asyncio.ensure_future(_foreign(url, stats, stop)) for _ in range(foreign)]
    done, pending = await asyncio.wait(tasks, timeout=seconds)
    stop.set()
    for t in pending:
        t.cancel()
    await asyncio.gather(*pending, return_exceptions=True)
    return stats


# -- the run ---------------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _measure(args: argparse.Namespace, load: dict[str, int] | None) -> dict:
    port = _free_port()
    scenario = ROOT / "results" / "scenarios" / f"{args.scenario}.toml"
    cmd = [sys.executable, "-m", "cosim.cli", "run", str(scenario), "--live", "--port",
           str(port)]
    if args.duration is not None:
        cmd += ["--duration", str(args.duration)]
    if args.realtime is not None:
        cmd += ["--realtime", str(args.realtime)]
    if load and load.get("max_clients"):
        cmd += ["--max-clients", str(load["max_clients"])]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    unread = bool(load and load.get("flood"))
    t0 = time.perf_counter()
    run = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE if unread else subprocess.DEVNULL)
    loader = None
    if load:
        loader = subprocess.Popen(
            [sys.executable, __file__, "--load", f"ws://127.0.0.1:{port}",
             json.dumps({**load, "seconds": args.timeout})],
            env=env, stdout=subprocess.PIPE, text=True)
    stalled = False
    deadline = time.monotonic() + args.timeout
    while True:
        pid, status, usage = os.wait4(run.pid, os.WNOHANG)
        if pid:
            break
        if time.monotonic() > deadline:
            stalled = True
            run.kill()
            pid, status, usage = os.wait4(run.pid, 0)
            break
        time.sleep(0.02)
    wall = time.perf_counter() - t0
    run.returncode = os.waitstatus_to_exitcode(status)
    stderr_bytes = len(run.stderr.read()) if unread and run.stderr else 0
    stats = {}
    if loader is not None:
        out, _ = loader.communicate(timeout=args.timeout + 60)
        stats = json.loads(out.strip().splitlines()[-1]) if out.strip() else {}
    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime,
            "rss_mb": usage.ru_maxrss / 1024, "rc": run.returncode,
            "stalled": stalled, "stderr_bytes": stderr_bytes, "stats": stats}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="triangle_adaptive")
    ap.add_argument("--duration", type=float, default=None, help="simulated s (default: all)")
    ap.add_argument("--realtime", type=float, default=None,
                    help="pace the run (the per-viewer cost: --duration 200 --realtime 10)")
    ap.add_argument("--viewers", type=int, default=4)
    ap.add_argument("--slow", type=int, default=60)
    ap.add_argument("--churn", type=int, default=2)
    ap.add_argument("--flood", type=int, default=2)
    ap.add_argument("--foreign", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=180.0, help="a run longer is stalled")
    ap.add_argument("--loads", default="viewers,slow,slow-all,flood,foreign",
                    help="which loads after the quiet run (comma-separated)")
    ap.add_argument("--load", nargs=2, metavar=("URL", "JSON"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.load:
        url, spec = args.load[0], json.loads(args.load[1])
        counts = [spec.get(k, 0) for k in ("viewers", "slow", "churn", "flood", "foreign")]
        stats = asyncio.run(_load(url, *counts, spec["seconds"]))
        print(json.dumps(stats), flush=True)
        return

    every = {"viewers": (f"{args.viewers} viewers (read all)",
                         {"viewers": args.viewers, "max_clients": args.viewers}),
             "slow": (f"{args.slow} slow + {args.churn} churn",
                      {"slow": args.slow, "churn": args.churn}),
             "slow-all": (f"{args.slow} slow + {args.churn} churn, all admitted",
                          {"slow": args.slow, "churn": args.churn,
                           "max_clients": args.slow + args.churn}),
             "flood": (f"{args.flood} flood (stderr an unread pipe)", {"flood": args.flood}),
             "foreign": (f"{args.foreign} foreign Origin", {"foreign": args.foreign})}
    loads: list[tuple[str, dict[str, int] | None]] = [("no client", None)]
    loads += [every[name] for name in args.loads.split(",") if name]
    base = None
    print(f"auv-cosim run {args.scenario} --live"
          + (f" --duration {args.duration:g}" if args.duration else "")
          + (f" --realtime {args.realtime:g}" if args.realtime else ""))
    for label, load in loads:
        if load is not None and not any(load.values()):
            continue
        r = _measure(args, load)
        if base is None:
            base = r
        ratio = (f"x{r['wall'] / base['wall']:.2f} wall, x{r['cpu'] / base['cpu']:.2f} CPU, "
                 f"x{r['rss_mb'] / base['rss_mb']:.2f} RSS")
        end = "STALLED (killed)" if r["stalled"] else f"exit {r['rc']}"
        extra = f", stderr {r['stderr_bytes']} B" if load and load.get("flood") else ""
        r["stats"].pop("churn_ready", None)
        print(f"{label:38s} {r['wall']:6.2f} s wall {r['cpu']:6.2f} s CPU "
              f"{r['rss_mb']:7.1f} MB  ({ratio}; {end}{extra})")
        if r["stats"]:
            print(f"{'':38s} load: " + ", ".join(f"{k} {v}" for k, v in r["stats"].items() if v))


if __name__ == "__main__":
    main()
