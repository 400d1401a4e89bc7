"""A study file: one base scenario over a grid, one-at-a-time variations and random draws.

:func:`load_study` reads the TOML layout of :mod:`cosim.study`, expands ``*`` in plant
parameter keys, draws the Monte Carlo numbers, builds and validates every run's scenario
and names each run by :func:`run_id_of`.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import ScenarioError
from cosim.model_description import REAL_TYPES, fmu_variables
from cosim.scenario import Scenario, scenario_from_dict, toml_text

__all__ = ["Axis", "Study", "StudyError", "StudyRun", "load_study", "run_id_of"]

_STUDY_KEYS = ("name", "base", "duration", "axis", "vary", "random")
_AXIS_KEYS = ("key", "keys", "values", "scale", "name", "labels")
_RANDOM_KEYS = ("n", "seed", "keys")
_DISTRIBUTIONS = ("uniform", "normal")
_MAX_RUNS = 100_000


class StudyError(ScenarioError):
    """A study file is invalid; the message names the study key (and the scenario key)."""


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
            v = float(var.start) if var.type in REAL_TYPES else var.start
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
