"""``auv-cosim``: the command line, a thin layer over :mod:`cosim.master` and friends.

Exit status: 0 success; 1 a run failed (FMU error) or a verification missed its
tolerance; 2 a user error (bad or missing scenario or recording file, unknown key, wrong
type, out-of-range value), reported as one line naming the key; 130 / 143 a run
interrupted by SIGINT / SIGTERM (the recording is complete and says "interrupted").
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.errors import (
    CosimError,
    FMUError,
    FMUFileError,
    LiveViewError,
    RecordingError,
    RecordingWriteError,
    ScenarioError,
)

if TYPE_CHECKING:  # for annotations only; the commands import their modules lazily
    from cosim.analysis import Metrics
    from cosim.live import LiveRecorder
    from cosim.observer import RunData, RunInfo
    from cosim.scenario import Scenario

__all__ = ["main"]

PROG = "auv-cosim"

EPILOG = """\
examples:
  auv-cosim run results/scenarios/triangle_adaptive.toml --out runs/triangle.mcap
  auv-cosim run results/scenarios/comb_pd.toml --out runs/comb.mcap --duration 120
  auv-cosim run results/scenarios/triangle_adaptive.toml --live --realtime 10
  auv-cosim replay runs/triangle.mcap --plot runs/triangle.png --verify
  auv-cosim replay runs/triangle.mcap --live
  auv-cosim paper --out-dir results --jobs 2
  auv-cosim paper --out-dir /tmp/quick --quick

exit status: 0 ok, 1 run failed or verification missed, 2 bad input,
130/143 interrupted by SIGINT/SIGTERM (the recording is still complete)
"""


class _UserError(Exception):
    """A mistake in the command line's input (exit status 2)."""


def _version() -> str:
    import cosim

    return cosim.__version__


def _build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Co-simulate the AUV6DOF plant FMU with the paper's controllers, record to "
        "MCAP, replay, and reproduce the paper's Table 1.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    r = sub.add_parser(
        "run",
        help="run one scenario and record it",
        epilog="example:\n  auv-cosim run results/scenarios/triangle_pd.toml --out runs/run.mcap",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument("scenario", metavar="SCENARIO.toml", help="scenario file (TOML)")
    r.add_argument("--out", metavar="RUN.mcap", help="MCAP recording to write")
    r.add_argument("--duration", metavar="S", type=float, help="simulated time [s] (overrides)")
    r.add_argument("--every", metavar="K", type=int, default=1,
                   help="record every K-th sample only (smaller files; --verify needs 1)")
    _add_live_options(r, replay=False)
    r.set_defaults(func=_cmd_run)

    pp = sub.add_parser(
        "paper",
        help="reproduce the paper's Table 1, figures and recordings",
        epilog="example:\n  auv-cosim paper --out-dir results --jobs 2",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    pp.add_argument("--out-dir", metavar="DIR", required=True, help="output folder")
    pp.add_argument("--jobs", metavar="N", type=int, default=None,
                    help="parallel processes (default: CPU count)")
    pp.add_argument("--quick", action="store_true",
                    help="short runs (120 s) for a fast check; not the paper's numbers")
    pp.add_argument("--main-only", action="store_true",
                    help="only the 8 main runs (rounded corners, pd and adaptive)")
    pp.set_defaults(func=_cmd_paper)

    rp = sub.add_parser(
        "replay",
        help="summarize, plot or verify a recording",
        epilog="example:\n  auv-cosim replay runs/run.mcap --plot runs/run.png --verify",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    rp.add_argument("recording", metavar="RUN.mcap", help="MCAP recording")
    rp.add_argument("--plot", metavar="PNG", help="write a figure of the run")
    rp.add_argument("--verify", action="store_true",
                    help="re-drive the FMU open loop with the recorded tau and current")
    _add_live_options(rp, replay=True)
    rp.set_defaults(func=_cmd_replay)
    return p


#: --realtime of ``replay --live`` when not given (a recording served as fast as possible
#: would be over before a viewer connects).
REPLAY_REALTIME = 1.0


def _add_live_options(p: argparse.ArgumentParser, replay: bool) -> None:
    pace = (f"default {REPLAY_REALTIME:g}" if replay
            else "default: as fast as possible, live topics at 30 Hz")
    p.add_argument("--live", action="store_true",
                   help="serve the run over the Foxglove WebSocket protocol "
                   "(open ws://localhost:PORT in Foxglove or Lichtblick)")
    p.add_argument("--port", metavar="PORT", type=int, default=8765,
                   help="port of the live view (default 8765)")
    p.add_argument("--host", metavar="ADDR", default="127.0.0.1",
                   help="interface of the live view (default 127.0.0.1: this machine only)")
    p.add_argument("--realtime", metavar="F", type=float, default=None,
                   help=f"with --live: simulated seconds per wall second ({pace})")


def _live_recorder(args: argparse.Namespace) -> LiveRecorder | None:
    """Return the live view the options ask for (None without --live)."""
    if not args.live:
        for opt, given in (("--realtime", args.realtime is not None),
                           ("--port", args.port != 8765), ("--host", args.host != "127.0.0.1")):
            if given:
                raise _UserError(f"{opt} needs --live")
        return None
    from cosim.live import LiveRecorder

    realtime = args.realtime
    if realtime is None and args.command == "replay":
        realtime = REPLAY_REALTIME
    if realtime is not None and not (math.isfinite(realtime) and realtime > 0):
        raise _UserError(f"--realtime: must be a finite number > 0, got {realtime:g}")
    if not 0 <= args.port <= 65535:
        raise _UserError(f"--port: must be in 0..65535, got {args.port}")
    return LiveRecorder(host=args.host, port=args.port, realtime=realtime)


def _announce(live: LiveRecorder) -> None:
    """Tell the user where to connect (once the server listens)."""
    host = "localhost" if live.host in ("127.0.0.1", "localhost") else live.host
    print(f"live view: ws://{host}:{live.port} (Foxglove or Lichtblick: Open connection, "
          "Foxglove WebSocket)", file=sys.stderr, flush=True)


# -- helpers -----------------------------------------------------------------------------


@contextlib.contextmanager
def _stop_on_signals(stop: threading.Event, caught: list[int]) -> Iterator[None]:
    """Set ``stop`` on SIGINT/SIGTERM while the block runs (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        caught.append(signum)
        stop.set()

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


class _ProgressBar:
    """A progress callback drawing one line on stderr; :meth:`close` ends that line."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.t_start = time.monotonic()
        self.open_line = False

    def __call__(self, k: int, n: int) -> None:
        frac = k / n if n else 1.0
        width = 30
        bar = "#" * int(frac * width)
        el = time.monotonic() - self.t_start
        sys.stderr.write(f"\r{self.label} [{bar:<{width}}] {100 * frac:5.1f}% {el:6.1f} s")
        self.open_line = k < n
        if not self.open_line:
            sys.stderr.write("\n")
        sys.stderr.flush()

    def close(self) -> None:
        """End the bar's line (a run stopped early leaves it open)."""
        if self.open_line:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self.open_line = False


def _progress_bar(label: str) -> _ProgressBar | None:
    """Return a progress bar on stderr, or None when stderr is not a terminal."""
    return _ProgressBar(label) if sys.stderr.isatty() else None


def _summary(data: RunData, metrics: Metrics) -> str:
    d = data
    m = metrics
    lines = [
        f"run: {getattr(d, 'metadata', {}).get('scenario', {}).get('name', '?')}",
        f"status: {d.status}" + (f" ({d.message})" if d.message else ""),
        f"duration: {m.duration_s:.2f} s, samples: {m.n_samples}",
        f"position error: RMS {m.rms_m:.4f} m, max {m.max_m:.4f} m, "
        f"min {m.min_m:.4f} m (t >= {m.min_from_s:g} s)",
    ]
    if m.final_rules:
        lines.append(f"FNN rules at the end: {m.final_rules}")
    return "\n".join(lines)


# -- commands ----------------------------------------------------------------------------


def _cmd_run(args: argparse.Namespace) -> int:
    from cosim.master import run_scenario
    from cosim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if args.duration is not None:
        from cosim.scenario import _real

        _real("--duration", args.duration, lo=0.0, lo_open=True, hi=1e6)
        _warn_past_path_end(scenario, args.duration)
    if args.every < 1:
        raise _UserError(f"--every: must be >= 1, got {args.every}")
    live = _live_recorder(args)
    out = args.out if args.out is not None else scenario.output
    stop = threading.Event()
    caught: list[int] = []
    bar = _progress_bar(scenario.name)
    recorders = [] if live is None else [_Announcing(live)]
    try:
        with _stop_on_signals(stop, caught):
            result = run_scenario(
                scenario,
                out=out,
                recorders=recorders,
                duration=args.duration,
                stop=stop,
                progress=bar,
                record_every=args.every,
            )
    finally:
        if bar is not None:
            bar.close()
    print(_summary(result.data, result.metrics))
    if result.path is not None:
        print(f"recording: {result.path}")
    if result.status == "failed":
        print(f"{PROG}: run failed: {result.message}", file=sys.stderr)
        return 1
    if result.status == "interrupted":
        return 128 + (caught[0] if caught else signal.SIGINT)
    return 0


class _Announcing:
    """Wraps the live view so that the address is printed once the server listens."""

    def __init__(self, live: LiveRecorder) -> None:
        self.live = live
        self.sample, self.event, self.finish = live.sample, live.event, live.finish

    def start(self, info: RunInfo) -> None:
        self.live.start(info)
        _announce(self.live)


def _warn_past_path_end(scenario: Scenario, duration: float) -> None:
    """Warn when --duration runs past the end of the reference path."""
    from cosim.scenario import build_trajectory

    path_s = float(build_trajectory(scenario.trajectory).duration)
    if duration > path_s:
        print(f"{PROG}: warning: --duration {duration:g} s is past the end of the path "
              f"({path_s:g} s); the reference holds its end point from there", file=sys.stderr)


def _cmd_paper(args: argparse.Namespace) -> int:
    from cosim.paper import run_paper

    if args.jobs is not None and args.jobs < 1:
        raise _UserError(f"--jobs: must be >= 1, got {args.jobs}")
    results = run_paper(
        Path(args.out_dir),
        jobs=args.jobs or os.cpu_count() or 1,
        quick=args.quick,
        main_only=args.main_only,
        log=lambda msg: print(msg, file=sys.stderr, flush=True),
    )
    print(f"wrote {Path(args.out_dir) / 'table1.md'} and {Path(args.out_dir) / 'table1.csv'}")
    return 0 if all(r["status"] == "completed" for r in results.values()) else 1


def _cmd_replay(args: argparse.Namespace) -> int:
    from cosim.analysis import compute_metrics
    from cosim.recording import read_run

    path = Path(args.recording)
    if not path.is_file():
        raise _UserError(f"recording {str(path)!r} not found")
    live = _live_recorder(args)
    data = read_run(path)
    if data.t.size == 0:
        raise _UserError(f"recording {str(path)!r} holds no samples")
    metrics = compute_metrics(data)
    print(_summary(data, metrics))
    rc = 0
    if live is not None:
        from cosim.live import serve_recording

        stop = threading.Event()
        caught: list[int] = []
        with _stop_on_signals(stop, caught):
            status = serve_recording(path, _Announcing(live), stop=stop, data=data)
        print(f"live view: {status}")
        if status == "interrupted":
            return 128 + (caught[0] if caught else signal.SIGINT)
    if args.plot:
        from cosim.plots import plot_run

        plot_run(data, Path(args.plot))
        print(f"plot: {args.plot}")
    if args.verify:
        from cosim.verify import TOLERANCE, verify_run

        v = verify_run(data)
        ok = v.max_deviation < TOLERANCE
        print(
            f"verify: re-driven {v.n_steps} steps open loop; max deviation of the recorded "
            f"motion {v.max_deviation:.3g} (worst: {v.worst_field}, t = {v.worst_t:.6g} s); "
            f"{'OK' if ok else 'FAILED'} (tolerance {TOLERANCE:g})"
        )
        if v.same_fmu is False:
            print("verify: note: this FMU file differs from the one the run was recorded with")
        rc = 0 if ok else 1
    return rc


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``auv-cosim``; returns the exit status."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except RecordingWriteError as exc:  # a full disk, an I/O error: the run failed
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except (ScenarioError, RecordingError, FMUFileError, LiveViewError, _UserError) as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except FMUError as exc:
        print(f"{PROG}: FMU error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except CosimError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # outside a run (a run itself ends cleanly on SIGINT)
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 128 + signal.SIGINT


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
