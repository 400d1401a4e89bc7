"""Replay verification: re-drive the FMU open loop with a recording's tau and current.

The plant is deterministic, so feeding it the recorded inputs from the recorded initial
state must reproduce the recorded motion (every ``/auv/state`` field) to rounding:
:data:`TOLERANCE` is 1e-9 (absolute, SI units), and exact equality is expected.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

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
from cosim.errors import RecordingError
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
        The FMU; default: the one the run was recorded with (the ``plant`` metadata) if that
        file exists, else the installed one of the FMI version the run was recorded with
        (:func:`cosim.fmu_path`, the ``fmu.fmi_version`` metadata; 2.0 if absent). The
        recorded plant parameters and variable names are applied either way.

    Returns
    -------
    Verification

    Raises
    ------
    RecordingError
        If the recording lacks the channels or the step size needed.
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
    worst = (0.0, fields[0], float(t[0]) if n else 0.0)
    steps = 0
    parameters, variables, recorded_fmu = _plant_settings(data)
    if fmu is None and recorded_fmu and Path(recorded_fmu).is_file():
        fmu = recorded_fmu
    if fmu is None:
        from cosim import FMU_FILES, fmu_path

        version = data.metadata.get("fmu", {}).get("fmi_version", "2.0")
        fmu = fmu_path(version if version in FMU_FILES else "2.0")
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


def _plant_settings(data: RunData) -> tuple[dict, dict, str]:
    """Return the recorded (parameters, variables, FMU path) of the run's plant."""
    import json

    rec = data.metadata.get("plant", {})
    try:
        parameters = json.loads(rec.get("parameters", "{}"))
        variables = json.loads(rec.get("variables", "{}"))
    except ValueError:
        raise RecordingError("cannot verify: the recording's plant metadata is not JSON") from None
    return dict(parameters), dict(variables), str(rec.get("fmu", ""))
