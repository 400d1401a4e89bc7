"""Exceptions of the :mod:`controllers` package.

Every error a caller can cause derives from :class:`ControllerError` and from the built-in
exception it means, so callers may catch either (``except ValueError`` works).
"""


class ControllerError(Exception):
    """Base class of every error raised by :mod:`controllers`."""


class ConfigError(ControllerError, ValueError):
    """A controller or network option is invalid; the message names the option."""


class MeasurementError(ControllerError, ValueError):
    """A step input (time, measurement or reference) is invalid; the message names it."""
