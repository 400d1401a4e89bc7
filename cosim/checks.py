"""Checks of scenario values: each returns the value or raises ScenarioError naming its key.

A message starts with the dotted key (``trajectory.radius: must be > 0, got -1``), says
what is wrong and what is allowed; the CLI prints it as one line and exits 2.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from cosim.errors import ScenarioError

__all__ = [
    "MAX_OPTION_DEPTH",
    "OPTION_KINDS",
    "error",
    "integer",
    "option_value",
    "real",
    "string",
    "table",
    "vec6",
]


def error(key: str, msg: str) -> ScenarioError:
    """Return the ScenarioError of ``key``: ``"key: msg"``."""
    return ScenarioError(f"{key}: {msg}")


def real(key: str, value: Any, *, lo: float | None = None, lo_open: bool = False,
          hi: float | None = None) -> float:
    """Validate a finite real (ints accepted, bools refused) within [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise error(key, f"expected a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise error(key, f"must be finite, got {v}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise error(key, f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
    if hi is not None and v > hi:
        raise error(key, f"must be <= {hi:g}, got {v:g}")
    return v


def integer(key: str, value: Any, *, lo: int) -> int:
    """Validate an integer (bools refused) >= lo."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise error(key, f"expected an integer, got {type(value).__name__} {value!r}")
    if value < lo:
        raise error(key, f"must be >= {lo}, got {value}")
    return int(value)


def string(key: str, value: Any, choices: tuple[str, ...] | None = None) -> str:
    """Validate a string, one of ``choices`` if given."""
    if not isinstance(value, str):
        raise error(key, f"expected a string, got {type(value).__name__} {value!r}")
    if choices is not None and value not in choices:
        raise error(key, f"must be one of {', '.join(choices)}; got {value!r}")
    return value


def vec6(key: str, value: Any) -> tuple[float, ...]:
    """Validate a list of 6 finite numbers."""
    if not isinstance(value, list | tuple | np.ndarray) or len(value) != 6:
        raise error(key, f"expected a list of 6 numbers, got {value!r}")
    return tuple(real(f"{key}[{i}]", v) for i, v in enumerate(value))


def table(key: str, value: Any, allowed: tuple[str, ...]) -> Mapping[str, Any]:
    """Validate a table whose keys are all ``allowed`` (``key`` "" for the top level)."""
    if not isinstance(value, Mapping):
        raise error(key, f"expected a table, got {type(value).__name__} {value!r}")
    for k in value:
        if k not in allowed:
            where = f"{key}.{k}" if key else str(k)
            raise ScenarioError(f"{where}: unknown key (allowed: {', '.join(allowed)})")
    return value


#: Deepest list nesting of a pass-through option: a list of numbers (1) or a matrix (2, K_d).
MAX_OPTION_DEPTH = 2
OPTION_KINDS = "a number, string or bool, a list of numbers, or a matrix (equal-length lists)"


def option_value(key: str, value: Any, depth: int = 0) -> Any:
    """Validate a pass-through option (:data:`OPTION_KINDS`); lists come back as lists.

    The structure is checked here, before a controller or numpy sees the value: at most
    :data:`MAX_OPTION_DEPTH` levels of lists, numbers only inside lists, and the rows of a
    matrix of equal length.
    """
    if isinstance(value, bool | str):
        if depth:
            raise error(key, f"expected a number inside a list, got {type(value).__name__} "
                            f"{value!r}")
        return value
    if isinstance(value, int | float):
        return real(key, value)
    if isinstance(value, list | tuple):
        if depth >= MAX_OPTION_DEPTH:
            raise error(key, f"lists nested deeper than {MAX_OPTION_DEPTH} levels; an option is "
                            f"{OPTION_KINDS}")
        items = [option_value(f"{key}[{i}]", v, depth + 1) for i, v in enumerate(value)]
        rows = [isinstance(v, list) for v in items]
        if any(rows) and not all(rows):
            raise error(key, f"mixes numbers and lists; an option is {OPTION_KINDS}")
        if all(rows) and len({len(v) for v in items}) > 1:
            raise error(key, "a matrix needs rows of equal length, got lengths "
                            f"{[len(v) for v in items]}")
        return items
    raise error(key, f"unsupported value type {type(value).__name__}; an option is "
                    f"{OPTION_KINDS}")
