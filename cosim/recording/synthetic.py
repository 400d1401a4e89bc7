"""A synthetic run for tests and benchmarks of the recorders (no FMU involved).

The channel set is the master's (:data:`cosim.channels.CHANNELS`, 82 doubles in 6
topics); the values are pseudo-random, with NaN, ±Inf and -0.0 planted at fixed samples so
that recordings prove they carry non-finite values.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from cosim.channels import CHANNELS
from cosim.observer import Event, Recorder, RunInfo
from cosim.recording.mcap_records import MAGIC, OP_CHUNK, RECORD_HEAD

__all__ = ["EPOCH_NS", "damage_chunk", "drive", "synthetic_run_info"]

#: 2023-11-14T22:13:20Z, a fixed epoch for synthetic runs [ns].
EPOCH_NS = 1_700_000_000_000_000_000


def synthetic_run_info(n_steps: int = 300, dt: float = 0.01, t0: float = 0.0) -> RunInfo:
    """Return a :class:`RunInfo` with the master's channel set.

    Parameters
    ----------
    n_steps : int
        Planned steps.
    dt : float [s]
        Communication step.
    t0 : float [s]
        Start time.
    """
    s = np.linspace(0.0, 1.0, 3000)
    path = np.c_[200.0 * s, 50.0 * np.sin(2 * np.pi * s), 5.0 * s]
    return RunInfo(
        name="synthetic",
        t0=t0,
        dt=dt,
        n_steps=n_steps,
        epoch_ns=EPOCH_NS,
        channels=CHANNELS,
        metadata={
            "scenario": {"name": "synthetic", "controller": "adaptive", "dt": repr(dt)},
            "versions": {"numpy": np.__version__},
        },
        attachments={
            "scenario.toml": b'name = "synthetic"\ncontroller = "adaptive"\n',
            "modelDescription.xml": b'<?xml version="1.0"?>\n<fmiModelDescription/>\n',
        },
        path_ned=path,
    )


def drive(
    recorders: Sequence[Recorder],
    info: RunInfo,
    n_samples: int | None = None,
    *,
    seed: int = 1,
    event_every: int = 50,
    finish: bool = True,
    on_sample: Callable[[int], None] | None = None,
) -> None:
    """Feed ``n_samples`` samples (default ``n_steps + 1``) of a synthetic run.

    Rows are fresh arrays; sample 3 carries NaN, +Inf, -Inf and -0.0, sample 4 a
    zero state. Every ``event_every`` samples an :class:`Event` is sent (levels
    cycle). With ``finish`` the run ends with ``finish("completed", "done")``.
    ``on_sample(k)`` is called after each sample.
    """
    rng = np.random.default_rng(seed)
    for r in recorders:
        r.start(info)
    n = info.n_steps + 1 if n_samples is None else n_samples
    levels = ("info", "warning", "error", "debug")
    for k in range(n):
        values = [rng.normal(size=len(ch.fields)) for ch in info.channels]
        values[0][:6] *= 0.5  # modest angles
        if k == 3:
            values[1][2], values[2][0], values[2][1], values[3][0] = np.nan, np.inf, -np.inf, -0.0
        if k == 4:
            values[0][:] = 0.0
        for r in recorders:
            r.sample(k, values)
        if event_every and k % event_every == 7:
            ev = Event(k, info.t0 + k * info.dt, levels[(k // event_every) % 4], f"event at k={k}")
            for r in recorders:
                r.event(ev)
        if on_sample is not None:
            on_sample(k)
    if finish:
        for r in recorders:
            r.finish("completed", "done")


def damage_chunk(src: Path, dst: Path, which: int) -> None:
    """Copy an MCAP file with one bit flipped in the compressed data of chunk ``which``.

    Parameters
    ----------
    src, dst : Path
        Source recording and damaged copy.
    which : int
        Index of the chunk record to damage (0 = first).
    """
    data = bytearray(Path(src).read_bytes())
    pos, seen, head = len(MAGIC), 0, RECORD_HEAD.size
    while pos + head <= len(data):
        op, length = RECORD_HEAD.unpack_from(data, pos)
        if op == OP_CHUNK:
            if seen == which:
                data[pos + head + length // 2] ^= 0x01
                Path(dst).write_bytes(bytes(data))
                return
            seen += 1
        pos += head + length
    raise ValueError(f"{src}: has no chunk number {which}")
