"""Ocean current models: horizontal current speed and direction as functions of time.

A model gives ``(V_c, beta_c)``: the speed [m/s] and the direction the water flows
*towards* [rad], clockwise from north, which the plant FMU takes as its inputs
``current.speed`` / ``current.direction`` (v_cⁿ = V_c·[cos β_c, sin β_c, 0] in NED).
Coefficients are given in the paper's units (knots, degrees) and converted once.

The paper's current (section 6):

    V_c(t) = 0.5 + 0.1·sin(0.01·t)  [kn],     β_c(t) = 50 + 10·sin(0.01·t)  [deg]

with t in seconds and 0.01 in rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from controllers.jit import kernel
from cosim.errors import ScenarioError

__all__ = [
    "CURRENT_KINDS",
    "KNOT",
    "MAX_SPEED_KN",
    "ConstantCurrent",
    "CurrentModel",
    "NoCurrent",
    "PaperCurrent",
    "make_current",
]

#: One knot [m/s] (1852 m per hour).
KNOT = 1852.0 / 3600.0

CURRENT_KINDS = ("paper", "constant", "none")


class CurrentModel(Protocol):
    """What the master needs from a current model."""

    def evaluate(self, t: float) -> tuple[float, float]:
        """Return ``(speed [m/s], direction [rad])`` at time ``t`` [s]."""
        ...

    def evaluate_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(speed (n,) [m/s], direction (n,) [rad])`` at times ``t`` (n,) [s]."""
        ...

    # optional: ``evaluate_block(times (m,), out (m, 2)) -> out`` with evaluate's values bit
    # for bit lets the master's compiled loop evaluate a block of steps at once


#: Fastest current a model may give [kn]: above the fastest tidal races (about 20 kn); the
#: vehicle cruises at 4 kn, and a faster current only makes the plant's state overflow.
MAX_SPEED_KN = 25.0


def _check_speed(name: str, top_kn: float) -> None:
    if top_kn > MAX_SPEED_KN:
        raise ScenarioError(
            f"{name}: the current would reach {top_kn:.4g} kn; the limit is {MAX_SPEED_KN:g} kn "
            "(MAX_SPEED_KN)"
        )


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ScenarioError(f"{name}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"{name}: must be finite, got {value!r}")
    return v


def _check_t(t: float) -> None:
    if not math.isfinite(t):
        raise ValueError(f"t: must be a finite time [s], got {t!r}")


def _check_block(times: Any, out: Any) -> None:
    """Check the arguments of an ``evaluate_block``: times (m,) float64, out (m, 2) float64."""
    if not (isinstance(times, np.ndarray) and times.ndim == 1 and times.dtype == np.float64):
        raise ValueError("times: expected a 1-D float64 array")
    if not (isinstance(out, np.ndarray) and out.dtype == np.float64
            and out.shape == (times.size, 2)):
        raise ValueError(f"out: expected a float64 array ({times.size}, 2)")
    if not np.all(np.isfinite(times)):
        raise ValueError("t: every time must be finite")


@kernel
def _paper_times(times, v0, v1, fs, b0, b1, fd, out):
    """Kernel of :meth:`PaperCurrent.evaluate_block` (the expressions of ``evaluate``)."""
    for j in range(times.shape[0]):
        t = times[j]
        out[j, 0] = v0 + v1 * math.sin(fs * t)
        out[j, 1] = b0 + b1 * math.sin(fd * t)


def _check_t_many(t: Any) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t: expected a 1-D array of times, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t: every time must be finite")
    return t


class _PaperCoefficients:
    """Declares the SI coefficients that :class:`PaperCurrent` stores in ``__post_init__``.

    A plain (non-dataclass) base, so that they are typed attributes but not dataclass
    fields (no constructor argument, not in ``repr``, ``==`` or the allowed keys).
    """

    _v0: float  # mean speed [m/s]
    _v1: float  # speed amplitude [m/s]
    _b0: float  # mean direction [rad]
    _b1: float  # direction amplitude [rad]


@dataclass(frozen=True)
class PaperCurrent(_PaperCoefficients):
    """Sinusoidally varying current of the paper (all coefficients adjustable).

    ``V_c(t) = (speed_kn + speed_amplitude_kn·sin(speed_frequency·t))·KNOT`` and
    ``beta_c(t) = radians(direction_deg + direction_amplitude_deg·sin(direction_frequency·t))``.

    Attributes
    ----------
    speed_kn : float
        Mean speed [kn] (default 0.5).
    speed_amplitude_kn : float
        Speed amplitude [kn] (default 0.1); ``|amplitude| <= speed_kn`` so V_c ≥ 0.
    speed_frequency : float
        Angular frequency of the speed variation [rad/s] (default 0.01).
    direction_deg : float
        Mean direction the water flows towards, clockwise from north [deg] (default 50).
    direction_amplitude_deg : float
        Direction amplitude [deg] (default 10).
    direction_frequency : float
        Angular frequency of the direction variation [rad/s] (default 0.01).
    """

    speed_kn: float = 0.5
    speed_amplitude_kn: float = 0.1
    speed_frequency: float = 0.01
    direction_deg: float = 50.0
    direction_amplitude_deg: float = 10.0
    direction_frequency: float = 0.01

    def __post_init__(self) -> None:
        for name in (
            "speed_kn",
            "speed_amplitude_kn",
            "speed_frequency",
            "direction_deg",
            "direction_amplitude_deg",
            "direction_frequency",
        ):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        if self.speed_kn < 0.0:
            raise ScenarioError(f"speed_kn: must be >= 0, got {self.speed_kn!r}")
        if abs(self.speed_amplitude_kn) > self.speed_kn:
            raise ScenarioError(
                f"speed_amplitude_kn: |{self.speed_amplitude_kn!r}| exceeds speed_kn = "
                f"{self.speed_kn!r}, so the current speed would become negative"
            )
        _check_speed("speed_kn", self.speed_kn + abs(self.speed_amplitude_kn))
        # SI coefficients, computed once.
        object.__setattr__(self, "_v0", self.speed_kn * KNOT)
        object.__setattr__(self, "_v1", self.speed_amplitude_kn * KNOT)
        object.__setattr__(self, "_b0", math.radians(self.direction_deg))
        object.__setattr__(self, "_b1", math.radians(self.direction_amplitude_deg))

    def evaluate(self, t: float) -> tuple[float, float]:
        """Return the current at time ``t``.

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        speed : float
            V_c [m/s].
        direction : float
            beta_c, towards, clockwise from north [rad].
        """
        _check_t(t)
        return (
            self._v0 + self._v1 * math.sin(self.speed_frequency * t),
            self._b0 + self._b1 * math.sin(self.direction_frequency * t),
        )

    def evaluate_block(self, times: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Fill ``out`` (m, 2) with :meth:`evaluate` (speed, direction) at each time, bitwise."""
        _check_block(times, out)
        _paper_times(times, self._v0, self._v1, self.speed_frequency, self._b0, self._b1,
                     self.direction_frequency, out)
        return out

    def evaluate_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorized :meth:`evaluate`: times (n,) [s] → speeds, directions (n,) [m/s], [rad]."""
        t = _check_t_many(t)
        return (
            self._v0 + self._v1 * np.sin(self.speed_frequency * t),
            self._b0 + self._b1 * np.sin(self.direction_frequency * t),
        )


class _ConstantCoefficients:
    """Declares the SI values that :class:`ConstantCurrent` stores in ``__post_init__``.

    A plain (non-dataclass) base, so that they are typed attributes but not dataclass
    fields (see :class:`_PaperCoefficients`).
    """

    _v: float  # speed [m/s]
    _b: float  # direction [rad]


@dataclass(frozen=True)
class ConstantCurrent(_ConstantCoefficients):
    """A current of constant speed and direction.

    Attributes
    ----------
    speed_kn : float
        Speed [kn], ``>= 0``.
    direction_deg : float
        Direction the water flows towards, clockwise from north [deg].
    """

    speed_kn: float = 0.5
    direction_deg: float = 50.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "speed_kn", _finite("speed_kn", self.speed_kn))
        object.__setattr__(self, "direction_deg", _finite("direction_deg", self.direction_deg))
        if self.speed_kn < 0.0:
            raise ScenarioError(f"speed_kn: must be >= 0, got {self.speed_kn!r}")
        _check_speed("speed_kn", self.speed_kn)
        object.__setattr__(self, "_v", self.speed_kn * KNOT)
        object.__setattr__(self, "_b", math.radians(self.direction_deg))

    def evaluate(self, t: float) -> tuple[float, float]:
        """Return ``(speed [m/s], direction [rad])``; the same at every finite ``t`` [s]."""
        _check_t(t)
        return self._v, self._b

    def evaluate_block(self, times: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Fill ``out`` (m, 2) with :meth:`evaluate` (speed, direction) at each time."""
        _check_block(times, out)
        out[:, 0] = self._v
        out[:, 1] = self._b
        return out

    def evaluate_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorized :meth:`evaluate`: times (n,) [s] → speeds, directions (n,) [m/s], [rad]."""
        t = _check_t_many(t)
        return np.full(t.shape, self._v), np.full(t.shape, self._b)


@dataclass(frozen=True)
class NoCurrent:
    """Still water: speed 0, direction 0."""

    def evaluate(self, t: float) -> tuple[float, float]:
        """Return ``(0.0, 0.0)`` at every finite ``t`` [s]."""
        _check_t(t)
        return 0.0, 0.0

    def evaluate_block(self, times: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Fill ``out`` (m, 2) with zeros (speed, direction) at each time."""
        _check_block(times, out)
        out[:] = 0.0
        return out

    def evaluate_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorized :meth:`evaluate`: zeros (n,), (n,)."""
        t = _check_t_many(t)
        return np.zeros(t.shape), np.zeros(t.shape)


_MODELS: dict[str, type[PaperCurrent] | type[ConstantCurrent] | type[NoCurrent]] = {
    "paper": PaperCurrent,
    "constant": ConstantCurrent,
    "none": NoCurrent,
}


def make_current(kind: str = "paper", **params: Any) -> PaperCurrent | ConstantCurrent | NoCurrent:
    """Build a current model by name.

    Parameters
    ----------
    kind : {"paper", "constant", "none"}
        Model: :class:`PaperCurrent`, :class:`ConstantCurrent` or :class:`NoCurrent`.
    **params
        The model's fields (see each class), e.g. ``speed_kn=0.3``.

    Raises
    ------
    ScenarioError
        Unknown kind or parameter, non-finite or out-of-range value (the message names
        the key).
    """
    if not isinstance(kind, str) or kind not in _MODELS:
        raise ScenarioError(f"kind: expected one of {', '.join(CURRENT_KINDS)}, got {kind!r}")
    cls = _MODELS[kind]
    allowed = tuple(cls.__dataclass_fields__)
    for key in params:
        if key not in allowed:
            raise ScenarioError(
                f"{key}: unknown parameter for the {kind!r} current (allowed: "
                f"{', '.join(allowed) if allowed else 'none'})"
            )
    return cls(**params)
