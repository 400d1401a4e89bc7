"""Exceptions of the co-simulation package.

Every error a user can cause derives from :class:`CosimError` and from the built-in
exception it means, so callers may catch either.
"""


class CosimError(Exception):
    """Base class of every error raised by :mod:`cosim`."""


class ScenarioError(CosimError, ValueError):
    """A scenario (TOML file or Python object) is invalid; the message names the key."""


class FMUError(CosimError, RuntimeError):
    """The plant FMU returned an error status or could not be loaded."""


class RecordingError(CosimError, OSError):
    """A recording could not be written or read."""
