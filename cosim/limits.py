"""What one run may cost: bounds checked before anything is allocated.

A scenario is refused at load time (and again by :func:`cosim.run.run_scenario` when a
``duration`` override changes the length) if its run would exceed a bound, with a one-line
:class:`~cosim.errors.ScenarioError` that gives the estimate and the limit. The bounds and
why they sit where they do:

- :data:`MAX_STEPS` = 10 000 000 communication steps. The paper's longest run (2251 s at
  h = 0.01 s) is 225 000 steps; a 24 h mission at h = 0.01 s is 8.64 M steps and passes
  (about 1.7 h of wall time at ~0.7 ms per step). Ten times that is days of wall time and
  tens of GB of samples: not a run anyone means to start.
- the in-memory recorder's arrays, :data:`cosim.recording.memory.MAX_MEMORY_BYTES` (8 GiB);
  the master's 82 recorded fields cost 664 B per sample, so 10 M steps need 6.2 GiB.
- the FNN's rule storage, :data:`controllers._validate.MAX_RULE_STORAGE_BYTES` (checked by
  the controller's configuration itself).
- the reference path's size and waypoint count, :data:`cosim.trajectories.MAX_EXTENT_M`
  and :data:`cosim.trajectories.MAX_WAYPOINTS` (checked by the path configuration).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from cosim.errors import ScenarioError

__all__ = ["MAX_STEPS", "check_run_size", "fmt_bytes"]

#: Most communication steps one run may take (24 h at h = 0.01 s is 8.64 M).
MAX_STEPS = 10_000_000


def fmt_bytes(n: float) -> str:
    """Return ``n`` bytes as a short human-readable size ("6.2 GiB")."""
    if not math.isfinite(n):
        return "unbounded"
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        if n < 1024 or unit == "EiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    raise AssertionError  # pragma: no cover


def check_run_size(
    key: str, duration: float, h: float, channels: Sequence[Any] | None = None
) -> int:
    """Return the step count of a run of ``duration`` [s] at step ``h`` [s], if it is allowed.

    Parameters
    ----------
    key : str
        The dotted key to blame in the message ("h", "duration", "trajectory.geometry").
    duration, h : float
        Simulated time and communication step [s], both finite and > 0.
    channels : sequence of Channel, optional
        The recorded channels (default: those of a run of the bundled plant,
        :func:`cosim.channels.bundled_channels`).

    Raises
    ------
    ScenarioError
        If the run takes more than :data:`MAX_STEPS` steps or its in-memory recording
        would exceed :data:`cosim.recording.memory.MAX_MEMORY_BYTES`.
    """
    from cosim.recording.memory import MAX_MEMORY_BYTES, memory_bytes

    if channels is None:
        from cosim.channels import bundled_channels

        channels = bundled_channels()
    steps = duration / h  # a float: inf or 1e300 must not reach int()
    where = f"{duration:.6g} s at h = {h:.6g} s"
    if not math.isfinite(steps) or steps > MAX_STEPS:
        mem = f" (in memory {fmt_bytes(memory_bytes(steps, channels))})" if math.isfinite(
            steps) else ""
        raise ScenarioError(
            f"{key}: {where} is {steps:.3g} steps{mem}; the limit is {MAX_STEPS:.3g} steps "
            "(cosim.limits.MAX_STEPS)"
        )
    n = max(0, int(round(steps)))
    need = memory_bytes(n, channels)
    if need > MAX_MEMORY_BYTES:
        raise ScenarioError(
            f"{key}: {where} is {n} steps, needing {fmt_bytes(need)} in memory; the limit is "
            f"{fmt_bytes(MAX_MEMORY_BYTES)} (cosim.recording.memory.MAX_MEMORY_BYTES)"
        )
    return n
