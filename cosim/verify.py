"""Replay verification: re-drive the FMU open loop with a recording's tau and current.

The plant is deterministic, so feeding it the recorded inputs from the recorded initial
state must reproduce the recorded motion (every ``/auv/state`` field) to rounding:
:data:`TOLERANCE` is 1e-9 (absolute, SI units), and exact equality is expected.

Which FMU is loaded is the caller's word only: the one passed as ``fmu`` or the installed one.
A recording is a file someone may hand over, and loading an FMU runs its native code, so a
path read from the recording is never opened. When the recording says it was made with
another FMU (its ``fmu.sha256``, or a ``plant.fmu`` path with no digest) and no FMU was named,
:class:`~cosim.errors.VerifyError` says which FMU the recording asks for and how to pass it.
The recorded plant parameters and variable names are values, checked before use.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers import protocol as R
from cosim.channels import (
    CONTROL_TOPIC,
    CURRENT_TOPIC,
    ETA_NAMES,
    IN_CURRENT_DIRECTION,
    IN_CURRENT_SPEED,
    IN_TAU,
    NU_NAMES,
    STATE_TOPIC,
    channels_for,
)
from cosim.errors import RecordingError, VerifyError
from cosim.observer import RunData
from cosim.plant_fmu import PlantFMU

__all__ = ["TOLERANCE", "Verification", "verify_run"]

TOLERANCE = 1e-9
_TAU = R.CONTROL_FIELDS[R.TAU : R.TAU + 6]


@dataclass(frozen=True)
class Verification:
    """Result of :func:`verify_run`.

    Attributes
    ----------
    max_deviation : float
        max |recorded − re-driven| over every state field and sample (SI units).
    worst_field : str
        The ``/auv/state`` field where it occurs.
    worst_t : float
        Its time [s].
    n_steps : int
        Steps re-driven.
    same_fmu : bool or None
        Whether the FMU file is the one the run was recorded with (SHA-256 in the
        recording's ``fmu`` metadata); None if the recording does not say. Another build
        of the same model may differ in the last bits (~1e-14).
    """

    max_deviation: float
    worst_field: str
    worst_t: float
    n_steps: int
    same_fmu: bool | None = None


def verify_run(data: RunData, fmu: str | Path | None = None) -> Verification:
    """Re-drive the plant with the recorded inputs and compare the recorded states.

    Sample k's control (``/auv/control`` tau) and current (``/environment/current``
    speed, direction) are applied over [t_k, t_k+1) from the state of sample 0, with
    the step h of the run's metadata (``run.dt``), exactly as the master did; a run with
    ``run.coupling = "jacobi"`` got sample k-1's tau there (0 over the first step).

    Parameters
    ----------
    data : RunData
        A recording read back (or a live run).
    fmu : str or Path, optional
        The FMU file to load, or ``"2.0"`` / ``"3.0"`` for the installed one of that FMI
        version; default: the installed one of the FMI version the run was recorded with
        (:func:`cosim.fmu_path`, the ``fmu.fmi_version`` metadata; 2.0 if absent). Never a
        path read from the recording. The recorded plant parameters and variable names are
        applied either way.

    Returns
    -------
    Verification

    Raises
    ------
    RecordingError
        If the recording lacks the channels or the step size needed, was recorded with
        ``every`` > 1, or its plant settings are not tables of the right types.
    VerifyError
        If no ``fmu`` is given and the recording was made with another FMU than the
        installed one (the message names it and says to pass it).
    """
    try:
        state = data.signals[STATE_TOPIC]
        tau = np.column_stack([data.column(CONTROL_TOPIC, n) for n in _TAU])
        speed = data.column(CURRENT_TOPIC, "speed")
        direction = data.column(CURRENT_TOPIC, "direction")
        eta0 = np.array([data.column(STATE_TOPIC, n)[0] for n in ETA_NAMES])
        nu0 = np.array([data.column(STATE_TOPIC, n)[0] for n in NU_NAMES])
    except KeyError as exc:
        raise RecordingError(f"cannot verify: the recording lacks {exc}") from None
    try:
        h = float(data.metadata["run"]["dt"])
        t0 = float(data.metadata["run"].get("t0", "0.0"))
    except (KeyError, ValueError):
        raise RecordingError("cannot verify: the recording has no run.dt metadata") from None
    if data.metadata["run"].get("coupling") == "jacobi":  # the plant got the previous tau
        tau = np.vstack([np.zeros((1, 6)), tau[:-1]])
    fields = data.fields[STATE_TOPIC]
    t = np.asarray(data.t, float)
    k = np.rint((t - t0) / h).astype(np.int64)
    n = t.size
    stride = np.diff(k)
    if n > 1 and stride[0] > 1 and (stride == stride[0]).all():
        raise RecordingError(
            f"cannot verify: the file holds every {int(stride[0])}th sample only (recorded "
            "with --every); --verify re-drives every step and needs a file recorded with "
            "--every 1"
        )
    steps = 0
    parameters, variables = _plant_settings(data)
    fmu = _chosen_fmu(data, fmu)
    with PlantFMU(fmu, parameters=parameters, variables=variables) as plant:
        if channels_for(plant.output_names)[0].fields != tuple(fields):
            raise RecordingError(f"cannot verify: the outputs of {plant.path.name} are not the "
                                 f"recorded {STATE_TOPIC} fields")
        plant.initialize(t0, eta0, nu0)
        y = plant.read()
        dev = np.abs(y - state[0])
        j = int(np.argmax(dev))
        worst = (float(dev[j]), fields[j], float(t[0]))
        inputs = plant.inputs
        for i in range(n - 1):
            if k[i + 1] != k[i] + 1:
                raise RecordingError(
                    f"cannot verify: samples {int(k[i])} and {int(k[i + 1])} are not consecutive"
                )
            inputs[IN_TAU : IN_TAU + 6] = tau[i]
            inputs[IN_CURRENT_SPEED] = speed[i]
            inputs[IN_CURRENT_DIRECTION] = direction[i]
            y = plant.exchange_and_step(t0 + int(k[i]) * h, h)
            steps += 1
            dev = np.abs(y - state[i + 1])
            j = int(np.argmax(dev))
            if not dev[j] <= worst[0]:
                worst = (float(dev[j]), fields[j], float(t[i + 1]))
        recorded = data.metadata.get("fmu", {}).get("sha256")
        same = None if not recorded else recorded == plant.sha256
    return Verification(worst[0], worst[1], worst[2], steps, same)


def _sha256_of(path: Path) -> str:
    import hashlib

    with path.open("rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def _chosen_fmu(data: RunData, fmu: str | Path | None) -> Path:
    """Return the FMU file to load: the caller's, or the installed one it may stand for.

    Refuses (before anything is loaded) an implicit choice the recording disagrees with.
    """
    from cosim import FMU_FILES, fmu_path

    recorded = data.metadata.get("fmu", {})
    if fmu is not None:  # the user's word: a differing build only gets a note (same_fmu)
        return fmu_path(str(fmu)) if str(fmu) in FMU_FILES else Path(fmu)
    version = str(recorded.get("fmi_version", "2.0"))
    path = fmu_path(version if version in FMU_FILES else "2.0")
    want_sha = str(recorded.get("sha256", ""))
    want_path = str(data.metadata.get("plant", {}).get("fmu", ""))
    differs = (want_sha != _sha256_of(path)) if want_sha else bool(want_path)
    if differs:
        name = want_path or str(recorded.get("file", "")) or "another FMU"
        digest = f" (SHA-256 {want_sha[:16]}...)" if want_sha else ""
        raise VerifyError(
            f"cannot verify: the recording was made with the FMU {name!r}{digest}, not the "
            f"installed {path.name}; an FMU named by a recording is never loaded: pass the "
            "one to re-drive with --fmu PATH"
        )
    return path


def _plant_settings(data: RunData) -> tuple[dict[str, Any], dict[str, str]]:
    """Return the recorded (parameters, variables) of the run's plant, checked for type."""
    import json

    rec = data.metadata.get("plant", {})
    try:
        parameters = json.loads(rec.get("parameters", "{}"))
        variables = json.loads(rec.get("variables", "{}"))
    except ValueError:
        raise RecordingError("cannot verify: the recording's plant metadata is not JSON") from None
    if not isinstance(parameters, dict) or not all(
            isinstance(v, int | float) for v in parameters.values()):  # bool is an int
        raise RecordingError("cannot verify: the recording's plant.parameters is not a table "
                             "of numbers and booleans")
    if not isinstance(variables, dict) or not all(
            isinstance(v, str) for v in variables.values()):
        raise RecordingError("cannot verify: the recording's plant.variables is not a table "
                             "of names")
    return parameters, variables
