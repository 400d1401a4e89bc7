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


class FMUFileError(FMUError, FileNotFoundError):
    """The FMU file named by the user (``AUV6DOF_FMU``) does not exist: a user mistake."""


class RecordingWriteError(RecordingError):
    """Writing a recording failed mid-run (disk full, I/O error); what was flushed stays."""


class LiveViewError(CosimError, OSError):
    """The live view's WebSocket server could not start (e.g. its port is in use)."""


class VerifyError(CosimError, ValueError):
    """``replay --verify`` cannot run as asked (the recording names another FMU): bad input."""


class BadFMUError(FMUError, ValueError):
    """A file given as an FMU is not a readable FMU archive within the bounds: bad input."""


class FMUUnpackError(FMUError):
    """An FMU could not be unpacked for want of room: a failure (exit 1), not bad input.

    A full disk, a quota or a file-size limit is the machine's trouble, not the FMU's.
    """
