"""The observer interface between the master and its recorders.

The master declares its signal *channels* once in :class:`RunInfo` and then hands one
row of values per channel to every recorder at each sample. Recorders (the in-memory
one, the MCAP writer) implement :class:`Recorder`; reading a recording back gives the
same :class:`RunData` that the in-memory recorder builds during a live run, so plots
and tables work from either.

Sample convention: sample ``k`` is taken at ``t_k = t0 + k·dt`` and holds the
measurement y_k, the reference r_k and the control u_k computed from them (u_k is
what the plant receives over [t_k, t_k+1)). A run of ``n_steps`` steps has
``n_steps + 1`` samples; the last control is computed but not applied.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

#: Topic of the vehicle state; its first 12 fields are eta (x, y, z, phi, theta, psi)
#: and nu (u, v, w, p, q, r). Recorders derive the 3-D pose from it.
STATE_TOPIC = "/auv/state"
STATE_FIELDS_PREFIX = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")


@dataclass(frozen=True)
class Channel:
    """One signal group: a topic and the names of its float64 fields, in order."""

    topic: str
    fields: tuple[str, ...]


@dataclass(frozen=True)
class Event:
    """A discrete event of a run (rule added, warning, error)."""

    k: int
    t: float
    level: str  # "debug" | "info" | "warning" | "error" | "fatal"
    message: str


@dataclass(frozen=True)
class RunInfo:
    """What a recorder learns at the start of a run.

    Attributes
    ----------
    name : str
        Run name (scenario name).
    t0, dt : float
        Start time and communication step [s]; sample k is at t0 + k·dt.
    n_steps : int
        Planned number of steps (the run may end earlier).
    epoch_ns : int
        Fixed epoch [ns] added to simulation time to form MCAP log times.
    channels : tuple of Channel
        The signal groups, ``channels[0]`` being :data:`STATE_TOPIC`.
    metadata : dict of str to dict of str to str
        Named metadata records (scenario, versions, FMU GUID, ...).
    attachments : dict of str to bytes
        Named files to embed (scenario TOML, modelDescription.xml).
    path_ned : (N, 3) ndarray [m]
        The planned path as a NED polyline, for display.
    """

    name: str
    t0: float
    dt: float
    n_steps: int
    epoch_ns: int
    channels: tuple[Channel, ...]
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    path_ned: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def time_ns(self, k: int) -> int:
        """Log time of sample k in integer nanoseconds (epoch + t0 + k·dt)."""
        return self.epoch_ns + round(self.t0 * 1e9) + k * round(self.dt * 1e9)


class Recorder(Protocol):
    """Observer of a run. Calls arrive in the order start, (sample | event)*, finish.

    Optional: ``sample_block(k0, block)``, samples ``k0 .. k0 + m - 1`` at once. ``block``
    is a C-contiguous (m, n_fields) float64 array, one row per sample, whose columns are
    the fields of ``info.channels`` side by side in channel order (row i holds the
    ``values`` that ``sample(k0 + i, values)`` would get, concatenated). It must record
    what those m ``sample`` calls would (``McapRecorder`` writes the same file, except
    that its wall-clock flush check runs once per block) and refuse a ``k0`` not after
    the last sample and a block of the wrong shape, dtype or layout with a
    ``RecordingError``. A recorder without ``sample_block`` gets one ``sample`` call
    per row, so the method is not part of this protocol; ``InMemoryRecorder`` and
    ``McapRecorder`` have it.

    Optional: ``fields_read``, a mapping topic -> the field names the recorder reads (the
    metrics' recorder reads two). When every recorder of a run has one, the compiled loop
    may leave the other fields of its rows uncomputed (today |s|, ``/auv/error`` field
    ``s_norm``: 7 % of a metrics-only run's time); a recorder without it gets every field.
    """

    def start(self, info: RunInfo) -> None:
        """Begin a run."""

    def sample(self, k: int, values: Sequence[np.ndarray]) -> None:
        """Record sample k; ``values[i]`` has the fields of ``info.channels[i]``."""

    def event(self, event: Event) -> None:
        """Record a discrete event."""

    def finish(self, status: str, message: str = "") -> None:
        """End the run; status is "completed", "interrupted" or "failed"."""


@dataclass
class RunData:
    """The arrays of one run, from a live run or read back from a recording.

    Attributes
    ----------
    t : (n,) ndarray [s]
        Sample times.
    signals : dict of str to (n, n_fields) ndarray
        One array per topic, columns in the order of ``fields[topic]``.
    fields : dict of str to tuple of str
    events : list of Event
    metadata : dict of str to dict of str to str
    status : str
        "completed", "interrupted", "failed", or "truncated" for a recovered file.
    message : str
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    fields: dict[str, tuple[str, ...]]
    events: list[Event]
    metadata: dict[str, dict[str, str]]
    status: str
    message: str = ""

    def column(self, topic: str, name: str) -> np.ndarray:
        """Return one field of one topic as an (n,) array."""
        try:
            j = self.fields[topic].index(name)
        except (KeyError, ValueError):
            raise KeyError(f"no field {name!r} on topic {topic!r}") from None
        return self.signals[topic][:, j]
