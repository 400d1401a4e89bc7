"""Validation helpers for the frozen configuration dataclasses (messages name the option)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

import numpy as np

from controllers.errors import ConfigError

#: Most memory an FNN's rule storage may take [B], at its largest (the preallocated slots
#: doubled until ``max_rules`` fit, plus the supervised sample window): 1 GiB, about 2.4 M
#: rules of 24 inputs. The paper caps the network at 500 rules (220 kB).
MAX_RULE_STORAGE_BYTES = 2**30


def real(
    name: str, value: Any, *, low: float | None = 0.0, strict: bool = False, where: str = ""
) -> float:
    """Return ``value`` as a finite float >= low (> low if strict); else raise ConfigError.

    ``where`` (e.g. " entry 3") is appended to the option name in messages.
    """
    what = f"option '{name}'{where}"
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{what} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{what} must be finite, got {v}")
    if low is not None and (v < low or (strict and v == low)):
        rel = ">" if strict else ">="
        raise ConfigError(f"{what} must be {rel} {low:g}, got {v:g}")
    return v


def integer(name: str, value: Any, *, low: int = 0) -> int:
    """Return ``value`` as an int >= low; else raise ConfigError."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ConfigError(f"option '{name}' must be an integer, got {value!r}")
    if value < low:
        raise ConfigError(f"option '{name}' must be >= {low}, got {value}")
    return int(value)


def flag(name: str, value: Any) -> bool:
    """Return ``value`` if it is a bool; else raise ConfigError."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"option '{name}' must be True or False, got {value!r}")
    return bool(value)


def vector(
    name: str, value: Any, n: int, *, low: float | None = 0.0, strict: bool = False
) -> tuple[float, ...]:
    """Return a scalar or length-n sequence as an n-tuple of checked floats."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        msg = f"option '{name}' must be a number or {n} numbers, got {value!r}"
        raise ConfigError(msg) from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ConfigError(f"option '{name}' must have shape ({n},), got {arr.shape}")
    return tuple(
        real(name, float(v), low=low, strict=strict, where=f" entry {i}") for i, v in enumerate(arr)
    )


def gain_matrix(name: str, value: Any) -> tuple[tuple[float, ...], ...]:
    """K_d as a scalar, a (6,) diagonal or a (6, 6) symmetric positive definite matrix."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"option '{name}' must be numeric, got {value!r}") from None
    if arr.ndim <= 1:
        arr = np.diag(vector(name, arr, 6, low=0.0, strict=True))
    if arr.shape != (6, 6):
        raise ConfigError(f"option '{name}' must be a scalar, (6,) or (6, 6), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"option '{name}' must be finite")
    if np.max(np.abs(arr - arr.T)) > 1e-9 * np.max(np.abs(arr)):
        raise ConfigError(f"option '{name}' must be symmetric (K_d = K_d^T > 0)")
    try:
        np.linalg.cholesky(arr)
    except np.linalg.LinAlgError:
        raise ConfigError(f"option '{name}' must be positive definite (K_d = K_d^T > 0)") from None
    return tuple(tuple(float(v) for v in row) for row in arr)


def rule_storage(
    initial_capacity: int, max_rules: int, window: int, n_inputs: int, n_outputs: int
) -> int:
    """Return the largest rule storage [B] of an FNN, or raise ConfigError above the limit.

    The FNN keeps centres, inverse squared widths (n_inputs each), weights (n_outputs) and one
    activation per slot; the slots start at ``initial_capacity`` and double when full, so at
    ``max_rules`` rules they are the first doubling that holds them. The sample window keeps
    ``window`` inputs and targets. The check comes before anything is allocated.
    """
    row = 8 * (2 * n_inputs + n_outputs + 1)
    slots = initial_capacity
    while slots < max_rules:
        slots *= 2
    sizes = (
        ("initial_capacity", initial_capacity * row, f"{initial_capacity} preallocated rule slots"),
        ("max_rules", slots * row, f"{max_rules} rules (storage grown to {slots} slots)"),
        ("window", window * 8 * (n_inputs + n_outputs), f"a window of {window} samples"),
    )
    for name, need, what in sizes:
        if need > MAX_RULE_STORAGE_BYTES:
            raise ConfigError(
                f"option '{name}': {what} of {n_inputs} inputs need {need / 2**30:.3g} GiB; the "
                f"limit is {MAX_RULE_STORAGE_BYTES / 2**30:g} GiB (MAX_RULE_STORAGE_BYTES)"
            )
    return slots * row + window * 8 * (n_inputs + n_outputs)


def choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``allowed``."""
    if value not in allowed:
        raise ConfigError(f"option '{name}' must be one of {allowed}, got {value!r}")
    return str(value)


def build(cls: type, config: Any, options: Mapping[str, Any]) -> Any:
    """Return ``config`` (an instance of ``cls``) updated by keyword ``options``.

    Unknown option names raise ConfigError listing the allowed ones.
    """
    names = [f.name for f in fields(cls)]
    unknown = sorted(set(options) - set(names))
    if unknown:
        raise ConfigError(f"unknown option(s) {unknown}; allowed: {', '.join(names)}")
    if config is None:
        return cls(**options)
    if not isinstance(config, cls):
        raise ConfigError(f"option 'config' must be a {cls.__name__}, got {type(config).__name__}")
    if not options:
        return config
    current = {n: getattr(config, n) for n in names}
    current.update(options)
    return cls(**current)
