"""Metrics of a run: the paper's Table 1 statistics of the position error norm.

The position error is e_p(t) = ‖(x, y, z)_d − (x, y, z)‖ [m] (channel ``/auv/error``, field
``position_error``). Conventions (stated in results/README.md):

- RMS and max over the whole run (every sample, the start included);
- min over t ≥ ``min_from`` (100 s by default, after the initial transient, as in the
  prototype of controller.md §6); a run shorter than that takes the min over its second half.

Two ways to the same numbers, bit for bit: :func:`compute_metrics` of a run's arrays (live
or read back from a recording), and :class:`MetricsRecorder`, a recorder that keeps only
what the metrics need while the run goes (the metrics-only runs of a study,
``run_scenario(keep="metrics")``). Both end in :func:`metrics_of`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cosim.channels import ERROR_TOPIC, FNN_TOPIC
from cosim.errors import RecordingError
from cosim.observer import Event, RunData, RunInfo

__all__ = [
    "ERROR_TOPIC",
    "Metrics",
    "MetricsRecorder",
    "compute_metrics",
    "metrics_of",
    "position_error",
]

MIN_FROM_S = 100.0


@dataclass(frozen=True)
class Metrics:
    """Table 1 statistics of one run.

    Attributes
    ----------
    rms_m, max_m, min_m : float
        RMS and max of the position error norm over the whole run, min over t ≥ min_from [m].
    min_from_s : float
        Start of the window of the min [s].
    duration_s : float
        Simulated time covered by the samples [s].
    n_samples : int
    final_rules : int
        FNN rule count at the last sample (0 for PD).
    """

    rms_m: float
    max_m: float
    min_m: float
    min_from_s: float
    duration_s: float
    n_samples: int
    final_rules: int

    def as_dict(self) -> dict[str, float | int]:
        """Return the metrics as a plain dict."""
        return {
            "rms_m": self.rms_m,
            "max_m": self.max_m,
            "min_m": self.min_m,
            "min_from_s": self.min_from_s,
            "duration_s": self.duration_s,
            "n_samples": self.n_samples,
            "final_rules": self.final_rules,
        }


def position_error(data: RunData) -> np.ndarray:
    """Return the position error norm (n,) [m] of a run."""
    return data.column(ERROR_TOPIC, "position_error")


def compute_metrics(data: RunData, min_from: float = MIN_FROM_S) -> Metrics:
    """Compute the Table 1 statistics of ``data``.

    Parameters
    ----------
    data : RunData
        A live or replayed run with at least one sample.
    min_from : float
        The min is taken over t ≥ t0 + min_from [s]; if the run ends before that, over its
        second half.

    Returns
    -------
    Metrics
    """
    t = np.asarray(data.t, dtype=float)
    if t.size == 0:
        raise ValueError("the run has no samples")
    try:
        rules = int(data.column(FNN_TOPIC, "n_rules")[-1])
    except KeyError:
        rules = 0
    return metrics_of(t, position_error(data), rules, min_from)


def metrics_of(t: np.ndarray, e: np.ndarray, final_rules: int,
               min_from: float = MIN_FROM_S) -> Metrics:
    """Compute the Table 1 statistics of a position error series (the one definition).

    Parameters
    ----------
    t : (n,) ndarray [s]
        Sample times, n >= 1.
    e : (n,) ndarray [m]
        The position error norm at those times.
    final_rules : int
        The rule count at the last sample.
    min_from : float
        See :func:`compute_metrics`.

    Returns
    -------
    Metrics
    """
    t0 = float(t[0])
    start = t0 + min_from
    if t[-1] < start:
        start = t0 + 0.5 * (t[-1] - t0)
    window = e[t >= start]
    e_max = float(np.max(e))
    # RMS scaled by the max, so a diverged run (errors ~1e200) gives a finite RMS, not an
    # overflow of e*e
    scale = e_max if 0.0 < e_max < np.inf else 1.0
    with np.errstate(over="ignore", invalid="ignore"):
        rms = scale * float(np.sqrt(np.mean((e / scale) ** 2)))
    return Metrics(
        rms_m=rms,
        max_m=e_max,
        min_m=float(np.min(window)),
        min_from_s=float(start - t0),
        duration_s=float(t[-1] - t0),
        n_samples=int(t.size),
        final_rules=final_rules,
    )


class MetricsRecorder:
    """A recorder that keeps what the metrics need and no rows: the metrics-only run.

    Per sample it keeps the position error norm and the sample index (16 B, where a row of
    all channels is 664 B for the bundled plant), the rule count of the last sample, and
    every event; :meth:`metrics` then gives :func:`compute_metrics`'s numbers of the same
    run bit for bit (tested). Why not a running sum: the RMS is scaled by the run's max
    (overflow-safe for a diverged run) and summed pairwise by numpy, which one pass cannot
    reproduce to the last bit; the column costs 1.8 MB for the paper's longest run.

    Calls arrive in the order ``start``, (``sample`` | ``sample_block`` | ``event``)*,
    ``finish``; the recorder can be reused (``start`` discards the previous run).
    """

    #: the fields it reads (:class:`cosim.observer.Recorder`): the compiled loop may skip others
    fields_read = {ERROR_TOPIC: ("position_error",), FNN_TOPIC: ("n_rules",)}

    def __init__(self) -> None:
        self._info: RunInfo | None = None
        self._e = np.zeros(0)
        self._k = np.zeros(0, dtype=np.int64)
        self._n = 0
        self._last_k = -1
        self._rules = 0.0
        self._width = 0
        self._pos = self._rules_col = -1  # in the row of all channels side by side
        self._pos_ch = self._rules_ch = -1  # channel of each, for sample()
        self._pos_at = self._rules_at = -1  # field in that channel
        #: the run's events so far
        self.events: list[Event] = []
        self.status = "running"
        self.message = ""

    def start(self, info: RunInfo) -> None:
        """Allocate ``n_steps + 1`` error values and find the two fields by name."""
        if info.n_steps < 0:
            raise RecordingError(f"run {info.name!r}: n_steps must be >= 0, got {info.n_steps}")
        self._info = info
        rows = info.n_steps + 1
        self._e = np.empty(rows)
        self._k = np.empty(rows, dtype=np.int64)
        self._n, self._last_k, self._rules = 0, -1, 0.0
        self._pos = self._rules_col = self._pos_ch = self._rules_ch = -1
        col = 0
        for j, ch in enumerate(info.channels):
            if ch.topic == ERROR_TOPIC and "position_error" in ch.fields:
                self._pos_ch, self._pos_at = j, ch.fields.index("position_error")
                self._pos = col + self._pos_at
            if ch.topic == FNN_TOPIC and "n_rules" in ch.fields:
                self._rules_ch, self._rules_at = j, ch.fields.index("n_rules")
                self._rules_col = col + self._rules_at
            col += len(ch.fields)
        self._width = col
        if self._pos < 0:
            raise RecordingError(f"run {info.name!r}: no field position_error on {ERROR_TOPIC}")
        self.events = []
        self.status, self.message = "running", ""

    def sample(self, k: int, values: Sequence[np.ndarray]) -> None:
        """Keep sample ``k``'s position error (and rule count)."""
        n = self._n
        if k <= self._last_k or n >= self._e.size:
            self._refuse(k)
        self._e[n] = values[self._pos_ch][self._pos_at]
        if self._rules_ch >= 0:
            self._rules = values[self._rules_ch][self._rules_at]
        self._k[n] = k
        self._last_k, self._n = k, n + 1

    def sample_block(self, k0: int, block: np.ndarray) -> None:
        """Keep samples ``k0 .. k0 + m - 1`` of an (m, n_fields) block (one row each)."""
        from cosim.recording.memory import check_block

        info = self._info
        if info is None:
            raise RecordingError("sample_block() called before start()")
        k0 = check_block(f"run {info.name!r}", k0, block, self._width)
        if k0 <= self._last_k:
            self._refuse(k0)
        n = self._n
        fit = min(len(block), self._e.size - n)
        if fit:
            self._e[n : n + fit] = block[:fit, self._pos]
            self._k[n : n + fit] = np.arange(k0, k0 + fit)
            if self._rules_col >= 0:
                self._rules = block[fit - 1, self._rules_col]
            self._last_k, self._n = k0 + fit - 1, n + fit
        if fit < len(block):
            self._refuse(k0 + fit)

    def _refuse(self, k: int) -> None:
        info = self._info
        if info is None:
            raise RecordingError("sample() called before start()")
        if self._n >= self._e.size:
            raise RecordingError(
                f"run {info.name!r}: more than n_steps + 1 = {self._e.size} samples")
        raise RecordingError(f"run {info.name!r}: sample k={k} after k={self._last_k}")

    def event(self, event: Event) -> None:
        """Keep a discrete event."""
        self.events.append(event)

    def finish(self, status: str, message: str = "") -> None:
        """Store the final status and message."""
        self.status, self.message = status, message

    @property
    def n_samples(self) -> int:
        """Samples recorded so far."""
        return self._n

    def metrics(self, min_from: float = MIN_FROM_S) -> Metrics:
        """Return the run's :class:`Metrics` (NaN statistics when it has no sample)."""
        info = self._info
        if info is None:
            raise RecordingError("metrics() called before start()")
        n = self._n
        if n == 0:  # e.g. the FMU refused to initialize: no sample, no statistics
            return Metrics(math.nan, math.nan, math.nan, min_from, 0.0, 0, 0)
        t = info.t0 + self._k[:n].astype(np.float64) * info.dt  # as sample_times computes it
        return metrics_of(t, self._e[:n], int(self._rules), min_from)
