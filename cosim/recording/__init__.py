"""Recorders of a co-simulation run and the replay reader.

- :class:`InMemoryRecorder` keeps the run in preallocated numpy arrays.
- :class:`McapRecorder` writes an MCAP file (protobuf messages, Foxglove 3-D topics).
- :func:`read_run` reads an MCAP recording back into the same :class:`~cosim.observer.RunData`.
"""

from __future__ import annotations

from cosim.recording.mcap_writer import McapRecorder
from cosim.recording.memory import InMemoryRecorder
from cosim.recording.reader import read_run

__all__ = ["InMemoryRecorder", "McapRecorder", "read_run"]
