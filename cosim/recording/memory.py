"""In-memory recorder: preallocated arrays, one per channel.

The master hands one float64 row per channel at every sample; the rows are copied into
arrays of ``n_steps + 1`` rows allocated at :meth:`InMemoryRecorder.start`, so the
per-sample path does not allocate. :meth:`InMemoryRecorder.data` returns the
:class:`~cosim.observer.RunData` trimmed to the samples actually recorded. A run whose
arrays would exceed :data:`MAX_MEMORY_BYTES` is refused at ``start`` (and a scenario
asking for one already at load time, see :mod:`cosim.limits`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from cosim.errors import RecordingError
from cosim.observer import Event, RunData, RunInfo

__all__ = [
    "MAX_MEMORY_BYTES",
    "InMemoryRecorder",
    "check_block",
    "memory_bytes",
    "sample_times",
]

#: Largest in-memory recording [B]: 8 GiB, 12.9 M samples of the master's 82 fields.
MAX_MEMORY_BYTES = 8 * 2**30


def memory_bytes(n_steps: float, channels: Sequence[Any]) -> float:
    """Return the bytes :meth:`InMemoryRecorder.start` allocates for ``n_steps`` steps.

    One float64 per field and sample plus the int64 sample index; ``n_steps`` may be a
    float (an estimate, possibly inf) so the check never builds a huge integer.
    """
    per_sample = 8 * (sum(len(ch.fields) for ch in channels) + 1)
    return (float(n_steps) + 1.0) * per_sample if math.isfinite(n_steps) else math.inf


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


def check_block(where: str, k0: object, block: object, n_fields: int) -> int:
    """Check the arguments of a recorder's ``sample_block``; return ``k0`` as an int.

    Parameters
    ----------
    where : str
        What the error messages start with (the recording).
    k0 : int
        Sample index of the first row.
    block : (m, n_fields) ndarray
        Must be float64 and C-contiguous.
    n_fields : int
        The channels' fields in all.

    Raises
    ------
    RecordingError
        Naming what is wrong.
    """
    if isinstance(k0, bool) or not isinstance(k0, int | np.integer):
        raise RecordingError(f"{where}: sample_block k0 must be an integer, got {k0!r}")
    if not isinstance(block, np.ndarray):
        raise RecordingError(
            f"{where}: sample_block needs a numpy array, got {type(block).__name__}"
        )
    if block.ndim != 2 or block.shape[1] != n_fields:
        raise RecordingError(
            f"{where}: sample_block needs shape (m, {n_fields}) (one row per sample, the "
            f"channels' fields side by side), got {block.shape}"
        )
    if block.dtype != np.float64:
        raise RecordingError(f"{where}: sample_block needs float64 values, got {block.dtype}")
    if not block.flags.c_contiguous:
        raise RecordingError(
            f"{where}: sample_block needs a C-contiguous block (np.ascontiguousarray)"
        )
    return int(k0)


class InMemoryRecorder:
    """Keep every sample of a run (or every ``every``-th one) in preallocated numpy arrays.

    Calls arrive in the order ``start``, (``sample`` | ``event``)*, ``finish``;
    samples must come with increasing ``k`` (``0 <= k <= n_steps``), one row per
    channel. The recorder can be reused: ``start`` discards the previous run.

    Parameters
    ----------
    every : int, optional
        Keep the run's 1st, (1 + every)-th, ... sample and its last one (what figures
        need: the rows of a full-length run are 150 MB, every 10th 15 MB); 1 keeps all.
    """

    def __init__(self, every: int = 1) -> None:
        if not (isinstance(every, int) and not isinstance(every, bool) and every >= 1):
            raise RecordingError(f"InMemoryRecorder: every must be an integer >= 1, got {every!r}")
        #: the stride of the samples kept
        self.every = every
        #: a held copy of the latest sample not on the stride (kept at finish if it is last)
        self._tail = np.zeros(0)
        self._tail_k = -1
        self._seen = 0
        self._info: RunInfo | None = None
        self._table = np.zeros((0, 0))
        self._columns: list[slice] = []
        self._rows = 0
        self._last_k = -1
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
        """Number of samples recorded so far (kept ones, with ``every`` > 1)."""
        return self._n + (self._tail_k >= 0)

    def start(self, info: RunInfo) -> None:
        """Allocate ``n_steps + 1`` rows per channel for the run ``info``."""
        if info.n_steps < 0:
            raise RecordingError(f"run {info.name!r}: n_steps must be >= 0, got {info.n_steps}")
        need = memory_bytes(info.n_steps, info.channels)
        if need > MAX_MEMORY_BYTES:
            raise RecordingError(
                f"run {info.name!r}: {info.n_steps} steps need {need / 2**30:.3g} GiB in memory; "
                f"the limit is {MAX_MEMORY_BYTES / 2**30:g} GiB (MAX_MEMORY_BYTES)"
            )
        every = self.every
        rows = info.n_steps // every + 2 if every > 1 else info.n_steps + 1
        self._info = info
        widths = [len(ch.fields) for ch in info.channels]
        ends = np.cumsum([0, *widths]).tolist()
        # one row per sample, the channels side by side: a sample is one copy
        self._table = np.empty((rows, ends[-1]), dtype=np.float64)
        self._columns = [slice(a, b) for a, b in zip(ends[:-1], ends[1:], strict=True)]
        self._rows = rows
        self._last_k = -1
        self._k = np.empty(rows, dtype=np.int64)
        self._n = 0
        self._seen = 0
        self._tail = np.empty(ends[-1]) if every > 1 else np.zeros(0)
        self._tail_k = -1
        self._events = []
        self._status = "running"
        self._message = ""

    def sample(self, k: int, values: Sequence[np.ndarray]) -> None:
        """Copy sample ``k``; ``values[i]`` is the (n_fields,) row of ``channels[i]``."""
        if self.every > 1:
            self._sample_strided(k, values)
            return
        n = self._n
        if k <= self._last_k or n >= self._rows:
            self._refuse(k)
        try:
            np.concatenate(values, out=self._table[n])
        except (ValueError, TypeError) as exc:
            raise RecordingError(self._shape_problem(values) or f"bad sample k={k}: {exc}") from exc
        self._k[n] = k
        self._last_k = k
        self._n = n + 1

    def sample_block(self, k0: int, block: np.ndarray) -> None:
        """Copy samples ``k0 .. k0 + m - 1``: row i of ``block`` is sample ``k0 + i``.

        ``block`` is a C-contiguous (m, n_fields) float64 array, the channels' fields
        side by side; the same as calling :meth:`sample` for each row (rows past
        ``n_steps + 1`` samples are refused after the ones that fit are kept).
        """
        info = self._info
        if info is None:
            raise RecordingError("sample_block() called before start()")
        k0 = check_block(f"run {info.name!r}", k0, block, self._table.shape[1])
        if self.every > 1:
            self._block_strided(k0, block)
            return
        if k0 <= self._last_k:
            self._refuse(k0)
        n = self._n
        fit = min(len(block), self._rows - n)
        self._table[n : n + fit] = block[:fit]
        self._k[n : n + fit] = np.arange(k0, k0 + fit)
        if fit:
            self._last_k = k0 + fit - 1
        self._n = n + fit
        if fit < len(block):
            self._refuse(k0 + fit)

    def _sample_strided(self, k: int, values: Sequence[np.ndarray]) -> None:
        # every > 1: sample number _seen is kept if it is on the stride, else held as the tail
        info = self._info
        if info is None or k <= self._last_k or self._seen > info.n_steps:
            self._refuse(k)
        n = self._n
        on_stride = self._seen % self.every == 0
        try:
            np.concatenate(values, out=self._table[n] if on_stride else self._tail)
        except (ValueError, TypeError) as exc:
            raise RecordingError(self._shape_problem(values) or f"bad sample k={k}: {exc}") from exc
        if on_stride:
            self._k[n] = k
            self._n = n + 1
            self._tail_k = -1
        else:
            self._tail_k = k
        self._last_k = k
        self._seen += 1

    def _block_strided(self, k0: int, block: np.ndarray) -> None:
        assert self._info is not None
        if k0 <= self._last_k:
            self._refuse(k0)
        fit = min(len(block), self._info.n_steps + 1 - self._seen)
        if fit > 0:
            first = -self._seen % self.every  # the block's first row on the stride
            kept = block[first:fit:self.every]
            n, m = self._n, len(kept)
            self._table[n : n + m] = kept
            self._k[n : n + m] = np.arange(k0 + first, k0 + fit, self.every)
            self._n = n + m
            last = fit - 1
            if (self._seen + last) % self.every:  # the last row is not on the stride
                self._tail[:] = block[last]
                self._tail_k = k0 + last
            else:
                self._tail_k = -1
            self._last_k = k0 + last
            self._seen += fit
        if fit < len(block):
            self._refuse(k0 + max(fit, 0))

    def _refuse(self, k: int) -> None:
        info = self._info
        if info is None:
            raise RecordingError("sample() called before start()")
        if (self._seen if self.every > 1 else self._n) > info.n_steps:
            raise RecordingError(
                f"run {info.name!r}: more than n_steps + 1 = {info.n_steps + 1} samples"
            )
        raise RecordingError(f"run {info.name!r}: sample k={k} after k={self._last_k}")

    def _shape_problem(self, values: Sequence[np.ndarray]) -> str:
        assert self._info is not None
        chans = self._info.channels
        if len(values) != len(chans):
            return f"expected {len(chans)} channel rows, got {len(values)}"
        for ch, row in zip(chans, values, strict=True):
            if np.shape(row) != (len(ch.fields),):
                return f"channel {ch.topic} expects shape ({len(ch.fields)},), got {np.shape(row)}"
        return ""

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
        if self._tail_k >= 0:  # every > 1: the last sample, off the stride (row n is free)
            self._table[n] = self._tail
            self._k[n] = self._tail_k
            n += 1
        return RunData(
            t=sample_times(info, self._k[:n]),
            signals={
                ch.topic: self._table[:n, cols].copy()
                for ch, cols in zip(info.channels, self._columns, strict=True)
            },
            fields={ch.topic: tuple(ch.fields) for ch in info.channels},
            events=list(self._events),
            metadata={name: dict(rec) for name, rec in info.metadata.items()},
            status=self._status,
            message=self._message,
        )
