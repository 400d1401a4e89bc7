"""The signal schema of a run: the plant's signals, the topics and fields, and the row layout.

One place for the names and positions every part uses:

- the plant's signals by FMI name: the inputs the master writes (:data:`INPUT_NAMES`), the
  outputs the controllers need (:data:`MEASURED_OUTPUTS`, first in every state row), the
  initial-state parameters (:data:`START_NAMES`); every other output of the plant's
  ``modelDescription.xml`` is recorded too (:func:`state_field`);
- the channels (topics and fields) of a run, :func:`channels_for` the plant's outputs; the
  control and learning rows are the controllers' own (:mod:`controllers.protocol`);
- :class:`RowLayout`: where each field sits in the row of all channels side by side (the
  block the compiled loop writes and ``sample_block`` takes), by field name;
- :class:`StepRows`: the per-channel rows of one sample and how the general loop fills them.

The recorders (in memory, MCAP file, live view), the reader, the metrics, plots and replay
verification look fields up by these names. The 3-D display topics are named here too.

Field units: pose x, y, z [m], phi, theta, psi [rad] (NED, ZYX Euler); body velocity
u, v, w [m/s], p, q, r [rad/s]; forces X, Y, Z [N], moments K, M, N [N·m]; current
speed [m/s], direction [rad] (the way the water flows, from north towards east).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from controllers import protocol as R
from controllers.protocol import CONTROL_FIELDS, DOF_NAMES, FNN_FIELDS
from cosim.model_description import fmu_variables
from cosim.observer import STATE_FIELDS_PREFIX, STATE_TOPIC, Channel

__all__ = [  # and CHANNELS, read when first asked for (module __getattr__)
    "CONTROL_TOPIC",
    "CURRENT_TOPIC",
    "DISPLAY_TOPICS",
    "DOF_NAMES",
    "ERROR_TOPIC",
    "ETA_NAMES",
    "FNN_TOPIC",
    "HULL_TOPIC",
    "INPUT_NAMES",
    "LOG_TOPIC",
    "MEASURED_OUTPUTS",
    "NU_NAMES",
    "PATH_TOPIC",
    "REFERENCE_TOPIC",
    "START_NAMES",
    "STATE_FIELDS_PREFIX",
    "STATE_TOPIC",
    "TF_TOPIC",
    "RowLayout",
    "StepRows",
    "bundled_channels",
    "bundled_outputs",
    "channels_for",
    "output_signals",
    "state_field",
]

#: Pose components (eta) and body velocities (nu), Fossen's notation.
ETA_NAMES = ("x", "y", "z", "phi", "theta", "psi")
NU_NAMES = ("u", "v", "w", "p", "q", "r")

# -- the plant's signals (FMI variable names; plant.md §3) -----------------------------------

#: The outputs every plant must have, first in its output buffer and state row, in this
#: order: the pose eta (6) and the body velocity nu (6), what a controller measures.
MEASURED_OUTPUTS = tuple(f"eta.{n}" for n in ETA_NAMES) + tuple(f"nu.{n}" for n in NU_NAMES)
#: Where eta and nu start in the plant's output buffer.
OUT_ETA, OUT_NU = MEASURED_OUTPUTS.index("eta.x"), MEASURED_OUTPUTS.index("nu.u")
#: The inputs the master writes before every step, in this order: tau (6), current.
INPUT_NAMES = tuple(f"tau.{n}" for n in DOF_NAMES) + ("current.speed", "current.direction")
#: Where tau, the current speed and its direction sit in the plant's input buffer.
IN_TAU, IN_CURRENT_SPEED, IN_CURRENT_DIRECTION = (
    INPUT_NAMES.index(n) for n in ("tau.X", "current.speed", "current.direction"))
#: The initial-state parameters, in the order (eta0, nu0).
START_NAMES = tuple(f"eta0.{n}" for n in ETA_NAMES) + tuple(f"nu0.{n}" for n in NU_NAMES)


def output_signals(variables: Iterable[Any], names: Mapping[str, str] | None = None
                   ) -> tuple[str, ...]:
    """Return the outputs a plant's model description declares, in the order they are read.

    :data:`MEASURED_OUTPUTS` first, then every other variable of causality ``output`` in the
    order of the model description. A variable the ``names`` mapping (this toolchain's
    signal -> the FMU's name, a scenario's ``[plant.variables]``) names is given by its
    signal; the others by their own names.

    Parameters
    ----------
    variables : iterable of fmpy ModelVariable
        The model description's variables (``name`` and ``causality`` are read).
    names : mapping, optional
        Signal -> FMU variable name.

    Raises
    ------
    ValueError
        If a measured output is missing (the message names it).
    """
    signal_of = {fmu: signal for signal, fmu in (names or {}).items()}
    outputs = [signal_of.get(v.name, v.name) for v in variables if v.causality == "output"]
    missing = [n for n in MEASURED_OUTPUTS if n not in outputs]
    if missing:
        raise ValueError(f"no output {', '.join(missing)}")
    return MEASURED_OUTPUTS + tuple(n for n in outputs if n not in MEASURED_OUTPUTS)


def state_field(signal: str) -> str:
    """Return the ``/auv/state`` field that records the plant output ``signal``.

    The components of eta and nu keep their short names (``eta.x`` -> ``x``, ``nu.u`` ->
    ``u``: Fossen's notation, the 12 fields every recording starts with), those of their
    time derivatives get ``_dot`` (``nu_dot.u`` -> ``u_dot``); any other output is
    recorded under its FMI name (the recorders make a protobuf name of it and keep this one
    in the channel's metadata).
    """
    vector, dot, component = signal.partition(".")
    if dot and component:
        if vector in ("eta", "nu"):
            return component
        if vector in ("eta_dot", "nu_dot"):
            return f"{component}_dot"
    return signal


# -- the channels ---------------------------------------------------------------------------

REFERENCE_TOPIC = "/auv/reference"
CONTROL_TOPIC = "/auv/control"
ERROR_TOPIC = "/auv/error"
FNN_TOPIC = "/controller/fnn"
CURRENT_TOPIC = "/environment/current"

#: The signal groups after the state, one row per sample each.
_REFERENCE = Channel(
    REFERENCE_TOPIC,
    tuple(f"{n}_d" for n in ETA_NAMES)
    + tuple(f"{n}_d_dot" for n in ETA_NAMES)
    + tuple(f"{n}_d_ddot" for n in ETA_NAMES),
)
_CONTROL = Channel(CONTROL_TOPIC, CONTROL_FIELDS)
_ERROR = Channel(ERROR_TOPIC, tuple(f"e_{n}" for n in ETA_NAMES) + ("position_error", "s_norm"))
_FNN = Channel(FNN_TOPIC, FNN_FIELDS)
_CURRENT = Channel(CURRENT_TOPIC, ("speed", "direction", "v_north", "v_east"))

#: Where eta_d, eta_d_dot and eta_d_ddot start in the reference row (six each; the layout
#: of a trajectory's ``evaluate(t, out)`` (3, 6) and ``evaluate_block`` (m, 18) rows too).
R_ETA_D, R_ETA_D_DOT, R_ETA_D_DDOT = (_REFERENCE.fields.index(n)
                                      for n in ("x_d", "x_d_dot", "x_d_ddot"))
N_REFERENCE = len(_REFERENCE.fields)
assert (R_ETA_D, R_ETA_D_DOT, R_ETA_D_DDOT, N_REFERENCE) == (0, 6, 12, 18)  # (3, 6) flattened
#: Where the fields of the error row sit in it (``E_ETA``: the first of six).
E_ETA, E_POSITION, E_S_NORM = (_ERROR.fields.index(n)
                               for n in ("e_x", "position_error", "s_norm"))


def channels_for(outputs: Sequence[str]) -> tuple[Channel, ...]:
    """Return the channels of a run of a plant with these outputs (:func:`output_signals`).

    The state channel records every output (:func:`state_field` names its field); the
    reference, control, error, learning and current channels are the same for every plant.

    Raises
    ------
    ValueError
        If the outputs do not start with :data:`MEASURED_OUTPUTS` or two give one field.
    """
    if tuple(outputs[: len(MEASURED_OUTPUTS)]) != MEASURED_OUTPUTS:
        raise ValueError(f"the outputs must start with {', '.join(MEASURED_OUTPUTS)}")
    fields = tuple(state_field(n) for n in outputs)
    if len(set(fields)) != len(fields):
        twice = sorted({f for f in fields if fields.count(f) > 1})
        raise ValueError(f"outputs recorded under one field name: {', '.join(twice)}")
    assert fields[: len(STATE_FIELDS_PREFIX)] == STATE_FIELDS_PREFIX
    return (Channel(STATE_TOPIC, fields), _REFERENCE, _CONTROL, _ERROR, _FNN, _CURRENT)


def bundled_outputs() -> tuple[str, ...]:
    """Return the outputs of the installed ``AUV6DOF.fmu``, read from its model description.

    They are this toolchain's output signals: what a scenario's ``[plant.variables]`` may
    map a foreign FMU's outputs to (fmu_src/VARIABLES.md lists them).
    """
    from cosim import fmu_path

    return output_signals(fmu_variables(fmu_path()).values())


def bundled_channels() -> tuple[Channel, ...]:
    """Return the channels of a run of the installed ``AUV6DOF.fmu``."""
    return channels_for(bundled_outputs())


def __getattr__(name: str) -> tuple[Channel, ...]:
    # CHANNELS is read from the installed FMU when first asked for (a module attribute, so
    # ``from cosim.channels import CHANNELS`` works without reading it at import)
    if name == "CHANNELS":
        return bundled_channels()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Foxglove display topics written beside the signal channels.
TF_TOPIC = "/tf"
HULL_TOPIC = "/auv/hull"
PATH_TOPIC = "/auv/planned_path"
LOG_TOPIC = "/log"
DISPLAY_TOPICS = (TF_TOPIC, HULL_TOPIC, PATH_TOPIC, LOG_TOPIC)


# -- the row of all channels side by side ---------------------------------------------------

#: The columns :meth:`RowLayout.kernel_columns` gives the compiled loop, by these names: the
#: first field of the state, reference, control, error, learning and current rows, the
#: field after the state, control and learning rows, and the current's fields.
KERNEL_COLUMNS = ("state", "state_end", "reference", "control", "control_end", "error",
                  "fnn", "fnn_end", "speed", "direction", "v_north", "v_east")
(COL_STATE, COL_STATE_END, COL_REFERENCE, COL_CONTROL, COL_CONTROL_END, COL_ERROR, COL_FNN,
 COL_FNN_END, COL_SPEED, COL_DIRECTION, COL_V_NORTH, COL_V_EAST) = range(len(KERNEL_COLUMNS))


class RowLayout:
    """Where each field of a sample sits in one row holding all channels side by side.

    The row is the channels' fields one after the other, in channel order (the layout
    ``sample_block`` takes, :class:`cosim.observer.Recorder`). Every offset is looked up
    by topic and field name.

    Parameters
    ----------
    channels : sequence of Channel
        The run's channels (:func:`channels_for`).
    """

    def __init__(self, channels: Sequence[Channel]) -> None:
        self.channels = tuple(channels)
        starts = np.cumsum([0] + [len(ch.fields) for ch in self.channels]).tolist()
        self._start = {ch.topic: int(s) for ch, s in zip(self.channels, starts, strict=False)}
        self._fields = {ch.topic: ch.fields for ch in self.channels}
        #: every field of a sample
        self.n_fields = int(starts[-1])
        self._cuts = starts

    def start(self, topic: str) -> int:
        """Return the column of the first field of ``topic``."""
        return self._start[topic]

    def stop(self, topic: str) -> int:
        """Return the column after the last field of ``topic``."""
        return self._start[topic] + len(self._fields[topic])

    def column(self, topic: str, field: str) -> int:
        """Return the column of one field (``column("/auv/error", "s_norm")``)."""
        try:
            return self._start[topic] + self._fields[topic].index(field)
        except (KeyError, ValueError):
            raise KeyError(f"no field {field!r} on topic {topic!r}") from None

    def split(self, row: np.ndarray) -> list[np.ndarray]:
        """Return the per-channel views of one row (what ``Recorder.sample`` takes)."""
        c = self._cuts
        return [row[c[j] : c[j + 1]] for j in range(len(self.channels))]

    def kernel_columns(self) -> np.ndarray:
        """Return the columns the compiled loop writes, in :data:`KERNEL_COLUMNS` order."""
        col = self.column
        cols = {
            "state": self.start(STATE_TOPIC), "state_end": self.stop(STATE_TOPIC),
            "reference": col(REFERENCE_TOPIC, "x_d"),
            "control": self.start(CONTROL_TOPIC), "control_end": self.stop(CONTROL_TOPIC),
            "error": col(ERROR_TOPIC, "e_x"),
            "fnn": self.start(FNN_TOPIC), "fnn_end": self.stop(FNN_TOPIC),
            "speed": col(CURRENT_TOPIC, "speed"), "direction": col(CURRENT_TOPIC, "direction"),
            "v_north": col(CURRENT_TOPIC, "v_north"), "v_east": col(CURRENT_TOPIC, "v_east"),
        }
        return np.array([cols[n] for n in KERNEL_COLUMNS], dtype=np.int64)


# -- the rows of one sample in the general loop ---------------------------------------------


class StepRows:
    """The rows of one sample, one per channel of a run, and how a step fills them.

    The master owns one instance per run; every recorder gets ``rows`` at each sample.
    ``rows[0]`` (the state) is the FMU's output buffer itself and ``rows[1]`` (the
    reference) is filled in place by the trajectory through :attr:`ref3`;
    :attr:`pack` fills the others from the controller's step.

    Parameters
    ----------
    state : (n_outputs,) ndarray
        The plant's output buffer: eta [m, rad], nu [m/s, rad/s], then its other outputs.
    channels : sequence of Channel
        The run's channels (:func:`channels_for` the plant's outputs).

    Attributes
    ----------
    rows : list of ndarray
        One row per channel, in the order of ``channels``.
    state : ndarray
        The state row (``rows[0]``, the plant's output buffer).
    ref3 : (3, 6) ndarray
        View of the reference row as [eta_d, eta_d_dot, eta_d_ddot].
    tau : (6,) ndarray
        View of tau [N, N, N, N·m, N·m, N·m] in the control row.
    pack : callable(tau, diag, speed, direction) -> rules_added
        Fill the control (tau and the controller's parts ``tau_pd``, ``f_hat``,
        ``alpha``; a part the controller lacks stays 0), error (eta_d − eta, the
        position error norm, |s|), FNN (``n_rules``, ``b_norm``, ``w_norms``,
        ``rules_added``, ``projection_active``) and current (speed [m/s], direction
        [rad], north and east components [m/s]) rows; return ``rules_added``.
    pack_parts : callable(tau, write_parts, speed, direction) -> rules_added
        The same rows for a controller that writes its parts itself:
        ``write_parts(ctrl_row, fnn_row)`` fills the control row (tau, tau_pd, f_hat,
        alpha) and the FNN row and returns (|s|, rules_added) (the built-in
        controllers' ``write_parts``). The rows equal :attr:`pack`'s with the
        controller's ``diagnostics()`` bit for bit (tests/integration/test_master.py).
    """

    def __init__(self, state: np.ndarray, channels: Sequence[Channel]) -> None:
        topics = [ch.topic for ch in channels]
        if topics != [STATE_TOPIC, REFERENCE_TOPIC, CONTROL_TOPIC, ERROR_TOPIC, FNN_TOPIC,
                      CURRENT_TOPIC] or len(state) != len(channels[0].fields):
            raise ValueError("StepRows needs the channels of channels_for the plant's outputs")
        self.rows = [state] + [np.zeros(len(ch.fields)) for ch in channels[1:]]
        _, ref, ctrl, err, fnn, cur = self.rows
        #: the state row: the plant's output buffer
        self.state = state
        self._fnn = fnn
        self.ref3 = ref.reshape(3, 6)
        eta = state[OUT_ETA : OUT_ETA + 6]
        eta_d = self.ref3[0]
        # views created once: the per-step path only fills them
        ctrl_tau, ctrl_pd, ctrl_f, ctrl_alpha = (ctrl[i : i + 6]
                                                 for i in (R.TAU, R.TAU_PD, R.F_HAT, R.ALPHA))
        self.tau = ctrl_tau
        err6 = err[E_ETA : E_ETA + 6]
        w_norms = fnn[R.W_NORMS : R.W_NORMS + 6]
        hypot, cos, sin, nan = math.hypot, math.cos, math.sin, math.nan
        subtract = np.subtract
        n_rules, b_norm, added_at, proj_at = R.N_RULES, R.B_NORM, R.RULES_ADDED, R.PROJECTION_ACTIVE
        pos_at, s_at = E_POSITION, E_S_NORM

        def pack(tau: Any, diag: Mapping[str, Any], speed: float, direction: float) -> Any:
            # /auv/control: tau and its parts
            ctrl_tau[:] = tau
            part = diag.get("tau_pd")
            if part is not None:
                ctrl_pd[:] = part
            part = diag.get("f_hat")
            if part is not None:
                ctrl_f[:] = part
            part = diag.get("alpha")
            if part is not None:
                ctrl_alpha[:] = part
            # /auv/error: eta_d - eta, position error norm, |s|
            subtract(eta_d, eta, out=err6)
            e = err6.tolist()
            err[pos_at] = hypot(e[0], e[1], e[2])
            part = diag.get("s")
            err[s_at] = nan if part is None else hypot(*part.tolist())
            # /controller/fnn
            added = diag.get("rules_added", 0)
            part = diag.get("w_norms")
            if part is not None:
                w_norms[:] = part
            fnn[n_rules] = diag.get("n_rules", 0)
            fnn[b_norm] = diag.get("b_norm", nan)
            fnn[added_at] = added
            fnn[proj_at] = diag.get("projection_active", 0)
            # /environment/current (the fields of _CURRENT, in order)
            cur[:] = (speed, direction, speed * cos(direction), speed * sin(direction))
            return added

        def pack_parts(
            tau: Any, write_parts: Callable[[np.ndarray, np.ndarray], tuple[float, int]],
            speed: float, direction: float,
        ) -> Any:
            # the same rows as pack, the controller's parts written in place (no dict)
            s_norm, added = write_parts(ctrl, fnn)
            ctrl_tau[:] = tau
            subtract(eta_d, eta, out=err6)
            e = err6.tolist()
            err[pos_at] = hypot(e[0], e[1], e[2])
            err[s_at] = s_norm
            cur[:] = (speed, direction, speed * cos(direction), speed * sin(direction))
            return added

        self.pack = pack
        self.pack_parts = pack_parts

    @property
    def n_rules(self) -> int:
        """The rule count of the last packed sample (the learning row's ``n_rules``)."""
        return int(self._fnn[R.N_RULES])
