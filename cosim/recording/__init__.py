"""Recorders of a co-simulation run and the replay reader.

- :class:`InMemoryRecorder` keeps the run in preallocated numpy arrays.
- :class:`McapRecorder` writes an MCAP file (protobuf messages, Foxglove 3-D topics).
- :func:`read_run` reads an MCAP recording back into the same :class:`~cosim.observer.RunData`.
"""

from __future__ import annotations

from cosim.recording.memory import InMemoryRecorder

__all__ = ["InMemoryRecorder"]
