"""Studies: one base scenario over a grid of settings and Monte Carlo draws, run on Dask.

A study file (TOML)::

    name = "robustness"
    base = "../scenarios/rectangle_adaptive.toml"   # relative to the study file
    duration = 300.0                 # optional: overrides every run's duration [s]

    [[axis]]                         # grid axes: every combination of their values
    key = "controller.kind"
    values = ["pd", "adaptive"]

    [[axis]]                         # one value sets several keys; scale: times the base value
    name = "damping_scale"           # the column name (default: the key)
    keys = ["plant.parameters.D_0[*]", "plant.parameters.D_U[*]", "plant.parameters.D_Q[*]"]
    scale = true
    values = [0.5, 1.0, 2.0]

    [[vary]]                         # one-at-a-time axes: each varied alone, the others at base
    key = "plant.parameters.r_g.x"
    values = [0.05, 0.1]

    [random]                         # optional Monte Carlo: n seeded draws per point
    n = 20
    seed = 1
    [random.keys]
    "plant.parameters.m" = { uniform = [4000.0, 7000.0] }
    "current.speed_kn" = { normal = [0.5, 0.1] }

Keys are dotted scenario paths (``controller.options.gamma_w``, ``current.speed_kn``,
``trajectory.geometry.side``); under ``plant.parameters.`` and ``plant.variables.`` the rest
is one FMI name (``plant.parameters.r_g.x``), and ``*`` matches any characters of a
parameter name of the base scenario's FMU. A value may be a table (``key = "controller"``,
``values = [{kind = "pd"}, {kind = "adaptive", options = {gamma_w = 1e4}}]``); ``labels``
then names each value in the results. With ``scale = true`` the value multiplies each key's
value in the base scenario (a plant parameter not set there: the FMU's start value).

The runs are the grid (every combination of the ``[[axis]]`` values) times the points of
the ``[[vary]]`` tables (the base point, then each value of each table with the others at
their base) times the draws: G·V·n runs; identical scenarios (e.g. a scale of 1 in a
``[[vary]]`` table) are run once. Draw i of every point uses the same numbers (common random
numbers, ``numpy.random.default_rng(seed)``, keys in file order), so points are compared on
the same vehicles. Every run's scenario is built and validated when the study is loaded.

A run's ``run_id`` is the first 16 hex digits of the SHA-256 of the run's full scenario as
canonical TOML (:func:`cosim.scenario.scenario_to_toml`), with ``plant.fmu`` replaced by the
SHA-256 of the FMU file and the plant parameters equal to the FMU's start values left out:
the same run on another machine or FMU path has the same id, a rebuilt FMU gets new ids.
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cosim.plots import plot_study
from cosim.study.runs import (
    RECORD_CHOICES,
    RunTask,
    dashboard_address,
    dask_client,
    dask_setup,
    run_many,
    run_task,
)
from cosim.study.spec import Axis, Study, StudyError, StudyRun, load_study, run_id_of
from cosim.study.table import (
    METRIC_COLUMNS,
    appender,
    read_rows,
    table_schema,
    write_csv,
    write_parquet,
)

__all__ = [
    "METRIC_COLUMNS",
    "RECORD_CHOICES",
    "Axis",
    "RunTask",
    "Study",
    "StudyError",
    "StudyRun",
    "dask_client",
    "dask_setup",
    "load_study",
    "run_id_of",
    "run_many",
    "run_study",
    "run_task",
]


def run_study(
    study: Study,
    out_dir: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    record: str = "failed",
    progress: Callable[[int, int, int], None] | None = None,
    log: Callable[[str], None] = print,
    client: Any = None,
) -> list[dict[str, Any]]:
    """Run every run of ``study`` not yet in ``out_dir/results.csv``; return all rows.

    Writes ``out_dir/study.toml`` (a copy of the study file), appends one row per run to
    ``out_dir/results.csv`` as it finishes, and writes ``out_dir/results.parquet`` at the
    end (also when interrupted). Recordings go to ``out_dir/runs/<run_id>.mcap``
    (``record``: "none", "failed" or "all").

    Parameters
    ----------
    study : Study
        The loaded study.
    out_dir : Path
        The results folder (created).
    workers, scheduler
        See :func:`dask_client`; ignored if ``client`` is given.
    record : str
        Which recordings to keep.
    progress : callable(done, total, failed), optional
        Called after each run (done counts the runs found in the table too).
    log : callable
        Messages (dashboard address, resume count).
    client : dask.distributed.Client, optional
        Use this client instead of starting one.
    """
    if record not in RECORD_CHOICES:
        raise StudyError(f"--record: must be one of {', '.join(RECORD_CHOICES)}; got {record!r}")
    out_dir.mkdir(parents=True, exist_ok=True)
    copy = out_dir / "study.toml"
    if not copy.exists() or copy.read_text(encoding="utf-8") != study.text:
        shutil.copyfile(study.path, copy)
    schema = table_schema(study.columns, [r.values for r in study.runs])
    csv_path = out_dir / "results.csv"
    try:
        done_rows = read_rows(csv_path, schema)
    except ValueError as exc:
        raise StudyError(str(exc)) from None
    known = {r.run_id for r in study.runs}
    done_rows = [r for r in done_rows if r["run_id"] in known]
    done = {r["run_id"] for r in done_rows}
    # rewrite the table with its complete rows (drops a line torn by a kill)
    write_csv(csv_path, done_rows, schema)
    todo = [r for r in study.runs if r.run_id not in done]
    if done:
        log(f"{len(done)} of {len(study.runs)} runs already in {csv_path}; "
            f"running the other {len(todo)}")
    if todo and record != "none":
        (out_dir / "runs").mkdir(exist_ok=True)
    rows = list(done_rows)
    values = {r.run_id: r.values for r in study.runs}
    total = len(study.runs)
    n_failed = sum(r["status"] != "completed" for r in done_rows)
    tasks = [RunTask(r.run_id, r.scenario, str(out_dir / "runs" / f"{r.run_id}.mcap"), record)
             for r in todo]
    try:
        if progress is not None:
            progress(len(rows), total, n_failed)
        with contextlib.ExitStack() as stack:
            if todo and client is None:
                client = stack.enter_context(dask_client(workers, scheduler))
                dash = dashboard_address(client)
                log(f"Dask: {len(client.scheduler_info().get('workers', {}))} workers; "
                    + (f"dashboard {dash}" if dash else
                       "no dashboard (install bokeh >= 3.1 for one)"))
            with appender(csv_path, schema) as append:
                for row in run_many(tasks, client):
                    full = {**row, **values[row["run_id"]]}
                    append(full)
                    rows.append(full)
                    n_failed += row["status"] != "completed"
                    if progress is not None:
                        progress(len(rows), total, n_failed)
    finally:
        # the CSV is the table of record and the Parquet file its complete rows, so the two
        # agree also when Ctrl-C lands between writing a row and keeping it here
        rows = [r for r in read_rows(csv_path, schema) if r["run_id"] in known]
        order = {r.run_id: i for i, r in enumerate(study.runs)}
        rows.sort(key=lambda r: order[r["run_id"]])
        write_parquet(out_dir / "results.parquet", rows, schema)
    if len(rows) == total and plot_study(study, rows, out_dir / "rms.png"):
        log(f"figure: {out_dir / 'rms.png'}")
    return rows
