"""Co-simulation master for the AUV6DOF plant FMU.

The plant FMU is built from ``fmu_src/`` and installed inside this package;
:func:`fmu_path` finds it.
"""

from __future__ import annotations

import os
from importlib import metadata
from pathlib import Path

from cosim.errors import CosimError, FMUError, FMUFileError, RecordingError, ScenarioError

__all__ = [
    "CosimError",
    "FMUError",
    "FMUFileError",
    "RecordingError",
    "ScenarioError",
    "__version__",
    "fmu_path",
]

try:
    __version__ = metadata.version("auv-cosim")
except metadata.PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"

FMU_FILENAME = "AUV6DOF.fmu"
FMU_ENV_VAR = "AUV6DOF_FMU"


def fmu_path() -> Path:
    """Return the path of the installed ``AUV6DOF.fmu``.

    Lookup order: the ``AUV6DOF_FMU`` environment variable (a developer's fresh
    ``cmake --build`` output), the file next to this module, then the copy that
    ``pip install`` put into the installed ``auv-cosim`` distribution (found even when
    a source checkout of :mod:`cosim` shadows the installed package).

    Raises
    ------
    FMUFileError
        If ``AUV6DOF_FMU`` names a file that does not exist (a user error).
    FMUError
        If no FMU is found; the message says how to build one.
    """
    override = os.environ.get(FMU_ENV_VAR)
    if override:
        path = Path(override)
        if not path.is_file():
            raise FMUFileError(f"{FMU_ENV_VAR}={override!r} does not name an existing file")
        return path.resolve()
    local = Path(__file__).with_name(FMU_FILENAME)
    if local.is_file():
        return local
    try:
        dist = metadata.distribution("auv-cosim")
        installed = Path(str(dist.locate_file(f"cosim/{FMU_FILENAME}")))
        if installed.is_file():
            return installed.resolve()
    except metadata.PackageNotFoundError:
        pass
    raise FMUError(
        f"{FMU_FILENAME} not found: install the project with `pip install .` "
        f"or point {FMU_ENV_VAR} at a built FMU (cmake -S fmu_src -B build && cmake --build build)"
    )
