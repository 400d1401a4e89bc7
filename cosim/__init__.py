"""Co-simulation master for the AUV6DOF plant FMU.

The FMUs (the plant AUV6DOF, the controller AUVController and the mission AUVMission; FMI 2.0
and FMI 3.0 each) are built from ``fmu_src/`` and installed inside this package;
:func:`fmu_path` finds them.
"""

from __future__ import annotations

import functools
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
#: The plant's FMU file and its environment override per FMI version (both built from fmu_src/).
FMU_FILES = {"2.0": (FMU_FILENAME, FMU_ENV_VAR), "3.0": ("AUV6DOF-fmi3.fmu", "AUV6DOF_FMU3")}
#: Every model's FMU files and overrides per FMI version: the plant, the FNN/PD controller and
#: the mission (reference path and ocean current), all built from fmu_src/.
MODEL_FMU_FILES = {
    "plant": FMU_FILES,
    "controller": {"2.0": ("AUVController.fmu", "AUV_CONTROLLER_FMU"),
                   "3.0": ("AUVController-fmi3.fmu", "AUV_CONTROLLER_FMU3")},
    "mission": {"2.0": ("AUVMission.fmu", "AUV_MISSION_FMU"),
                "3.0": ("AUVMission-fmi3.fmu", "AUV_MISSION_FMU3")},
}


@functools.cache
def _installed_file(filename: str) -> Path | None:
    """Return the file ``cosim/<filename>`` of the installed ``auv-cosim`` distribution, or None.

    Cached: finding the distribution scans ``sys.path`` (about 0.2 ms), and loading a
    1000-run study asks for the FMU's path 30 times a run from a source checkout.
    """
    try:
        dist = metadata.distribution("auv-cosim")
    except metadata.PackageNotFoundError:
        return None
    return Path(str(dist.locate_file(f"cosim/{filename}"))).resolve()


def fmu_path(fmi_version: str = "2.0", model: str = "plant") -> Path:
    """Return the path of an installed FMU of an FMI version.

    Parameters
    ----------
    fmi_version : {"2.0", "3.0"}
        ``"2.0"`` gives ``AUV6DOF.fmu``, ``"3.0"`` its FMI 3.0 twin ``AUV6DOF-fmi3.fmu`` (for
        the other models ``AUVController[-fmi3].fmu``, ``AUVMission[-fmi3].fmu``).
    model : {"plant", "controller", "mission"}
        Which FMU: the plant (default), the controller or the mission.

    Lookup order: the environment variable (``AUV6DOF_FMU``, ``AUV6DOF_FMU3`` for 3.0;
    ``AUV_CONTROLLER_FMU[3]``, ``AUV_MISSION_FMU[3]``: a developer's fresh ``cmake --build``
    output), the file next to this module, then the copy that ``pip install`` put into the
    installed ``auv-cosim`` distribution (found even when a source checkout of :mod:`cosim`
    shadows the installed package).

    Raises
    ------
    FMUFileError
        If the environment variable names a file that does not exist (a user error).
    FMUError
        If the version or model is unknown or no FMU is found; the message says how to build one.
    """
    if model not in MODEL_FMU_FILES:
        raise FMUError(f"model must be one of {', '.join(MODEL_FMU_FILES)}, not {model!r}")
    files = MODEL_FMU_FILES[model]
    if fmi_version not in files:
        raise FMUError(f"fmi_version must be one of {', '.join(files)}, not {fmi_version!r}")
    filename, env_var = files[fmi_version]
    override = os.environ.get(env_var)
    if override:
        path = Path(override)
        if not path.is_file():
            raise FMUFileError(f"{env_var}={override!r} does not name an existing file")
        return path.resolve()
    local = Path(__file__).with_name(filename)
    if local.is_file():
        return local
    installed = _installed_file(filename)
    if installed is not None and installed.is_file():
        return installed
    raise FMUError(
        f"{filename} not found: install the project with `pip install .` "
        f"or point {env_var} at a built FMU (cmake -S fmu_src -B build && cmake --build build)"
    )
