"""``auv-cosim``: the command line, a thin layer over :mod:`cosim.run` and friends.

Exit status: 0 success; 1 a run failed (FMU error) or a verification missed its
tolerance; 2 a user error (bad or missing scenario or recording file, unknown key, wrong
type, out-of-range value), reported as one line naming the key; 130 / 143 a run
interrupted by SIGINT / SIGTERM (the recording is complete and says "interrupted").
``sweep`` exits 0 once every run has its row (failed runs are rows too) and 130 on SIGINT
(the rows so far are kept; the same command resumes).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.errors import (
    BadFMUError,
    CosimError,
    FMUError,
    FMUFileError,
    LiveViewError,
    RecordingError,
    RecordingWriteError,
    ScenarioError,
    VerifyError,
)

if TYPE_CHECKING:  # for annotations only; the commands import their modules lazily
    from cosim.analysis import Metrics
    from cosim.live import LiveRecorder
    from cosim.observer import RunInfo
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
  auv-cosim sweep results/robustness/study.toml --out-dir /tmp/robustness --workers 2
  auv-cosim export-fmu --all-platforms --out dist

exit status: 0 ok, 1 run failed or verification missed, 2 bad input,
130/143 interrupted by SIGINT/SIGTERM (the recording is still complete)
"""


class _UserError(Exception):
    """A mistake in the command line's input (exit status 2)."""


def _version() -> str:
    import cosim

    return cosim.__version__


class _ChoicesOf(Sequence[str]):
    """An option's choices, read from the module that defines them when argparse needs them.

    argparse checks a given value and prints the choices in help and errors only (a
    ``metavar`` keeps it from listing them when the option is declared), so
    ``auv-cosim --version`` and ``run`` never import ``cosim.paper`` or ``cosim.study`` for
    them (they pull in the scenario layer and numpy: --version took 0.35 s, not 0.1 s).
    """

    def __init__(self, module: str, name: str) -> None:
        self.module, self.name = module, name

    def _choices(self) -> tuple[str, ...]:
        import importlib

        return tuple(getattr(importlib.import_module(self.module), self.name))

    def __getitem__(self, i: Any) -> Any:
        return self._choices()[i]

    def __len__(self) -> int:
        return len(self._choices())

    def __str__(self) -> str:
        return ", ".join(self._choices())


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
    r.add_argument("--fmu", metavar="FMU",
                   help="plant FMU file (FMI 2.0 or 3.0), or 2.0 / 3.0 for the installed one "
                        "(default 2.0)")
    r.add_argument("--every", metavar="K", type=int, default=1,
                   help="record every K-th sample only (smaller files; --verify needs 1)")
    r.add_argument("--tf-rate", metavar="HZ", type=float, default=None,
                   help="rate of the vehicle's transforms in the file (default 30; 1.5 lets "
                        "Lichtblick's default preload hold a full 2251 s paper run)")
    r.add_argument("--controller", choices=("python", "fmu"), default=None,
                   help="run the controller in Python or as AUVController.fmu with the "
                        "scenario's options (overrides [models] controller)")
    r.add_argument("--mission", choices=("python", "fmu"), default=None,
                   help="run the reference and current in Python or as AUVMission.fmu "
                        "(overrides [models] mission)")
    r.add_argument("--coupling", choices=("gauss-seidel", "jacobi"), default=None,
                   help="when the plant gets tau: at its own step (gauss-seidel) or one step "
                        "later, as libcosim (jacobi); overrides the scenario's coupling")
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
                    help="only the 8 main runs (rounded corners, pd and adaptive) and the 8 "
                         "shortened regression runs: 16 in all")
    pp.add_argument("--record", choices=_ChoicesOf("cosim.paper", "RECORD_CHOICES"),
                    metavar="WHICH", default="all",
                    help="recordings to write, one of %(choices)s: all runs, main (the main "
                    "and sharp-corner tables' runs) or none (default: %(default)s)")
    pp.set_defaults(func=_cmd_paper)

    sw = sub.add_parser(
        "sweep",
        help="run a study (a scenario over a grid of settings and random draws) on Dask",
        epilog="examples:\n  auv-cosim sweep study.toml --out-dir out --workers 2\n"
        "  auv-cosim sweep study.toml --out-dir out --scheduler tcp://host:8786",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sw.add_argument("study", metavar="STUDY.toml", help="study file (TOML)")
    sw.add_argument("--out-dir", metavar="DIR", required=True,
                    help="results folder (the same command again resumes)")
    sw.add_argument("--workers", metavar="N", type=int, default=None,
                    help="worker processes of a local Dask cluster (default: CPU count)")
    sw.add_argument("--scheduler", metavar="ADDRESS",
                    help="submit to a running Dask scheduler, e.g. tcp://host:8786")
    sw.add_argument("--record", choices=_ChoicesOf("cosim.study", "RECORD_CHOICES"),
                    metavar="WHICH", default="failed",
                    help="recordings to keep under DIR/runs, one of %(choices)s "
                    "(default: %(default)s)")
    sw.set_defaults(func=_cmd_sweep)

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
    rp.add_argument("--fmu", metavar="FMU",
                    help="with --verify: the plant FMU to re-drive (a file, or 2.0 / 3.0 for "
                         "the installed one; default: the installed one of the recording's "
                         "FMI version); an FMU a recording names is never loaded by itself")
    _add_live_options(rp, replay=True)
    rp.set_defaults(func=_cmd_replay)

    from cosim import export_fmu, export_ssp

    export_fmu.add_parser(sub)
    export_ssp.add_parser(sub)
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
                   help="interface of the live view (default 127.0.0.1: this machine only; "
                   "0 or :: every interface)")
    p.add_argument("--max-clients", metavar="N", type=int, default=None,
                   help="viewers connected at once (default 8)")
    p.add_argument("--allow-origin", metavar="ORIGIN", action="append", default=[],
                   help="also let browser pages of ORIGIN connect, e.g. "
                   "https://app.foxglove.dev (repeatable; * any; default: this machine's only)")
    p.add_argument("--realtime", metavar="F", type=float, default=None,
                   help=f"with --live: simulated seconds per wall second ({pace})")


def _live_recorder(args: argparse.Namespace) -> LiveRecorder | None:
    """Return the live view the options ask for (None without --live)."""
    if not args.live:
        for opt, given in (("--realtime", args.realtime is not None),
                           ("--port", args.port != 8765), ("--host", args.host != "127.0.0.1"),
                           ("--max-clients", args.max_clients is not None),
                           ("--allow-origin", bool(args.allow_origin))):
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
    if args.max_clients is not None and args.max_clients < 1:
        raise _UserError(f"--max-clients: must be >= 1, got {args.max_clients}")
    return LiveRecorder(host=args.host, port=args.port, realtime=realtime,
                        max_clients=args.max_clients, allow_origins=args.allow_origin)


def _announce(live: LiveRecorder) -> None:
    """Tell the user where to connect (once the server listens)."""
    (url, _), *others = live.urls()
    more = "".join(f"; from {where}: {u}" for u, where in others)
    print(f"live view: {url} (Foxglove or Lichtblick: Open connection, "
          f"Foxglove WebSocket){more}", file=sys.stderr, flush=True)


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


class _StepsBar:
    """A run's progress callback ``(k, n_steps)``: a tqdm bar on stderr; :meth:`close` ends it."""

    def __init__(self, label: str) -> None:
        self.label = label
        self._bar: Any = None

    def __call__(self, k: int, n: int) -> None:
        from tqdm import tqdm

        if self._bar is None:  # drawn once the run's length is known
            self._bar = tqdm(desc=self.label, total=n, unit="step", unit_scale=True,
                             disable=None, file=sys.stderr)
        self._bar.update(k - self._bar.n)
        if k >= n:
            self.close()

    def close(self) -> None:
        """End the bar's line (a run stopped early leaves it open); a second call does nothing."""
        if self._bar is not None:
            self._bar.close()


def _progress_bar(label: str) -> _StepsBar | None:
    """Return a progress bar on stderr, or None when stderr is not a terminal.

    None (tqdm's ``disable=None`` rule, decided before a bar exists) lets the master run
    without a progress callback at all.
    """
    return _StepsBar(label) if sys.stderr.isatty() else None


def _num(x: float, digits: int = 4) -> str:
    """Fixed-point for ordinary sizes, exponent form beyond 1e6 (a diverged run's 1e300)."""
    return f"{x:.{digits}f}" if abs(x) < 1e6 else f"{x:.{digits}g}"


class _RunsProgress:
    """Progress of many runs ``(done, total, failed)``: a tqdm bar on stderr when it is a terminal.

    :meth:`log` prints a line above the bar (or plainly when stderr is not a terminal). A
    resumed study starts the bar at the runs already done, so the rate and the time left
    count the runs of this command only.
    """

    def __init__(self, label: str) -> None:
        self.label = label
        self._bar: Any = None

    def __call__(self, done: int, total: int, failed: int) -> None:
        from tqdm import tqdm

        if self._bar is None:
            self._bar = tqdm(desc=self.label, total=total, initial=done, unit="run",
                             disable=None, file=sys.stderr)
        bar = self._bar
        bar.set_postfix_str(f"{failed} failed", refresh=False)
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    def log(self, msg: str) -> None:
        """Print ``msg`` on stderr above the bar."""
        from tqdm import tqdm

        tqdm.write(msg, file=sys.stderr)


def _check_space(out_dir: Path, n_bytes: int, what: str, fix: str) -> None:
    """Say how much a command will write; refuse if the file system has less free."""
    from cosim.paper import free_bytes

    free = free_bytes(out_dir)
    print(f"{what}: at most about {n_bytes / 1e9:.2f} GB of recordings under {out_dir / 'runs'} "
          f"({free / 1e9:.1f} GB free)", file=sys.stderr, flush=True)
    if n_bytes > free:
        raise _UserError(f"--record: {n_bytes / 1e9:.2f} GB of recordings do not fit in the "
                         f"{free / 1e9:.1f} GB free on {out_dir}; {fix}")


def _duration_s(status: str, metadata: dict, metrics: Metrics) -> float:
    """Return the simulated time of the run: its planned steps when it completed.

    A file written with ``--every K`` holds the samples at multiples of K only, so its last
    sample can lie up to K - 1 steps before the run's end (1549.70 s of a 1549.77 s run).
    """
    run = metadata.get("run", {})
    if status == "completed":
        try:
            return float(int(run["n_steps"]) * float(run["dt"]))
        except (KeyError, TypeError, ValueError):
            pass
    return metrics.duration_s


def _fmu_line(metadata: dict) -> str:
    """``fmu: PATH (FMI 2.0)`` from the run's ``fmu`` metadata (a recording's: for reading only)."""
    fmu = metadata.get("fmu", {})
    where = fmu.get("path") or fmu.get("file") or "?"
    return f"fmu: {where} (FMI {fmu.get('fmi_version', '?')})"


def _summary(name: str, status: str, message: str, metrics: Metrics, metadata: dict) -> str:
    m = metrics
    lines = [
        f"run: {name}",
        f"status: {status}" + (f" ({_one_line(message)})" if message else ""),
        _fmu_line(metadata),
        f"duration: {_num(_duration_s(status, metadata, m), 2)} s, samples: {m.n_samples}",
        f"position error: RMS {_num(m.rms_m)} m, max {_num(m.max_m)} m, "
        f"min {_num(m.min_m)} m (t >= {m.min_from_s:g} s)",
    ]
    if m.final_rules:
        lines.append(f"FNN rules at the end: {m.final_rules}")
    return "\n".join(lines)


# -- commands ----------------------------------------------------------------------------


def _cmd_run(args: argparse.Namespace) -> int:
    from cosim.plant_spec import check_with_fmu
    from cosim.run import run_scenario
    from cosim.scenario import load_scenario

    if args.duration is not None:
        from cosim.checks import real

        real("--duration", args.duration, lo=0.0, lo_open=True, hi=1e6)
    if args.fmu is not None and args.fmu not in ("2.0", "3.0") and not Path(args.fmu).is_file():
        raise _UserError(f"--fmu: {args.fmu!r} is neither 2.0, 3.0 nor an existing FMU file")
    # the override is part of the scenario, so its run-size check sees the run that will happen
    scenario = load_scenario(args.scenario, duration=args.duration)
    scenario = _with_models(scenario, args.controller, args.mission, args.coupling)
    check_with_fmu(scenario.plant, args.fmu)  # the FMU's own rules, before anything runs
    _warn_unchecked_h_bound(scenario)
    if args.duration is not None:
        _warn_past_path_end(scenario, args.duration)
    if args.every < 1:
        raise _UserError(f"--every: must be >= 1, got {args.every}")
    if args.tf_rate is not None and not (math.isfinite(args.tf_rate) and 0 < args.tf_rate <= 1e4):
        raise _UserError(f"--tf-rate: must be a number in (0, 10000] Hz, got {args.tf_rate:g}")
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
                fmu=args.fmu,
                duration=args.duration,
                stop=stop,
                progress=bar,
                record_every=args.every,
                tf_rate_hz=args.tf_rate,
                keep="metrics",  # the summary needs no rows in memory
            )
    finally:
        if bar is not None:
            bar.close()
    print(_summary(scenario.name, result.status, result.message, result.metrics,
                   result.metadata))
    if result.path is not None:
        print(f"recording: {result.path}")
    if result.status == "failed":
        print(f"{PROG}: run failed: {_one_line(result.message)}", file=sys.stderr)
        return 1
    if result.status == "interrupted":
        return 128 + (caught[0] if caught else signal.SIGINT)
    return 0


def _with_models(scenario: Scenario, controller: str | None, mission: str | None,
                 coupling: str | None) -> Scenario:
    """Return the scenario with the run's --controller, --mission and --coupling applied."""
    import dataclasses

    models = scenario.models
    if controller is not None or mission is not None:
        models = dataclasses.replace(models, controller=controller or models.controller,
                                     mission=mission or models.mission)
    if models == scenario.models and coupling is None:
        return scenario
    return scenario.replace(models=models, coupling=coupling or scenario.coupling)


class _Announcing:
    """Wraps the live view so that the address is printed once the server listens."""

    def __init__(self, live: LiveRecorder) -> None:
        self.live = live
        self.sample, self.event, self.finish = live.sample, live.event, live.finish

    def start(self, info: RunInfo) -> None:
        self.live.start(info)
        _announce(self.live)


def _warn_unchecked_h_bound(scenario: Scenario) -> None:
    """Warn when the plant has no mass-matrix parameters for the step-size bound."""
    from cosim.plant_spec import mass_parameters_lacking

    lacking = mass_parameters_lacking(scenario.plant.path, scenario.plant.variables)
    if lacking:
        more = f", ... ({len(lacking)} in all)" if len(lacking) > 3 else ""
        print(f"{PROG}: warning: h = {scenario.h:g} s was not checked against the controller's "
              f"stability bound: {scenario.plant.path.name} has no Real parameters "
              f"{', '.join(lacking[:3])}{more} (map them in [plant.variables])",
              file=sys.stderr)


def _warn_past_path_end(scenario: Scenario, duration: float) -> None:
    """Warn when --duration runs past the end of the reference path."""
    path_s = float(scenario.trajectory.build().duration)
    if duration > path_s:
        print(f"{PROG}: warning: --duration {duration:g} s is past the end of the path "
              f"({path_s:g} s); the reference holds its end point from there", file=sys.stderr)


def _cmd_paper(args: argparse.Namespace) -> int:
    from cosim.paper import paper_tasks, recorded_samples, run_paper
    from cosim.plant_spec import check_with_fmu
    from cosim.recording.size import estimated_bytes
    from cosim.study import make_out_dir

    if args.jobs is not None and args.jobs < 1:
        raise _UserError(f"--jobs: must be >= 1, got {args.jobs}")
    out_dir = Path(args.out_dir)
    make_out_dir(out_dir)
    _, _, _, tasks = paper_tasks(out_dir, quick=args.quick, main_only=args.main_only,
                                 record=args.record)
    for task in tasks:  # every run's parameters, asked of the FMU before the first starts
        check_with_fmu(task.scenario.plant)
    print(f"paper: {len(tasks)} runs", file=sys.stderr, flush=True)
    if args.record != "none":
        _check_space(out_dir, estimated_bytes(recorded_samples(tasks)), "paper",
                     "free some space or use --record main or --record none")
    bar = _RunsProgress("paper")
    results = run_paper(
        out_dir,
        jobs=args.jobs or os.cpu_count() or 1,
        quick=args.quick,
        main_only=args.main_only,
        record=args.record,
        log=bar.log,
        progress=bar,
    )
    print(f"tables: {out_dir / 'table1.md'}, {out_dir / 'table1.csv'}"
          + ("" if args.main_only else f", {out_dir / 'sensitivity.md'}")
          + f", {out_dir / 'regression.json'}")
    print(f"figures: {out_dir}/fig_*.png, {out_dir / 'rules.png'}")
    if args.record != "none":
        print(f"recordings: {out_dir / 'runs'}/*.mcap")
    return 0 if all(r["status"] == "completed" for r in results.values()) else 1


def _values_text(values: dict) -> str:
    """``mass=7000, current=0.5``: a study run's swept values, for a message."""
    return ", ".join(f"{k}={v}" for k, v in values.items())


def _cmd_sweep(args: argparse.Namespace) -> int:
    from cosim.plant_spec import check_with_fmu
    from cosim.recording.size import estimated_bytes
    from cosim.study import load_study, make_out_dir, run_study

    if args.workers is not None and args.workers < 1:
        raise _UserError(f"--workers: must be >= 1, got {args.workers}")
    study = load_study(args.study)
    out_dir = Path(args.out_dir)
    make_out_dir(out_dir)
    for run in study.runs:  # every run's parameters, asked of the FMU before the first starts
        try:
            check_with_fmu(run.scenario.plant)
        except ScenarioError as exc:
            raise ScenarioError(f"run {run.run_id} ({_values_text(run.values)}): {exc}") from None
    print(f"study {study.name}: {len(study.runs)} runs -> {out_dir}", file=sys.stderr, flush=True)
    if args.record == "all":
        n = sum(r.scenario.n_samples for r in study.runs)
        _check_space(out_dir, estimated_bytes(n), "sweep", "use --record failed or none")
    bar = _RunsProgress(study.name)
    try:
        rows = run_study(study, out_dir, workers=args.workers, scheduler=args.scheduler,
                         record=args.record, progress=bar, log=bar.log)
    except KeyboardInterrupt:
        print(f"\n{PROG}: interrupted; the runs done are in {out_dir / 'results.csv'}; "
              "the same command resumes", file=sys.stderr)
        return 128 + signal.SIGINT
    failed = [r for r in rows if r["status"] != "completed"]
    print(f"{len(rows)} runs: {len(rows) - len(failed)} completed, {len(failed)} failed")
    print(f"table: {out_dir / 'results.parquet'}, {out_dir / 'results.csv'}")
    if args.record != "none" and any((out_dir / "runs").glob("*.mcap")):
        print(f"recordings: {out_dir / 'runs'}")
    return 0



def _cmd_replay(args: argparse.Namespace) -> int:
    from cosim.analysis import compute_metrics
    from cosim.recording import read_run

    path = Path(args.recording)
    if args.plot:
        _check_plot_path(Path(args.plot))
    if args.fmu is not None and not args.verify:
        raise _UserError("--fmu needs --verify")
    if args.fmu is not None and args.fmu not in ("2.0", "3.0") and not Path(args.fmu).is_file():
        raise _UserError(f"--fmu: {args.fmu!r} is neither 2.0, 3.0 nor an existing FMU file")
    live = _live_recorder(args)
    data = read_run(path)
    if data.t.size == 0:
        why = f" ({_one_line(data.message)})" if data.message else ""
        raise _UserError(f"recording {str(path)!r} holds no samples{why}")
    metrics = compute_metrics(data)
    name = data.metadata.get("scenario", {}).get("name", "?")
    print(_summary(name, data.status, data.message, metrics, data.metadata))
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

        v = verify_run(data, args.fmu)
        ok = v.max_deviation < TOLERANCE
        where = (f"worst: {v.worst_field}, t = {v.worst_t:.6g} s" if v.max_deviation != 0.0
                 else "every field of every sample equal")
        print(
            f"verify: re-driven {v.n_steps} steps open loop; max deviation of the recorded "
            f"motion {v.max_deviation:.3g} ({where}); "
            f"{'OK' if ok else 'FAILED'} (tolerance {TOLERANCE:g})"
        )
        if v.same_fmu is False:
            print("verify: note: this FMU file differs from the one the run was recorded with")
        rc = 0 if ok else 1
    return rc


def _check_plot_path(png: Path) -> None:
    """Refuse a --plot file matplotlib cannot write (its type, a folder that is a file)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    types = FigureCanvasAgg(Figure()).get_supported_filetypes()
    kind = png.suffix.lower().lstrip(".")
    if kind not in types:
        raise _UserError(f"--plot: {str(png)!r} is not a figure file matplotlib writes "
                         f"(the name must end in one of .{', .'.join(sorted(types))})")
    for parent in png.parents:
        if parent.exists():
            if not parent.is_dir():
                raise _UserError(f"--plot: {str(png)!r}: {str(parent)!r} is a file, not a folder")
            break


class _PipeSafe:
    """A text stream (stdout, stderr) that outlives its reader: ``paper ... | head -3``.

    A study's files are written before the command says where they are, and its progress
    and log lines go to stderr while it runs, so a pipe whose reader went away must not end
    it: on the first BrokenPipeError the stream's descriptor is pointed at the null device
    and the command carries on to its usual exit status (what it would have printed is lost,
    the files are not).
    """

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return int(self._stream.write(text))
        except BrokenPipeError:
            self._reader_gone()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._reader_gone()

    def _reader_gone(self) -> None:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, self._stream.fileno())
        finally:
            os.close(devnull)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


@contextlib.contextmanager
def _pipe_safe_output() -> Iterator[None]:
    old = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _PipeSafe(sys.stdout), _PipeSafe(sys.stderr)
    try:
        yield
    finally:
        sys.stdout, sys.stderr = old


#: The commands that run many runs and write tables (their output survives a closed pipe).
_TABLE_COMMANDS = ("paper", "sweep")

#: The commands that step controllers (and so compile their kernels or not: controllers.jit).
_RUNS_CONTROLLERS = ("run", "paper", "sweep")


def _check_jit_mode() -> None:
    """Refuse a bad AUV_COSIM_JIT before anything runs (it would fail every run's first step)."""
    from controllers import jit

    try:
        jit.mode()
    except ValueError as exc:
        raise _UserError(str(exc)) from None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``auv-cosim``; returns the exit status."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    if threading.current_thread() is threading.main_thread():
        # Ctrl-C ends every command the same way (KeyboardInterrupt, exit 130; a run stops
        # cleanly through its own handler), also when the process inherited SIGINT ignored,
        # as a background job of a non-interactive shell does
        signal.signal(signal.SIGINT, signal.default_int_handler)
    with _pipe_safe_output() if args.command in _TABLE_COMMANDS else contextlib.nullcontext():
        return _dispatch(args)


def _dispatch(args: argparse.Namespace) -> int:
    """Run the command; map its errors to one line on stderr and the exit status."""
    try:
        if args.command in _RUNS_CONTROLLERS:
            _check_jit_mode()
        return int(args.func(args))
    except RecordingWriteError as exc:  # a full disk, an I/O error: the run failed
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except (ScenarioError, RecordingError, FMUFileError, BadFMUError, LiveViewError, VerifyError,
            _UserError) as exc:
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


def _one_line(exc: BaseException | str) -> str:
    return " ".join(str(exc).split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
