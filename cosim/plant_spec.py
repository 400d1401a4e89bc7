"""The ``[plant]`` table of a scenario, checked against the FMU; the vehicle's bound on h.

:class:`PlantSpec` names the plant FMU, sets its parameters by FMI name and maps this
toolchain's signals to a foreign FMU's names; every name is checked against the FMU's
modelDescription.xml (existence, causality, variability, type, min/max; a signal the FMU
lacks must be mapped). :func:`stability_limit` is the discrete-time bound
h·λ_max(M⁻¹(K_d + (ρ/δ)I)) < 2 with this vehicle's mass matrix
(``docs/design/controller.md`` §5).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.channels import (
    INPUT_NAMES,
    MEASURED_OUTPUTS,
    START_NAMES,
    bundled_outputs,
    output_signals,
)
from cosim.checks import error, integer, real, string
from cosim.errors import FMUError, ScenarioError
from cosim.model_description import INTEGER_TYPES, REAL_TYPES, fmu_variables

__all__ = ["MASS_PARAMETERS", "PlantSpec", "check_with_fmu", "did_you_mean",
           "mass_parameters_lacking", "stability_limit", "vehicle_mass_matrix"]


def did_you_mean(name: str, names: Any) -> str:
    """Return `` (did you mean 'x'?)`` for the closest of ``names``, or ""."""
    import difflib

    close = difflib.get_close_matches(name, list(names), n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _check_parameter(key: str, name: str, value: Any, var: Any, file: str) -> Any:
    if var.causality != "parameter" or var.variability not in ("fixed", "tunable"):
        raise error(key, f"{name!r} in {file} is a {var.variability} {var.causality}, "
                        "not a fixed or tunable parameter")
    if var.type == "Boolean":
        if not isinstance(value, bool):
            raise error(key, f"expected true or false (a Boolean parameter), got {value!r}")
        return value
    if var.type in INTEGER_TYPES:
        v: float = integer(key, value, lo=-(2**31))
    elif var.type in REAL_TYPES:
        v = real(key, value)
    else:
        raise error(key, f"{name!r} in {file} is a {var.type} parameter; only Real, Integer "
                        "and Boolean parameters can be set")
    lo = float(var.min) if getattr(var, "min", None) is not None else None
    hi = float(var.max) if getattr(var, "max", None) is not None else None
    if lo is not None and v < lo:
        raise error(key, f"must be >= {lo:g} (min of {name!r} in {file}), got {v:g}")
    if hi is not None and v > hi:
        raise error(key, f"must be <= {hi:g} (max of {name!r} in {file}), got {v:g}")
    return value


#: The parameters of the vehicle's mass matrix M = M_RB + M_A, which the stability bound on
#: h reads (by these names, or the FMU's names that ``[plant.variables]`` maps them to).
MASS_PARAMETERS = (
    ("m", "r_g.x", "r_g.y", "r_g.z")
    + tuple(f"I_o[{i},{j}]" for i in range(1, 4) for j in range(1, 4))
    + tuple(f"M_A[{i},{j}]" for i in range(1, 7) for j in range(1, 7))
)


def _signal_causality(signal: str, outputs: tuple[str, ...]) -> str | None:
    """Return the causality ``signal`` needs (``outputs``: :func:`bundled_outputs`, read once)."""
    if signal in INPUT_NAMES:
        return "input"
    if signal in outputs:
        return "output"
    return "parameter" if signal in START_NAMES or signal in MASS_PARAMETERS else None


@dataclass(frozen=True)
class PlantSpec:
    """The plant FMU and its settings (the ``[plant]`` table).

    Attributes
    ----------
    fmu : str or None
        Path of the ``.fmu`` (absolute once loaded from a file); None: :func:`cosim.fmu_path`.
    parameters : dict
        FMI parameter name -> value, set before every initialization.
    variables : dict
        This toolchain's signal (``tau.X``, ``eta.x``, ``eta0.x``, ...) -> the FMU's variable
        name, for a plant FMU whose names differ; unmapped signals keep their names.
    """

    fmu: str | None = None
    parameters: dict[str, Any] = field(default_factory=dict)
    variables: dict[str, str] = field(default_factory=dict)

    @property
    def path(self) -> Path:
        """The FMU file."""
        from cosim import fmu_path

        return Path(self.fmu) if self.fmu is not None else fmu_path()

    @property
    def outputs(self) -> tuple[str, ...]:
        """The outputs a run of this plant reads and records (``channels.output_signals``)."""
        return output_signals(fmu_variables(self.path).values(), self.variables)

    @property
    def is_default(self) -> bool:
        """Whether this is the bundled FMU with its start values and names."""
        return self.fmu is None and not self.parameters and not self.variables

    def __post_init__(self) -> None:
        if self.fmu is not None:
            string("plant.fmu", self.fmu)
            if not Path(self.fmu).is_file():
                raise error("plant.fmu", f"file {self.fmu!r} not found")
        for key in ("parameters", "variables"):
            if not isinstance(getattr(self, key), Mapping):
                raise error(f"plant.{key}", "expected a table")
        try:
            path = self.path
        except FMUError as exc:
            raise error("plant.fmu", str(exc)) from None
        variables = fmu_variables(path)
        file = path.name
        for name, value in self.parameters.items():
            key = f"plant.parameters.{name}"
            var = variables.get(name)
            if var is None:
                params = [n for n, v in variables.items() if v.causality == "parameter"]
                raise error(key, f"no parameter {name!r} in {file}{did_you_mean(name, params)}")
            _check_parameter(key, name, value, var, file)
        # the signals a plant must have (its other outputs are recorded as they are named)
        signals = MEASURED_OUTPUTS + INPUT_NAMES + START_NAMES
        outputs = bundled_outputs()
        known = outputs + INPUT_NAMES + START_NAMES
        for signal, target in self.variables.items():
            key = f"plant.variables.{signal}"
            if _signal_causality(signal, outputs) is None:
                raise error(key, f"not a signal of this toolchain{did_you_mean(signal, known)}"
                                " (fmu_src/VARIABLES.md lists them)")
            string(key, target)
        for signal in signals + tuple(n for n in self.variables if n not in signals):
            name = self.variables.get(signal, signal)
            key = f"plant.variables.{signal}"
            var = variables.get(name)
            want = _signal_causality(signal, outputs)
            if var is None:
                if signal in self.variables:
                    raise error(key, f"no variable {name!r} in {file}"
                                    f"{did_you_mean(name, variables)}")
                raise error(key, f"{file} has no variable {signal!r}: map it to the FMU's name "
                                "in [plant.variables]")
            if var.causality != want or var.type not in REAL_TYPES:
                raise error(key, f"{name!r} in {file} is a {var.type} {var.causality}; "
                                f"{signal} needs a Real {want}")


# -- the discrete-time stability bound (controller.md §5) --------------------------------


def mass_parameters_lacking(fmu: str | Path | None = None,
                            names: Mapping[str, str] | None = None) -> list[str]:
    """Return the :data:`MASS_PARAMETERS` the FMU has no Real parameter for.

    A name is looked up as ``names`` (a ``[plant.variables]`` table) maps it; [] means the
    bound on h can be checked.
    """
    from cosim import fmu_path

    variables = fmu_variables(fmu if fmu is not None else fmu_path())
    names = names or {}
    return [n for n in MASS_PARAMETERS
            if (v := variables.get(names.get(n, n))) is None or v.type not in REAL_TYPES
            or v.start is None]


def vehicle_mass_matrix(fmu: str | Path | None = None,
                        parameters: Mapping[str, Any] | None = None,
                        names: Mapping[str, str] | None = None) -> np.ndarray | None:
    """Return M = M_RB + M_A (6, 6) [kg, kg·m, kg·m²] of a vehicle, None if it has none.

    The FMU's modelDescription.xml start values are the vehicle's coefficients, overridden
    by ``parameters`` (a scenario's ``[plant.parameters]``, by FMI name): m, r_g, I_o and
    M_A, looked up under the FMU's names that ``names`` (``[plant.variables]``) gives them.
    None if the FMU lacks one of them (:func:`mass_parameters_lacking`).
    """
    from cosim import fmu_path

    fmu = fmu if fmu is not None else fmu_path()
    if mass_parameters_lacking(fmu, names):
        return None
    variables = fmu_variables(fmu)
    names = names or {}
    given = parameters or {}
    p = {}
    for n in MASS_PARAMETERS:
        fmi = names.get(n, n)
        p[n] = float(given[fmi]) if fmi in given else float(variables[fmi].start)
    m = p["m"]
    r_g = np.array([p["r_g.x"], p["r_g.y"], p["r_g.z"]])
    I_o = np.array([[p[f"I_o[{i},{j}]"] for j in range(1, 4)] for i in range(1, 4)])
    M_A = np.array([[p[f"M_A[{i},{j}]"] for j in range(1, 7)] for i in range(1, 7)])
    S = np.array([[0.0, -r_g[2], r_g[1]], [r_g[2], 0.0, -r_g[0]], [-r_g[1], r_g[0], 0.0]])
    with np.errstate(over="ignore", invalid="ignore"):
        M_RB = np.block([[m * np.eye(3), -m * S], [m * S, I_o]])
        M = M_RB + M_A
    if not np.isfinite(M).all():  # e.g. r_g.x = 1e308: m · r_g overflows
        raise ScenarioError("plant.parameters: the vehicle's mass matrix M = M_RB + M_A is not "
                            "finite with these m, r_g, I_o and M_A (a product overflows)")
    return M


def stability_limit(spec: Any, plant: PlantSpec | None = None) -> tuple[float, float]:
    """Return (h_max [s], λ_max [1/s]) of the bound h·λ_max(M⁻¹(K_d + (ρ/δ)I)) < 2.

    The controller holds tau over a step; on the default vehicle λ_max ≈ 79 1/s (roll,
    (3e5 + ρ/δ) / M_44) so h < 25 ms for the adaptive controller (controller.md §5). The PD
    controller has no boundary-layer gain ρ/δ. M comes from the FMU
    (:func:`vehicle_mass_matrix`, with ``plant``'s parameters), the bound from the
    controller of ``spec`` (a :class:`cosim.scenario.ControllerSpec`: its ``max_step``).
    (inf, 0) for an FMU without the mass-matrix parameters (:func:`mass_parameters_lacking`;
    ``auv-cosim run`` warns that the bound was not checked).
    """
    plant = plant if plant is not None else PlantSpec()
    M = vehicle_mass_matrix(plant.path, plant.parameters, plant.variables)
    if M is None:  # a foreign plant without these parameters: the bound is not checked
        return math.inf, 0.0
    try:
        h_max = float(spec.max_step(M))
    except np.linalg.LinAlgError:
        raise ScenarioError("plant.parameters: the vehicle's mass matrix M = M_RB + M_A is "
                            "singular with these m, r_g, I_o and M_A") from None
    return h_max, (2.0 / h_max if h_max > 0.0 else math.inf)


# -- the FMU's own rules -------------------------------------------------------------------


def check_with_fmu(plant: PlantSpec, fmu: str | Path | None = None) -> None:
    """Ask the FMU whether it takes the plant's parameters, before any run starts.

    The FMU knows its own rules (m > 0, a symmetric inertia tensor, h_max in its range, ...):
    an instance is created with the parameters, enters and leaves Initialization Mode at
    rest and is freed (a few milliseconds; the answer is cached per FMU file version and
    parameter set, so a study asks once per distinct set).

    Parameters
    ----------
    plant : PlantSpec
        The scenario's ``[plant]`` table.
    fmu : str or Path, optional
        The FMU the run will use instead of ``plant.fmu`` (``run --fmu``; "2.0"/"3.0" for
        the installed ones).

    Raises
    ------
    ScenarioError
        ``plant.parameters: the FMU refuses them: <the FMU's message>``.
    """
    from cosim import FMU_FILES, fmu_path

    if not plant.parameters:
        return  # the FMU's own start values
    path = Path(fmu_path(str(fmu)) if fmu is not None and str(fmu) in FMU_FILES
                else fmu if fmu is not None else plant.path)
    st = path.stat()
    message = _fmu_verdict(str(path), st.st_mtime_ns, st.st_size,
                           tuple(sorted(plant.parameters.items())),
                           tuple(sorted(plant.variables.items())))
    if message:
        raise ScenarioError(f"plant.parameters: {path.name} refuses them: {message}")


@functools.lru_cache(maxsize=256)
def _fmu_verdict(path: str, mtime_ns: int, size: int, parameters: tuple[tuple[str, Any], ...],
                 variables: tuple[tuple[str, str], ...]) -> str:
    """Return '' if the FMU initializes with the parameters, else its message (one line)."""
    from cosim.errors import BadFMUError, FMUUnpackError
    from cosim.plant_fmu import PlantFMU

    zeros = np.zeros(6)
    try:
        with PlantFMU(path, instance_name="parameter_check", parameters=dict(parameters),
                      variables=dict(variables)) as fmu:
            fmu.initialize(0.0, zeros, zeros)
    except (BadFMUError, FMUUnpackError):  # not the FMU's verdict on the parameters
        raise
    except FMUError as exc:
        text = " ".join(str(exc).split())
        # the FMU's own words are the useful part: "invalid parameter: m = -7000 kg ..."
        at = text.rfind("invalid parameter")
        return text[at:] if at >= 0 else text
    return ""
