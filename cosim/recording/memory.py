"""In-memory recorder: preallocated arrays, one per channel.

The master hands one float64 row per channel at every sample; the rows are copied into
arrays of ``n_steps + 1`` rows allocated at :meth:`InMemoryRecorder.start`, so the
per-sample path does not allocate. :meth:`InMemoryRecorder.data` returns the
:class:`~cosim.observer.RunData` trimmed to the samples actually recorded.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cosim.errors import RecordingError
from cosim.observer import Event, RunData, RunInfo

__all__ = ["InMemoryRecorder", "sample_times"]


def sample_times(info: RunInfo, k: np.ndarray) -> np.ndarray:
    """Return the simulation times [s] of samples ``k``, ``t0 + k·dt``.

    Parameters
    ----------
    info : RunInfo
        The run's declaration.
    k : (n,) ndarray of int
        Sample indices.

    Returns
    -------
    (n,) ndarray [s]
    """
    return info.t0 + np.asarray(k, dtype=np.float64) * info.dt


class InMemoryRecorder:
    """Keep every sample of a run in preallocated numpy arrays.

    Calls arrive in the order ``start``, (``sample`` | ``event``)*, ``finish``;
    samples must come with increasing ``k`` (``0 <= k <= n_steps``), one row per
    channel. The recorder can be reused: ``start`` discards the previous run.
    """

    def __init__(self) -> None:
        self._info: RunInfo | None = None
        self._buffers: list[np.ndarray] = []
        self._k = np.zeros(0, dtype=np.int64)
        self._n = 0
        self._events: list[Event] = []
        self._status = "running"
        self._message = ""

    @property
    def info(self) -> RunInfo | None:
        """The :class:`RunInfo` of the current run, or None before ``start``."""
        return self._info

    @property
    def n_samples(self) -> int:
        """Number of samples recorded so far."""
        return self._n

    def start(self, info: RunInfo) -> None:
        """Allocate ``n_steps + 1`` rows per channel for the run ``info``."""
        if info.n_steps < 0:
            raise RecordingError(f"run {info.name!r}: n_steps must be >= 0, got {info.n_steps}")
        rows = info.n_steps + 1
        self._info = info
        self._buffers = [np.empty((rows, len(ch.fields)), dtype=np.float64) for ch in info.channels]
        self._k = np.empty(rows, dtype=np.int64)
        self._n = 0
        self._events = []
        self._status = "running"
        self._message = ""

    def sample(self, k: int, values: Sequence[np.ndarray]) -> None:
        """Copy sample ``k``; ``values[i]`` is the (n_fields,) row of ``channels[i]``."""
        n = self._n
        if self._info is None:
            raise RecordingError("sample() called before start()")
        if n >= self._k.shape[0]:
            raise RecordingError(
                f"run {self._info.name!r}: more than n_steps + 1 = {self._k.shape[0]} samples"
            )
        if n and k <= self._k[n - 1]:
            raise RecordingError(
                f"run {self._info.name!r}: sample k={k} after k={int(self._k[n - 1])}"
            )
        for buf, row in zip(self._buffers, values, strict=True):
            buf[n] = row
        self._k[n] = k
        self._n = n + 1

    def event(self, event: Event) -> None:
        """Keep a discrete event."""
        self._events.append(event)

    def finish(self, status: str, message: str = "") -> None:
        """Store the final status ("completed", "interrupted", "failed") and message."""
        self._status = status
        self._message = message

    def data(self) -> RunData:
        """Return the run's arrays trimmed to the recorded samples (copies).

        Returns
        -------
        RunData
            ``t`` is (n,) [s], ``signals[topic]`` is (n, n_fields); ``status`` is
            "running" if ``finish`` was not called yet.
        """
        info = self._info
        if info is None:
            raise RecordingError("data() called before start()")
        n = self._n
        return RunData(
            t=sample_times(info, self._k[:n]),
            signals={
                ch.topic: buf[:n].copy()
                for ch, buf in zip(info.channels, self._buffers, strict=True)
            },
            fields={ch.topic: tuple(ch.fields) for ch in info.channels},
            events=list(self._events),
            metadata={name: dict(rec) for name, rec in info.metadata.items()},
            status=self._status,
            message=self._message,
        )
