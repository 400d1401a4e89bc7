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

``base`` may also be the scenario itself, as a table (``[base]``, ``[base.trajectory]``, ...;
a relative ``plant.fmu`` in it is relative to the study file): the copy a results folder
keeps is written so (:func:`cosim.study.spec.study_copy_text`).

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
canonical TOML (:func:`cosim.scenario.scenario_to_toml`), with ``plant.fmu`` replaced by what
determines the FMU's numbers (:func:`cosim.study.spec.fmu_identity`: the GUID or
instantiation token and the model version of its model description) and the plant
parameters equal to the FMU's start values left out: the same run on another machine, FMU
path or rebuild of the same model has the same id; a changed model (a new model version)
gets new ids.

A results folder is one study's: ``DIR/study.toml`` is the study with its base scenario
embedded (it reruns from anywhere), rows are checked against their run ids on resume, and a
second command on the same folder is refused while the first holds its lock
(:func:`run_study`).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from cosim.errors import CosimError
from cosim.files import (
    LockedError,
    atomic_path,
    check_writable_file,
    exclusive_lock,
    read_bounded,
    write_atomic,
)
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
from cosim.study.spec import (
    MAX_STUDY_BYTES,
    RESERVED_COLUMNS,
    Axis,
    Study,
    StudyError,
    StudyRun,
    load_study,
    run_id_of,
    study_copy_text,
)
from cosim.study.table import (
    METRIC_COLUMNS,
    TableError,
    appender,
    expected_cell,
    read_rows,
    read_table,
    table_schema,
    write_csv,
    write_parquet,
)

__all__ = [
    "LOCK_NAME",
    "MAX_STUDY_BYTES",
    "METRIC_COLUMNS",
    "RECORD_CHOICES",
    "RESERVED_COLUMNS",
    "Axis",
    "RunTask",
    "Study",
    "StudyError",
    "StudyRun",
    "StudyWriteError",
    "check_copy",
    "dask_client",
    "dask_setup",
    "expected_cell",
    "folder_lock",
    "load_study",
    "make_out_dir",
    "resumable_rows",
    "run_id_of",
    "run_many",
    "run_study",
    "run_task",
    "table_schema",
]


class StudyWriteError(CosimError):
    """A study's own file could not be written (a full disk, an I/O error): exit 1.

    The rows written so far stay in ``results.csv``; the same command resumes.
    """


#: The lock file that keeps a second ``sweep`` or ``paper`` out of a results folder in use.
LOCK_NAME = ".auv-cosim.lock"


@contextlib.contextmanager
def folder_lock(out_dir: Path) -> Iterator[None]:
    """Hold the results folder's lock (:data:`LOCK_NAME`); a second holder is a StudyError."""
    try:
        lock = exclusive_lock(out_dir / LOCK_NAME)
        lock.__enter__()
    except LockedError as exc:
        raise StudyError(f"--out-dir: {out_dir} is in use by another auv-cosim sweep or paper "
                         f"({exc}); wait for it to finish or use another --out-dir") from None
    except OSError as exc:
        raise StudyError(f"--out-dir: cannot lock {out_dir}: {exc.strerror or exc}") from None
    try:
        yield
    finally:
        lock.__exit__(None, None, None)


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

    Holds a lock on ``out_dir`` (a second study into the same folder is refused), checks the
    rows already there (:func:`resumable_rows`) and the copy of the study
    (:func:`check_copy`), writes ``out_dir/study.toml`` (the study with its base scenario
    embedded, :func:`study_copy_text`), appends one row per run to ``out_dir/results.csv`` as
    it finishes, and writes ``out_dir/results.parquet`` at the end (also when interrupted).
    Every file it rewrites is written under a temporary name and renamed into place.
    Recordings go to ``out_dir/runs/<run_id>.mcap`` (``record``: "none", "failed" or "all").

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
        Messages (dashboard address, resume count, retries).
    client : dask.distributed.Client, optional
        Use this client instead of starting one.

    Raises
    ------
    StudyError
        Bad input: the folder is in use, is a file, holds another study or a damaged table.
    StudyWriteError
        A file of the study could not be written.
    """
    if record not in RECORD_CHOICES:
        raise StudyError(f"--record: must be one of {', '.join(RECORD_CHOICES)}; got {record!r}")
    make_out_dir(out_dir)
    with folder_lock(out_dir):
        return _run_locked(study, out_dir, workers=workers, scheduler=scheduler,
                           record=record, progress=progress, log=log, client=client)


def make_out_dir(out_dir: Path, key: str = "--out-dir") -> None:
    """Create the results folder; a path through an existing file is a StudyError."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise StudyError(f"{key}: {out_dir} exists and is not a folder") from None
    except NotADirectoryError:
        raise StudyError(f"{key}: {out_dir} runs through a file that is not a folder") from None
    except OSError as exc:
        raise StudyError(f"{key}: cannot create {out_dir}: {exc.strerror or exc}") from None


def _run_locked(study: Study, out_dir: Path, *, workers: int | None, scheduler: str | None,
                record: str, progress: Callable[[int, int, int], None] | None,
                log: Callable[[str], None], client: Any) -> list[dict[str, Any]]:
    copy_text = check_copy(study, out_dir)
    schema = table_schema(study.columns, [r.values for r in study.runs])
    csv_path = out_dir / "results.csv"
    done_rows = resumable_rows(study, csv_path, schema, log)
    done = {r["run_id"] for r in done_rows}
    known = {r.run_id for r in study.runs}
    with _writing(out_dir):
        if copy_text is not None:
            write_atomic(out_dir / "study.toml", copy_text)
        # rewrite the table with its complete rows (drops a line torn by a kill)
        write_csv(csv_path, done_rows, schema)
    todo = [r for r in study.runs if r.run_id not in done]
    if done:
        log(f"{len(done)} of {len(study.runs)} runs already in {csv_path}; "
            f"running the other {len(todo)}")
    if todo and record != "none":
        with _writing(out_dir):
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
            with _writing(out_dir), appender(csv_path, schema) as append:
                for row in run_many(tasks, client, log=log):
                    full = {**row, **values[row["run_id"]]}
                    append(full)
                    rows.append(full)
                    n_failed += row["status"] != "completed"
                    if progress is not None:
                        progress(len(rows), total, n_failed)
    finally:
        # the CSV is the table of record and the Parquet file its complete rows, so the two
        # agree also when Ctrl-C lands between writing a row and keeping it here
        with _writing(out_dir):
            try:
                rows = [r for r in read_rows(csv_path, schema) if r["run_id"] in known]
            except TableError as exc:
                raise StudyWriteError(str(exc)) from None
            order = {r.run_id: i for i, r in enumerate(study.runs)}
            rows.sort(key=lambda r: order[r["run_id"]])
            write_parquet(out_dir / "results.parquet", rows, schema)
    if len(rows) == total:
        with _writing(out_dir), atomic_path(out_dir / "rms.png") as tmp:
            drawn = plot_study(study, rows, tmp)
        if drawn:
            log(f"figure: {out_dir / 'rms.png'}")
    return rows


@contextlib.contextmanager
def _writing(out_dir: Path) -> Iterator[None]:
    """Turn an OSError of writing the study's files into a one-line StudyWriteError."""
    try:
        yield
    except OSError as exc:
        name = getattr(exc, "filename", None)
        what = f"{name}: " if name else ""
        raise StudyWriteError(f"cannot write the study's files in {out_dir}: {what}"
                              f"{exc.strerror or exc}; the rows written so far are in "
                              f"{out_dir / 'results.csv'} and the same command resumes") from None


def check_copy(study: Study, out_dir: Path) -> str | None:
    """Return the text to write as ``out_dir/study.toml``, or None to leave it.

    None when the folder's copy is the study file itself (``sweep DIR/study.toml --out-dir
    DIR``) or already reads the same. An existing copy of another study (other columns or
    other runs) is never overwritten: StudyError, saying how to keep both.
    """
    copy = out_dir / "study.toml"
    if copy.exists() and copy.resolve() == study.path.resolve():
        return None
    text = study_copy_text(study)
    if not copy.exists():
        return text
    try:
        check_writable_file(copy)
        old = read_bounded(copy, MAX_STUDY_BYTES).decode("utf-8", "replace")
    except (OSError, ValueError) as exc:
        raise StudyError(f"--out-dir: {copy}: {exc}; move it away or use another "
                         "--out-dir") from None
    if old == text:
        return None
    if old == study.text:  # a verbatim copy of this very file (as earlier versions kept)
        return text
    why = _other_study(copy, study)
    if why:
        raise StudyError(f"--out-dir: {out_dir} holds the results of another study ({copy}: "
                         f"{why}); to keep both, use another --out-dir, or move its "
                         "results.csv and study.toml away first")
    return text


def _other_study(copy: Path, study: Study) -> str:
    """'' if the study file ``copy`` has the columns and runs of ``study``, else how it differs."""
    try:
        old = load_study(copy)
    except StudyError as exc:
        return f"not readable as this study: {exc}"
    if old.columns != study.columns:
        return f"columns {', '.join(old.columns)}, here {', '.join(study.columns)}"
    a, b = {r.run_id for r in old.runs}, {r.run_id for r in study.runs}
    if a != b:
        return f"{len(a)} runs, here {len(b)}, {len(a & b)} in common"
    return ""


def resumable_rows(study: Study, csv_path: Path, schema: Any,
                   log: Callable[[str], None]) -> list[dict[str, Any]]:
    """Return the rows of ``csv_path`` that are results of ``study`` (kept as they are).

    Each row's swept values are checked against the run its ``run_id`` names. Refused with a
    StudyError naming the line: a damaged table (:func:`read_table`), a ``run_id`` twice, a
    swept value that is not its run's (an edited row), a row of a run this study does not
    have (another study, or this one changed: a study's rows are never deleted). A row of
    status ``interrupted`` is no result: its run is done again (one line says so).
    """
    try:
        table = read_table(csv_path, schema)
    except TableError as exc:
        raise StudyError(str(exc)) from None
    runs = {r.run_id: r for r in study.runs}
    types = {f.name: f.type for f in schema}
    foreign = [(line, row["run_id"]) for line, row in table if row["run_id"] not in runs]
    if foreign:
        line, rid = foreign[0]
        raise StudyError(
            f"{csv_path} line {line}: run {rid[:40]!r} is not a run of this study "
            f"({len(foreign)} of {len(table)} rows are not): the folder holds the results of "
            "another study, or of an earlier version of this one; to keep both, use another "
            f"--out-dir, or move {csv_path.name} (and study.toml) away first")
    first: dict[str, int] = {}
    keep = []
    for line, row in table:
        rid = row["run_id"]
        if rid in first:
            raise StudyError(f"{csv_path} line {line}: run {rid} again (first at line "
                             f"{first[rid]}); delete one of the two rows")
        first[rid] = line
        for c in study.columns:
            want = expected_cell(runs[rid].values.get(c), types[c])
            if not _same_cell(row.get(c), want):
                raise StudyError(
                    f"{csv_path} line {line}: run {rid} has {c} = {want!r}, the row says "
                    f"{row.get(c)!r} (edited?); fix the value or delete the row (its run is "
                    "then done again)")
        if row["status"] == "interrupted":
            log(f"{csv_path} line {line}: run {rid} was interrupted; running it again")
            continue
        keep.append(row)
    return keep


def _same_cell(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return isinstance(a, bool) == isinstance(b, bool) and bool(a == b)
