"""Co-simulation master for the AUV6DOF plant FMU.

The plant FMU (FMI 2.0, and its FMI 3.0 twin) is built from ``fmu_src/`` and installed
inside this package; :func:`fmu_path` finds it.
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
#: The FMU file and its environment override per FMI version (both built from fmu_src/).
FMU_FILES = {"2.0": (FMU_FILENAME, FMU_ENV_VAR), "3.0": ("AUV6DOF-fmi3.fmu", "AUV6DOF_FMU3")}


def fmu_path(fmi_version: str = "2.0") -> Path:
    """Return the path of the installed plant FMU of an FMI version.

    Parameters
    ----------
    fmi_version : {"2.0", "3.0"}
        ``"2.0"`` gives ``AUV6DOF.fmu``, ``"3.0"`` its FMI 3.0 twin ``AUV6DOF-fmi3.fmu``.

    Lookup order: the environment variable (``AUV6DOF_FMU``, ``AUV6DOF_FMU3`` for 3.0: a
    developer's fresh ``cmake --build`` output), the file next to this module, then the copy
    that ``pip install`` put into the installed ``auv-cosim`` distribution (found even when
    a source checkout of :mod:`cosim` shadows the installed package).

    Raises
    ------
    FMUFileError
        If ``AUV6DOF_FMU`` (``AUV6DOF_FMU3`` for 3.0) names a file that does not exist (a
        user error).
    FMUError
        If the version is unknown or no FMU is found; the message says how to build one.
    """
    if fmi_version not in FMU_FILES:
        raise FMUError(f"fmi_version must be one of {', '.join(FMU_FILES)}, not {fmi_version!r}")
    filename, env_var = FMU_FILES[fmi_version]
    override = os.environ.get(env_var)
    if override:
        path = Path(override)
        if not path.is_file():
            raise FMUFileError(f"{env_var}={override!r} does not name an existing file")
        return path.resolve()
    local = Path(__file__).with_name(filename)
    if local.is_file():
        return local
    try:
        dist = metadata.distribution("auv-cosim")
        installed = Path(str(dist.locate_file(f"cosim/{filename}")))
        if installed.is_file():
            return installed.resolve()
    except metadata.PackageNotFoundError:
        pass
    raise FMUError(
        f"{filename} not found: install the project with `pip install .` "
        f"or point {env_var} at a built FMU (cmake -S fmu_src -B build && cmake --build build)"
    )
