"""The runs of a study: one in this process (:func:`run_task`), many on a Dask cluster.

A :class:`RunTask` is what a worker gets: a run's id, its scenario and what to keep (its
recording, decimated data for figures). :func:`run_task` returns the run's result row;
:func:`run_many` runs tasks one after the other or as Dask tasks and yields the rows as they
finish; :func:`dask_client` starts a LocalCluster or connects to a scheduler.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.errors import CosimError
from cosim.scenario import Scenario
from cosim.study.spec import StudyError

__all__ = [
    "ALLOWED_FAILURES",
    "RECORD_CHOICES",
    "RunTask",
    "dashboard_address",
    "dask_client",
    "dask_setup",
    "run_many",
    "run_task",
]

#: Which recordings a study keeps (``auv-cosim sweep --record``).
RECORD_CHOICES = ("none", "failed", "all")

#: How often a LocalCluster runs a task again after its worker process died (then: a
#: "failed" row); a running scheduler (``--scheduler``) applies its own setting.
ALLOWED_FAILURES = 3

#: Test-only hook: if this environment variable names a file that does not exist, the first
#: run task that sees it creates the file and kills its own worker process (os._exit), so
#: the tests can check that Dask reruns the task elsewhere. Not for use outside the tests.
_TEST_KILL_ONCE_ENV = "AUV_COSIM_TEST_KILL_WORKER_ONCE"


@dataclass(frozen=True)
class RunTask:
    """One run to do: its id, scenario, recording and what to return.

    Attributes
    ----------
    run_id : str
        The run's name in the results.
    scenario : Scenario
    out : str or None
        Where the MCAP recording goes, if any.
    record : str
        "all" (keep the recording), "failed" (keep it only if the run did not complete) or
        "none" (write none).
    keep_every : int or None
        Return the run's data with every ``keep_every``-th sample (for figures); None: none.
    """

    run_id: str
    scenario: Scenario
    out: str | None = None
    record: str = "all"
    keep_every: int | None = None


def _metrics_row(task: RunTask, status: str, message: str, metrics: Mapping[str, Any] | None,
                 wall_s: float) -> dict[str, Any]:
    m = dict(metrics) if metrics else {
        "rms_m": math.nan, "max_m": math.nan, "min_m": math.nan, "min_from_s": math.nan,
        "duration_s": 0.0, "n_samples": 0, "final_rules": 0}
    return {
        "run_id": task.run_id,
        "status": status,
        "rms_m": float(m.get("rms_m", math.nan)),
        "max_m": float(m.get("max_m", math.nan)),
        "min_m": float(m.get("min_m", math.nan)),
        "final_rules": int(m.get("final_rules", 0)),
        "wall_s": float(wall_s),
        "message": message,
        "metrics": dict(m),
        "data": None,
    }


def _test_kill_hook() -> None:
    marker = os.environ.get(_TEST_KILL_ONCE_ENV)
    if not marker:
        return
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    os.close(fd)
    os._exit(1)


def run_task(task: RunTask) -> dict[str, Any]:
    """Run one task in this process (one FMU instance of its own); return its result row.

    The row holds ``run_id``, ``status`` ("completed", "failed" or "interrupted"),
    ``rms_m``, ``max_m``, ``min_m``, ``final_rules``, ``wall_s``, ``message``, the full
    ``metrics`` dict and ``data`` (decimated, if asked for). A run the FMU or the controller
    ends is a "failed" row with the message, never an exception.
    """
    from cosim.run import run_scenario

    _test_kill_hook()
    t_wall = time.perf_counter()
    out: Path | None = None
    if task.out is not None and task.record != "none":
        out = Path(task.out if task.record == "all" else task.out + ".part")
    try:
        # no rows in memory unless a figure wants some: the metrics are computed as it runs
        res = run_scenario(task.scenario, out=out, keep=task.keep_every or "metrics")
    except CosimError as exc:
        row = _metrics_row(task, "failed", " ".join(str(exc).split()), None,
                           time.perf_counter() - t_wall)
        if out is not None:
            with contextlib.suppress(OSError):
                out.unlink()
        return row
    row = _metrics_row(task, res.status, res.message, res.metrics.as_dict(),
                       time.perf_counter() - t_wall)
    if task.keep_every is not None:
        row["data"] = res.data
    if out is not None and task.record == "failed" and task.out is not None:
        if res.status == "completed":
            out.unlink()
        else:
            out.replace(task.out)
    return row


# -- many runs: in this process or on a Dask cluster ---------------------------------------


def _quiet_dask_logging() -> None:
    import logging

    for name in ("distributed", "distributed.nanny", "distributed.scheduler",
                 "distributed.worker", "distributed.core", "tornado", "bokeh"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def dask_setup(worker: Any) -> None:
    """Dask preload hook of the LocalCluster's workers: they ignore SIGINT.

    A Ctrl-C at the terminal reaches every process of the group; the command itself stops
    the study (rows so far kept) and closes the cluster, so the workers need not react.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """Yield a ``dask.distributed.Client``: a new LocalCluster, or an existing scheduler.

    Parameters
    ----------
    workers : int, optional
        Worker processes of the LocalCluster (one thread each); default: the CPU count.
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``) whose workers have this package
        installed; then ``workers`` is ignored.

    A worker that dies mid-run has its task rescheduled on another worker by Dask (up to
    ``distributed.scheduler.allowed-failures`` = 3 deaths per task).
    """
    import logging

    import dask
    from distributed import Client, LocalCluster

    _quiet_dask_logging()
    # the workers' statistical profiler samples every thread's stack each 10 ms, which costs
    # the runs' thread its GIL: off (the dashboard then lacks its profile page)
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                          "distributed.worker.profile.enabled": False,
                          "distributed.admin.system-monitor.gil.enabled": False}):
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise StudyError(f"--scheduler: cannot reach {scheduler!r}: {exc}") from None
            with client:
                yield client
            return
        n = workers or os.cpu_count() or 1
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=":0", preload=["cosim.study"],
                          silence_logs=logging.CRITICAL) as cluster:
            with Client(cluster) as client:
                yield client


def dashboard_address(client: Any) -> str | None:
    """Return the Dask dashboard address of ``client``, or None if it serves none."""
    import importlib.util

    if importlib.util.find_spec("bokeh") is None:  # the page would only say "install bokeh"
        return None
    try:
        info = client.scheduler_info()
        if "dashboard" not in info.get("services", {}):
            return None
        return str(client.dashboard_link)
    except Exception:  # noqa: BLE001 - the dashboard is a nicety
        return None


def run_many(tasks: Iterable[RunTask], client: Any = None,
             log: Callable[[str], None] | None = None) -> Iterator[dict[str, Any]]:
    """Run tasks and yield their result rows as they finish.

    With ``client`` None the tasks run one after the other in this process; with a Dask
    client each is a task on its cluster, submitted longest first (``scenario.n_steps``).
    A task whose worker process dies is run again on
    another worker, up to :data:`ALLOWED_FAILURES` times, each retry announced on ``log`` in
    one line naming the run (from the scheduler's ``remove-worker`` events); after that it is
    a "failed" row saying so.
    """
    if client is None:
        for t in tasks:
            yield run_task(t)
        return
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    pending = {}
    # longest first: Dask hands tasks out in the order they were submitted, so the runs
    # still going when the queue runs dry are the short ones and the workers finish close
    # together (a long run started last would leave the other workers idle until it ends)
    for t in sorted(tasks, key=lambda t: -t.scenario.n_steps):
        fut = client.submit(run_task, t, pure=False, key=f"run-{t.run_id}-{os.urandom(4).hex()}")
        pending[fut.key] = (fut, t)
    deaths: dict[str, int] = {}

    def on_event(event: tuple[float, Any]) -> None:
        msg = event[1]
        if (not isinstance(msg, dict) or msg.get("action") != "remove-worker"
                or msg.get("expected")):
            return
        for key in msg.get("processing-tasks", ()):
            entry = pending.get(key)
            if entry is None or log is None:
                continue
            n = deaths[key] = deaths.get(key, 0) + 1
            if n <= ALLOWED_FAILURES:
                log(f"run {entry[1].run_id}: the worker process it was on died "
                    f"({msg.get('worker', 'a worker')}); running it again on another worker "
                    f"(retry {n} of {ALLOWED_FAILURES})")

    client.subscribe_topic("all", on_event)
    try:
        for fut in as_completed([f for f, _ in pending.values()]):
            _, task = pending.pop(fut.key)
            try:
                row = fut.result()
            except KilledWorker:
                row = _metrics_row(task, "failed", "the worker process it was on died "
                                   f"{ALLOWED_FAILURES + 1} times", None, math.nan)
            except Exception as exc:  # noqa: BLE001 - the row carries the error
                row = _metrics_row(task, "failed", f"{type(exc).__name__}: "
                                   f"{' '.join(str(exc).split())}", None, math.nan)
            fut.release()
            yield row
    finally:
        for fut, _ in pending.values():
            fut.cancel()
        with contextlib.suppress(Exception):
            client.unsubscribe_topic("all")
