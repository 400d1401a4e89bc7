"""Run one scenario: build its parts, open its plant, run the master, return arrays and metrics.

:func:`run_scenario` is the single-run entry point every command, study and test uses
(``cosim.study.run_task`` runs it on a Dask worker). It takes the trajectory, the current
and the controller from the scenario's specs (:func:`build_trajectory`,
:func:`build_current`, :func:`build_controller`: each was built once, when the spec was
checked, see :mod:`cosim.scenario`), opens the ``[plant]`` FMU, runs
:class:`cosim.master.Master` and computes the metrics as it runs
(:class:`cosim.analysis.MetricsRecorder`); it keeps the samples in memory (all, every K-th
or none: ``keep``) and optionally records them to MCAP.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers.protocol import Controller
from cosim.analysis import Metrics, MetricsRecorder
from cosim.channels import channels_for
from cosim.current import CurrentModel
from cosim.errors import RecordingError
from cosim.fmu_models import open_fmu_models
from cosim.limits import check_run_size
from cosim.master import Master
from cosim.observer import Event, Recorder, RunData
from cosim.plant_fmu import PlantFMU
from cosim.scenario import ControllerSpec, CurrentSpec, Scenario, TrajectorySpec, scenario_to_toml
from cosim.trajectories import Trajectory

__all__ = [
    "RunResult",
    "build_controller",
    "build_current",
    "build_trajectory",
    "run_metadata",
    "run_scenario",
]


def build_trajectory(spec: TrajectorySpec) -> Trajectory:
    """Return the run's reference trajectory of ``spec`` (the one its check built)."""
    return spec.build()


def build_current(spec: CurrentSpec) -> CurrentModel:
    """Return the run's current model of ``spec`` (the one its check built)."""
    return spec.build()


def build_controller(spec: ControllerSpec) -> Controller:
    """Return a controller of ``spec`` for one run (the first: the one its check built)."""
    return spec.build()


@dataclass
class RunResult:
    """What :func:`run_scenario` returns.

    Attributes
    ----------
    data : RunData or None
        The samples ``keep`` asked for (every one by default, every K-th and the last with
        ``keep=K``); None with ``keep="metrics"``.
    metrics : Metrics
        Table 1 statistics of the position error (see :mod:`cosim.analysis`), from every
        sample whatever ``keep`` is.
    status, message : str
        How the run ended ("completed", "interrupted", "failed") and why.
    path : Path or None
        The MCAP recording, if one was written.
    compiled_samples : int
        Samples the compiled loop produced (see :class:`cosim.master.RunOutcome`).
    events : list of Event
        The run's events (rules added, warnings, the error that ended it).
    loop_s : float
        Wall time of the steps themselves [s] (:class:`cosim.master.RunOutcome`).
    metadata : dict
        The run's metadata as a recording holds it (:func:`run_metadata`).
    """

    data: RunData | None
    metrics: Metrics
    status: str
    message: str
    path: Path | None = None
    compiled_samples: int = 0
    events: list[Event] = field(default_factory=list)
    loop_s: float = 0.0
    metadata: dict = field(default_factory=dict)


def run_metadata(scenario: Scenario, plant: PlantFMU, n_steps: int, toml_text: str) -> dict:
    """Return the metadata records of a run: scenario, run timing, versions, FMU, plant."""
    import json
    import platform

    import fmpy

    import cosim

    spec = scenario.plant
    return {
        "scenario": {"name": scenario.name, "toml": toml_text},
        "run": {
            "t0": repr(0.0),
            "dt": repr(float(scenario.h)),
            "n_steps": str(n_steps),
            "seed": str(scenario.seed),
            "controller": scenario.controller.kind,
            "trajectory": scenario.trajectory.kind,
            "corners": scenario.trajectory.corners,
            # when the plant got tau (replay --verify re-drives it the same way)
            "coupling": scenario.coupling,
        },
        "versions": {
            "auv-cosim": cosim.__version__,
            "fmpy": fmpy.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
        "fmu": {
            "guid": plant.guid,
            "file": plant.path.name,
            "path": str(plant.path),  # what the run loaded (shown, never loaded from a file)
            "sha256": plant.sha256,
            "fmi_version": plant.fmi_version,
        },
        # the plant settings replay --verify re-drives with (the scenario's [plant] table)
        "plant": {
            "fmu": "" if spec.fmu is None else str(spec.fmu),
            "parameters": json.dumps(plant.parameters, sort_keys=True),
            "variables": json.dumps(plant.variables, sort_keys=True),
        },
    }


def run_scenario(
    scenario: Scenario,
    out: str | Path | None = None,
    recorders: Sequence[Recorder] = (),
    *,
    plant: PlantFMU | None = None,
    fmu: str | Path | None = None,
    duration: float | None = None,
    stop: threading.Event | None = None,
    progress: Callable[[int, int], None] | None = None,
    controller: Controller | None = None,
    record_every: int = 1,
    tf_rate_hz: float | None = None,
    compiled: bool = True,
    keep: str | int = "all",
) -> RunResult:
    """Run a :class:`cosim.scenario.Scenario` and return its arrays and metrics.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    out : str or Path, optional
        Write an MCAP recording there (default: ``scenario.output``, or none).
    recorders : sequence of Recorder
        Extra observers (the metrics' recorder and, unless ``keep="metrics"``, an in-memory
        one are always attached).
    plant : PlantFMU, optional
        An open plant to reuse (reset between runs); default: a fresh one of the scenario's
        ``[plant]`` (FMU, parameters, variable names), closed afterwards.
    fmu : str or Path, optional
        The plant FMU file of a fresh plant (FMI 2.0 or 3.0), or ``"2.0"`` / ``"3.0"`` for
        the installed one of that version (:func:`cosim.fmu_path`); default the scenario's
        ``plant.fmu`` (the FMI 2.0 one when absent). The ``[plant]`` parameters and variable
        names apply to it too. Not allowed together with ``plant``.
    duration : float, optional
        Override of the scenario's duration [s] (checked against :mod:`cosim.limits`).
    stop : threading.Event, optional
        Set it (e.g. from a signal handler) to end the run cleanly as "interrupted".
    progress : callable(k, n_steps), optional
        Progress callback (e.g. the CLI's progress bar).
    controller : Controller, optional
        Use this controller instead of the scenario's (tests, benchmarks).
    record_every : int, optional
        Write every ``record_every``-th sample to the MCAP file (default: all).
    tf_rate_hz : float, optional
        Rate of the vehicle's transforms in the MCAP file (``McapRecorder``'s, default 30 Hz;
        a viewer that preloads a fixed number of transform messages covers a long run only
        at a lower rate).
    compiled : bool, optional
        Let the compiled loop run the ordinary steps where it can (default); False runs
        every step in the general loop (the same samples, slower).
    keep : {"all", "metrics"} or int, optional
        What stays in memory: every sample (``"all"``, the default: 664 B per sample for
        the bundled plant, 150 MB for a full-length paper run), none (``"metrics"``: the
        metrics are computed as the run goes and ``data`` is None; what a study's run
        without a figure needs), or every K-th sample and the last (an int K >= 1). The
        metrics are the same bit for bit either way.

    Returns
    -------
    RunResult
    """
    from cosim import FMU_FILES, fmu_path
    from cosim.recording import InMemoryRecorder

    if fmu is not None and plant is not None:
        raise ValueError("run_scenario: give either plant or fmu, not both")
    if keep == "all":
        every = 1
    elif keep == "metrics":
        every = 0
    elif isinstance(keep, int) and not isinstance(keep, bool) and keep >= 1:
        every = keep
    else:
        raise ValueError(f"run_scenario: keep must be 'all', 'metrics' or an integer >= 1, "
                         f"got {keep!r}")
    fmu_file = fmu_path(str(fmu)) if fmu is not None and str(fmu) in FMU_FILES else fmu
    traj = build_trajectory(scenario.trajectory)
    current = build_current(scenario.current)
    ctrl = controller if controller is not None else build_controller(scenario.controller)
    eta0, nu0 = traj.start_state()
    if scenario.start.eta0 is not None:
        eta0 = np.asarray(scenario.start.eta0, float)
    if scenario.start.nu0 is not None:
        nu0 = np.asarray(scenario.start.nu0, float)
    out_path = Path(out) if out is not None else (
        Path(scenario.output) if scenario.output else None
    )
    metrics = MetricsRecorder()
    memory = InMemoryRecorder(every) if every else None
    toml_text = scenario_to_toml(scenario)
    with contextlib.ExitStack() as stack:
        if plant is None:
            spec = scenario.plant
            plant = stack.enter_context(PlantFMU(fmu_file if fmu_file is not None else spec.path,
                                                 parameters=spec.parameters,
                                                 variables=spec.variables))
        n_steps = scenario.n_steps if duration is None else check_run_size(
            "duration", float(duration), float(scenario.h), channels_for(plant.output_names))
        recs: list[Recorder] = [metrics, *recorders] if memory is None else [
            metrics, memory, *recorders]
        if out_path is not None:
            from cosim.recording import McapRecorder

            try:
                out_path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:  # a path through an existing file, no permission
                raise RecordingError(f"cannot write the recording {out_path}: the folder "
                                     f"{out_path.parent}: {exc.strerror or exc}") from None
            recs.append(McapRecorder(out_path, every=record_every) if tf_rate_hz is None
                        else McapRecorder(out_path, every=record_every, tf_rate_hz=tf_rate_hz))
        # [models]: the controller and mission FMUs in place of the Python parts
        run_ctrl, run_traj, run_current = open_fmu_models(
            stack, scenario, plant.fmi_version, ctrl, traj, current,
            own_controller=controller is not None, n_steps=n_steps)
        master = Master(plant, stop, compiled=compiled)
        metadata = run_metadata(scenario, plant, n_steps, toml_text)
        # numpy's floating-point warnings off: the interpreted kernels (AUV_COSIM_JIT=never,
        # short runs) would print "overflow encountered" where the compiled ones say nothing;
        # a value that overflows is caught where it matters (the FMU refuses a NaN input,
        # the run fails with one line), so the warnings only add noise before that line
        stack.enter_context(np.errstate(over="ignore", invalid="ignore", divide="ignore",
                                        under="ignore"))
        outcome = master.run(
            controller=run_ctrl,
            trajectory=run_traj,
            current=run_current,
            coupling=scenario.coupling,
            h=scenario.h,
            n_steps=n_steps,
            eta0=eta0,
            nu0=nu0,
            recorders=recs,
            name=scenario.name,
            metadata=metadata,
            attachments={
                "scenario.toml": toml_text.encode("utf-8"),
                "modelDescription.xml": plant.model_description_xml,
            },
            path_ned=traj.path_points(max(2000, traj.segment_times.size)),  # >= 1 per segment
            progress=progress,
        )
    return RunResult(
        data=None if memory is None else memory.data(),
        metrics=metrics.metrics(),
        status=outcome.status,
        message=outcome.message,
        path=out_path,
        compiled_samples=outcome.compiled_samples,
        events=metrics.events,
        loop_s=outcome.loop_s,
        metadata=metadata,
    )
