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
import csv
import hashlib
import itertools
import json
import math
import os
import re
import shutil
import time
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import CosimError, ScenarioError
from cosim.model_description import fmu_variables
from cosim.scenario import Scenario, scenario_from_dict, toml_text

__all__ = [
    "METRIC_COLUMNS",
    "RECORD_CHOICES",
    "Axis",
    "RunTask",
    "Study",
    "StudyError",
    "StudyRun",
    "dask_client",
    "load_study",
    "run_id_of",
    "run_many",
    "run_study",
    "run_task",
]

RECORD_CHOICES = ("none", "failed", "all")
#: Columns after the swept ones, in this order.
METRIC_COLUMNS = ("status", "rms_m", "max_m", "min_m", "final_rules", "wall_s", "message")
_STUDY_KEYS = ("name", "base", "duration", "axis", "vary", "random")
_AXIS_KEYS = ("key", "keys", "values", "scale", "name", "labels")
_RANDOM_KEYS = ("n", "seed", "keys")
_DISTRIBUTIONS = ("uniform", "normal")
_MAX_RUNS = 100_000

#: Test-only hook: if this environment variable names a file that does not exist, the first
#: run task that sees it creates the file and kills its own worker process (os._exit), so
#: the tests can check that Dask reruns the task elsewhere. Not for use outside the tests.
_TEST_KILL_ONCE_ENV = "AUV_COSIM_TEST_KILL_WORKER_ONCE"


class StudyError(ScenarioError):
    """A study file is invalid; the message names the study key (and the scenario key)."""


# -- the study file ------------------------------------------------------------------------


@dataclass(frozen=True)
class Axis:
    """One ``[[axis]]`` or ``[[vary]]`` table.

    Attributes
    ----------
    name : str
        Column of the results table.
    keys : tuple of str
        Scenario keys the value sets (wildcards expanded).
    values : tuple
        The values (numbers, strings, booleans or tables).
    labels : tuple of str
        What the results table shows for each value.
    scale : bool
        The value multiplies each key's base value.
    """

    name: str
    keys: tuple[str, ...]
    values: tuple[Any, ...]
    labels: tuple[Any, ...]
    scale: bool = False


@dataclass(frozen=True)
class StudyRun:
    """One run of a study: its id, the swept values (column -> value) and its scenario."""

    run_id: str
    values: dict[str, Any]
    scenario: Scenario


@dataclass(frozen=True)
class Study:
    """A loaded and validated study (see the module docstring)."""

    name: str
    path: Path
    text: str
    base: Scenario
    columns: tuple[str, ...]
    runs: tuple[StudyRun, ...] = field(repr=False)
    #: the [[vary]] columns and their values at the base point
    vary_base: dict[str, Any] = field(default_factory=dict)


def _split_key(key: str) -> list[str]:
    for prefix in ("plant.parameters.", "plant.variables."):
        if key.startswith(prefix) and len(key) > len(prefix):
            return [*prefix.rstrip(".").split("."), key[len(prefix):]]
    parts = key.split(".")
    if not key or any(not p for p in parts):
        raise ValueError("not a dotted scenario key")
    return parts


def _get(data: Mapping[str, Any], parts: Sequence[str]) -> Any:
    node: Any = data
    for p in parts:
        if not isinstance(node, Mapping) or p not in node:
            return None
        node = node[p]
    return node


def _set(data: dict[str, Any], parts: Sequence[str], value: Any) -> None:
    node = data
    for p in parts[:-1]:
        nxt = node.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ValueError(f"{p!r} is not a table in the base scenario")
        node = nxt
    node[parts[-1]] = value


def _deep_copy(d: Any) -> Any:
    if isinstance(d, Mapping):
        return {k: _deep_copy(v) for k, v in d.items()}
    if isinstance(d, list | tuple):
        return [_deep_copy(v) for v in d]
    return d


def _label(value: Any) -> Any:
    if isinstance(value, Mapping | list):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return value


def _expand_keys(where: str, keys: Sequence[str], base: Scenario) -> tuple[str, ...]:
    out: list[str] = []
    params = None
    for key in keys:
        if not isinstance(key, str):
            raise StudyError(f"{where}: keys must be strings, got {key!r}")
        if "*" not in key:
            out.append(key)
            continue
        prefix = "plant.parameters."
        if not key.startswith(prefix):
            raise StudyError(f"{where}: {key}: a '*' is allowed only in plant.parameters keys")
        if params is None:
            params = [n for n, v in fmu_variables(base.plant.path).items()
                      if v.causality == "parameter"]
        pattern = re.compile(re.escape(key[len(prefix):]).replace(r"\*", ".*"))
        hits = [prefix + n for n in params if pattern.fullmatch(n)]
        if not hits:
            raise StudyError(f"{where}: {key}: matches no parameter of {base.plant.path.name}")
        out += hits
    return tuple(out)


def _axis(where: str, table: Any, base: Scenario) -> Axis:
    if not isinstance(table, Mapping):
        raise StudyError(f"{where}: expected a table")
    for k in table:
        if k not in _AXIS_KEYS:
            raise StudyError(f"{where}.{k}: unknown key (allowed: {', '.join(_AXIS_KEYS)})")
    if ("key" in table) == ("keys" in table):
        raise StudyError(f"{where}: give either key or keys")
    raw = [table["key"]] if "key" in table else table["keys"]
    if not isinstance(raw, list) or not raw:
        raise StudyError(f"{where}.keys: expected a non-empty list of scenario keys")
    keys = _expand_keys(where, raw, base)
    values = table.get("values")
    if not isinstance(values, list):
        raise StudyError(f"{where}.values: expected a list")
    if not values:
        raise StudyError(f"{where}.values: empty axis (give at least one value)")
    scale = table.get("scale", False)
    if not isinstance(scale, bool):
        raise StudyError(f"{where}.scale: expected true or false")
    if scale:
        for i, v in enumerate(values):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise StudyError(f"{where}.values[{i}]: a scale must be a finite number, "
                                 f"got {v!r}")
    labels = table.get("labels")
    if labels is None:
        labels = [_label(v) for v in values]
    elif not isinstance(labels, list) or len(labels) != len(values):
        raise StudyError(f"{where}.labels: expected a list of {len(values)} labels")
    name = table.get("name", raw[0] if len(raw) == 1 else None)
    if not isinstance(name, str) or not name:
        raise StudyError(f"{where}.name: an axis of several keys needs a name (its column)")
    return Axis(name, keys, tuple(values), tuple(labels), scale)


def _base_value(key: str, data: Mapping[str, Any], base: Scenario) -> Any:
    parts = _split_key(key)
    v = _get(data, parts)
    if v is None and parts[:2] == ["plant", "parameters"]:
        var = fmu_variables(base.plant.path).get(parts[2])
        if var is not None and var.start is not None:
            v = float(var.start) if var.type in ("Real", "Float64", "Float32") else var.start
    return v


def _random(table: Any) -> tuple[int, int, list[tuple[str, str, float, float]]]:
    if not isinstance(table, Mapping):
        raise StudyError("random: expected a table")
    for k in table:
        if k not in _RANDOM_KEYS:
            raise StudyError(f"random.{k}: unknown key (allowed: {', '.join(_RANDOM_KEYS)})")
    n, seed = table.get("n"), table.get("seed", 0)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise StudyError(f"random.n: expected an integer >= 1, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise StudyError(f"random.seed: expected an integer >= 0, got {seed!r}")
    keys = table.get("keys")
    if not isinstance(keys, Mapping) or not keys:
        raise StudyError("random.keys: expected a table of key = { distribution = [a, b] }")
    out = []
    for key, dist in keys.items():
        where = f"random.keys.{key}"
        if not isinstance(dist, Mapping) or len(dist) != 1:
            raise StudyError(f"{where}: expected one distribution, e.g. {{ uniform = [a, b] }} "
                             f"(one of {', '.join(_DISTRIBUTIONS)})")
        (kind, args), = dist.items()
        if kind not in _DISTRIBUTIONS:
            raise StudyError(f"{where}: unknown distribution {kind!r} "
                             f"(one of {', '.join(_DISTRIBUTIONS)})")
        if (not isinstance(args, list) or len(args) != 2
                or any(isinstance(a, bool) or not isinstance(a, int | float)
                       or not math.isfinite(a) for a in args)):
            raise StudyError(f"{where}.{kind}: expected two finite numbers, got {args!r}")
        a, b = float(args[0]), float(args[1])
        if kind == "uniform" and not a < b:
            raise StudyError(f"{where}.uniform: needs low < high, got [{a:g}, {b:g}]")
        if kind == "normal" and not b > 0:
            raise StudyError(f"{where}.normal: needs a standard deviation > 0, got {b:g}")
        out.append((key, kind, a, b))
    return n, seed, out


def _canonical(scenario: Scenario) -> str:
    d = scenario.to_dict()
    plant = d.setdefault("plant", {})
    plant["fmu"] = "sha256:" + _file_sha256(scenario.plant.path)
    if plant.get("parameters"):  # a parameter at its start value changes nothing
        start = {n: v.start for n, v in fmu_variables(scenario.plant.path).items()}
        plant["parameters"] = {k: v for k, v in plant["parameters"].items()
                               if not _same_value(v, start.get(k))}
    return toml_text(d)


def _same_value(value: Any, start: Any) -> bool:
    if start is None:
        return False
    if isinstance(value, bool):
        return str(start).lower() == str(value).lower()
    try:
        return float(value) == float(start)
    except (TypeError, ValueError):
        return False


_SHA_CACHE: dict[tuple[str, int, int], str] = {}


def _file_sha256(path: Path) -> str:
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _SHA_CACHE:
        _SHA_CACHE[key] = hashlib.sha256(path.read_bytes()).hexdigest()
    return _SHA_CACHE[key]


def run_id_of(scenario: Scenario) -> str:
    """Return the run id of a scenario (16 hex digits; see the module docstring)."""
    return hashlib.sha256(_canonical(scenario).encode("utf-8")).hexdigest()[:16]


def load_study(path: str | Path) -> Study:
    """Read a study file and build (and validate) the scenario of every run.

    Raises
    ------
    StudyError
        A missing or invalid file, an unknown key, a bad distribution, an empty axis, or a
        value the scenario refuses (the message names the study key and the scenario key).
    """
    from cosim.scenario import load_scenario

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
        top = tomllib.loads(text)
    except FileNotFoundError:
        raise StudyError(f"study file {str(p)!r} not found") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise StudyError(f"study file {str(p)!r} is not valid TOML: {exc}") from None
    for k in top:
        if k not in _STUDY_KEYS:
            raise StudyError(f"{k}: unknown key (allowed: {', '.join(_STUDY_KEYS)})")
    name = top.get("name", p.stem)
    if not isinstance(name, str) or not name.strip():
        raise StudyError("name: expected a non-empty string")
    base_rel = top.get("base")
    if not isinstance(base_rel, str):
        raise StudyError("base: expected the path of the base scenario (relative to the study)")
    base_path = (p.parent / base_rel).resolve()
    try:
        base = load_scenario(base_path)
    except ScenarioError as exc:
        raise StudyError(f"base: {exc}") from None
    base_data = base.to_dict()
    if base.plant.fmu is not None:
        base_data["plant"]["fmu"] = base.plant.fmu
    duration = top.get("duration")
    if duration is not None:
        if (isinstance(duration, bool) or not isinstance(duration, int | float)
                or not (0 < duration <= 1e6)):
            raise StudyError(f"duration: expected a number in (0, 1e6] s, got {duration!r}")
        base_data["duration"] = float(duration)
    axes = [_axis(f"axis[{i}]", t, base) for i, t in enumerate(_list_of_tables("axis", top))]
    vary = [_axis(f"vary[{i}]", t, base) for i, t in enumerate(_list_of_tables("vary", top))]
    n, seed, rkeys = _random(top["random"]) if "random" in top else (1, 0, [])
    draws: np.ndarray = np.zeros((n, 0))
    if rkeys:
        rng = np.random.default_rng(seed)
        draws = np.empty((n, len(rkeys)))
        for i in range(n):
            for j, (_, kind, p1, p2) in enumerate(rkeys):
                draws[i, j] = rng.uniform(p1, p2) if kind == "uniform" else rng.normal(p1, p2)
    columns = [a.name for a in axes + vary] + [k for k, *_ in rkeys]
    if rkeys:
        columns.append("draw")
    if len(set(columns)) != len(columns):
        raise StudyError("axis: two axes share a column name; give them distinct names")
    n_points = math.prod(len(a.values) for a in axes) * (1 + sum(len(v.values) for v in vary))
    if n_points * n > _MAX_RUNS:
        raise StudyError(f"axis: {n_points * n} runs; a study is limited to {_MAX_RUNS}")

    def apply(data: dict[str, Any], axis: Axis, value: Any, where: str) -> None:
        for key in axis.keys:
            try:
                parts = _split_key(key)
                v = value
                if axis.scale:
                    b = _base_value(key, base_data, base)
                    if isinstance(b, bool) or not isinstance(b, int | float):
                        raise ValueError("a scale needs a numeric value of the key in the base "
                                         f"scenario, which has {b!r}")
                    v = float(b) * float(value)
                _set(data, parts, _deep_copy(v))
            except ValueError as exc:
                raise StudyError(f"{where}: {key}: {exc}") from None

    vary_points: list[tuple[int, int] | None] = [None]
    vary_points += [(j, i) for j, v in enumerate(vary) for i in range(len(v.values))]
    runs: dict[str, StudyRun] = {}
    for grid in itertools.product(*[range(len(a.values)) for a in axes]):
        for vp in vary_points:
            for d in range(n):
                data = _deep_copy(base_data)
                values: dict[str, Any] = {}
                for a, i in zip(axes, grid, strict=True):
                    apply(data, a, a.values[i], f"axis (key {a.keys[0]}, value {a.labels[i]!r})")
                    values[a.name] = a.labels[i]
                for j, va in enumerate(vary):
                    if vp is not None and vp[0] == j:
                        apply(data, va, va.values[vp[1]],
                              f"vary (key {va.keys[0]}, value {va.labels[vp[1]]!r})")
                        values[va.name] = va.labels[vp[1]]
                    else:
                        values[va.name] = 1.0 if va.scale else _label(
                            _base_value(va.keys[0], base_data, base))
                for j, (key, *_) in enumerate(rkeys):
                    x = float(draws[d, j])
                    try:
                        _set(data, _split_key(key), x)
                    except ValueError as exc:
                        raise StudyError(f"random.keys.{key}: {exc}") from None
                    values[key] = x
                if rkeys:
                    values["draw"] = d
                try:
                    scenario = scenario_from_dict(data, default_name=base.name)
                except ScenarioError as exc:
                    where = ", ".join(f"{k} = {v!r}" for k, v in values.items())
                    raise StudyError(f"{exc} (in the run {where})") from None
                rid = run_id_of(scenario)
                runs.setdefault(rid, StudyRun(rid, values, scenario))
    vary_base = {va.name: 1.0 if va.scale else _label(_base_value(va.keys[0], base_data, base))
                 for va in vary}
    return Study(name, p, text, base, tuple(columns), tuple(runs.values()), vary_base)


def _list_of_tables(key: str, top: Mapping[str, Any]) -> list[Any]:
    v = top.get(key, [])
    if not isinstance(v, list):
        raise StudyError(f"{key}: expected [[{key}]] tables")
    return v


# -- one run (the worker side) -------------------------------------------------------------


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


def _decimate(data: Any, every: int) -> Any:
    """Keep every ``every``-th sample and the last one (for figures)."""
    from cosim.observer import RunData

    idx = np.arange(0, data.t.size, every)
    if data.t.size and idx[-1] != data.t.size - 1:
        idx = np.append(idx, data.t.size - 1)
    return RunData(t=data.t[idx], signals={k: v[idx] for k, v in data.signals.items()},
                   fields=dict(data.fields), events=[], metadata=data.metadata,
                   status=data.status, message=data.message)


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
        res = run_scenario(task.scenario, out=out)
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
        row["data"] = _decimate(res.data, task.keep_every)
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
    with dask.config.set({"distributed.scheduler.allowed-failures": 3,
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


def run_many(tasks: Iterable[RunTask], client: Any = None) -> Iterator[dict[str, Any]]:
    """Run tasks and yield their result rows as they finish.

    With ``client`` None the tasks run one after the other in this process; with a Dask
    client each is a task on its cluster (a task whose worker died too often is a "failed"
    row saying so).
    """
    if client is None:
        for t in tasks:
            yield run_task(t)
        return
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    pending = {}
    for t in tasks:
        fut = client.submit(run_task, t, pure=False, key=f"run-{t.run_id}-{os.urandom(4).hex()}")
        pending[fut.key] = (fut, t)
    try:
        for fut in as_completed([f for f, _ in pending.values()]):
            _, task = pending.pop(fut.key)
            try:
                row = fut.result()
            except KilledWorker:
                row = _metrics_row(task, "failed", "the worker process running it died "
                                   "(every retry)", None, math.nan)
            except Exception as exc:  # noqa: BLE001 - the row carries the error
                row = _metrics_row(task, "failed", f"{type(exc).__name__}: "
                                   f"{' '.join(str(exc).split())}", None, math.nan)
            fut.release()
            yield row
    finally:
        for fut, _ in pending.values():
            fut.cancel()


# -- the results table ---------------------------------------------------------------------


def _parse_cell(text: str) -> Any:
    if text == "":
        return None
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return {"True": True, "False": False}.get(text, text)


def _read_rows(path: Path, header: list[str]) -> list[dict[str, Any]]:
    """Read the complete rows of a results.csv (a torn last line is dropped)."""
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        lines = list(csv.reader(f))
    if not lines:
        return []
    if lines[0] != header:
        raise StudyError(f"{path}: its columns are not this study's ({', '.join(lines[0])}); "
                         "use another --out-dir")
    rows = []
    for cells in lines[1:]:
        if len(cells) != len(header) or cells[header.index("status")] not in (
                "completed", "failed", "interrupted"):
            continue
        row = dict(zip(header, cells, strict=True))
        typed: dict[str, Any] = {}
        for k, v in row.items():
            if k in ("run_id", "status", "message"):
                typed[k] = v
            elif k in ("rms_m", "max_m", "min_m", "wall_s"):
                typed[k] = float(v) if v else math.nan
            elif k == "final_rules":
                typed[k] = int(v)
            else:
                typed[k] = _parse_cell(v)
        rows.append(typed)
    return rows


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_parquet(path: Path, rows: Sequence[Mapping[str, Any]], header: Sequence[str]) -> None:
    """Write the rows (dicts with the ``header`` keys) as a Parquet table."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols: dict[str, list[Any]] = {h: [r.get(h) for r in rows] for h in header}
    arrays = {}
    for h, vals in cols.items():
        try:
            arrays[h] = pa.array(vals)
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed types: as text
            arrays[h] = pa.array([None if v is None else str(v) for v in vals])
    pq.write_table(pa.table(arrays), path)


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
    header = ["run_id", *study.columns, *METRIC_COLUMNS]
    csv_path = out_dir / "results.csv"
    done_rows = _read_rows(csv_path, header)
    known = {r.run_id for r in study.runs}
    done_rows = [r for r in done_rows if r["run_id"] in known]
    done = {r["run_id"] for r in done_rows}
    # rewrite the table with its complete rows (drops a line torn by a kill)
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        for r in done_rows:
            w.writerow([_cell(r.get(h)) for h in header])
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
            with csv_path.open("a", newline="") as f:
                w = csv.writer(f, lineterminator="\n")
                for row in run_many(tasks, client):
                    full = {**row, **values[row["run_id"]]}
                    w.writerow([_cell(full.get(h)) for h in header])
                    f.flush()
                    rows.append(full)
                    n_failed += row["status"] != "completed"
                    if progress is not None:
                        progress(len(rows), total, n_failed)
    finally:
        # the CSV is the table of record and the Parquet file its complete rows, so the two
        # agree also when Ctrl-C lands between writing a row and keeping it here
        rows = [r for r in _read_rows(csv_path, header) if r["run_id"] in known]
        order = {r.run_id: i for i, r in enumerate(study.runs)}
        rows.sort(key=lambda r: order[r["run_id"]])
        write_parquet(out_dir / "results.parquet", rows, header)
    if len(rows) == total and plot_study(study, rows, out_dir / "rms.png"):
        log(f"figure: {out_dir / 'rms.png'}")
    return rows


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def plot_study(study: Study, rows: Sequence[Mapping[str, Any]], path: Path) -> bool:
    """Plot RMS error against each numeric swept column; return False if there is none.

    One panel per numeric column (``draw`` excepted), one line per combination of the text
    columns (e.g. the controller). A ``[[vary]]`` column is plotted over the runs whose
    other ``[[vary]]`` columns are at their base value (a one-at-a-time curve through the
    base point); other numeric columns are scattered over every run.
    """
    from cosim.plots import _plt

    ok = [r for r in rows if r["status"] == "completed" and _is_number(r["rms_m"])]
    numeric = [c for c in study.columns if c != "draw" and ok
               and all(_is_number(r.get(c)) for r in ok)]
    if not numeric:
        return False
    text_cols = [c for c in study.columns if c not in numeric and c != "draw"]
    groups = sorted({tuple(str(r.get(c)) for c in text_cols) for r in ok})
    plt = _plt()
    fig, axes = plt.subplots(1, len(numeric), figsize=(4.2 * len(numeric), 3.6), squeeze=False)
    for ax, col in zip(axes[0], numeric, strict=True):
        for g in groups:
            sel = [r for r in ok if tuple(str(r.get(c)) for c in text_cols) == g]
            label = ", ".join(g) if g else "runs"
            if col in study.vary_base:
                sel = [r for r in sel if all(r.get(c) == b for c, b in study.vary_base.items()
                                             if c != col)]
                sel.sort(key=lambda r: r[col])
                ax.plot([r[col] for r in sel], [r["rms_m"] for r in sel], "o-", label=label)
            else:
                ax.plot([r[col] for r in sel], [r["rms_m"] for r in sel], "o", ms=3,
                        label=label)
        ax.set_xlabel(col)
        ax.set_ylabel("RMS position error [m]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(f"study {study.name}: RMS error ‖p_d − p‖ per run")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
