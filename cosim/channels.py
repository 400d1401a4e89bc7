"""The signal schema of a run: topics, their fields, and the display topics.

One place for the names every part uses: the master packs one row per channel of
:data:`CHANNELS` at each sample (:class:`StepRows`); the recorders (in memory, MCAP
file, live view), the reader, the metrics, plots and replay verification look the
fields up by these names. The 3-D display topics (Foxglove schemas) are named here too.

Field units: pose x, y, z [m], phi, theta, psi [rad] (NED, ZYX Euler); body velocity
u, v, w [m/s], p, q, r [rad/s]; forces X, Y, Z [N], moments K, M, N [N·m]; current
speed [m/s], direction [rad] (the way the water flows, from north towards east).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from cosim.observer import STATE_FIELDS_PREFIX, STATE_TOPIC, Channel

__all__ = [
    "CHANNELS",
    "CONTROL_TOPIC",
    "CURRENT_TOPIC",
    "DISPLAY_TOPICS",
    "DOF_NAMES",
    "ERROR_TOPIC",
    "ETA_NAMES",
    "FNN_TOPIC",
    "HULL_TOPIC",
    "LOG_TOPIC",
    "NU_NAMES",
    "PATH_TOPIC",
    "REFERENCE_TOPIC",
    "STATE_FIELDS_PREFIX",
    "STATE_TOPIC",
    "TF_TOPIC",
    "StepRows",
]

#: Pose components (eta) and body velocities (nu), Fossen's notation.
ETA_NAMES = ("x", "y", "z", "phi", "theta", "psi")
NU_NAMES = ("u", "v", "w", "p", "q", "r")
#: The six generalized force components (tau).
DOF_NAMES = ("X", "Y", "Z", "K", "M", "N")

REFERENCE_TOPIC = "/auv/reference"
CONTROL_TOPIC = "/auv/control"
ERROR_TOPIC = "/auv/error"
FNN_TOPIC = "/controller/fnn"
CURRENT_TOPIC = "/environment/current"

#: The signal groups the master records, one row per sample each.
CHANNELS: tuple[Channel, ...] = (
    Channel(STATE_TOPIC, ETA_NAMES + NU_NAMES + tuple(f"{n}_dot" for n in NU_NAMES)),
    Channel(
        REFERENCE_TOPIC,
        tuple(f"{n}_d" for n in ETA_NAMES)
        + tuple(f"{n}_d_dot" for n in ETA_NAMES)
        + tuple(f"{n}_d_ddot" for n in ETA_NAMES),
    ),
    Channel(
        CONTROL_TOPIC,
        tuple(f"tau_{n}" for n in DOF_NAMES)
        + tuple(f"tau_pd_{n}" for n in DOF_NAMES)
        + tuple(f"f_hat_{n}" for n in DOF_NAMES)
        + tuple(f"alpha_{n}" for n in DOF_NAMES),
    ),
    Channel(ERROR_TOPIC, tuple(f"e_{n}" for n in ETA_NAMES) + ("position_error", "s_norm")),
    Channel(
        FNN_TOPIC,
        ("n_rules", "b_norm")
        + tuple(f"w_norm_{n}" for n in DOF_NAMES)
        + ("rules_added", "projection_active"),
    ),
    Channel(CURRENT_TOPIC, ("speed", "direction", "v_north", "v_east")),
)
assert CHANNELS[0].fields[:12] == STATE_FIELDS_PREFIX

#: Foxglove display topics written beside the signal channels.
TF_TOPIC = "/tf"
HULL_TOPIC = "/auv/hull"
PATH_TOPIC = "/auv/planned_path"
LOG_TOPIC = "/log"
DISPLAY_TOPICS = (TF_TOPIC, HULL_TOPIC, PATH_TOPIC, LOG_TOPIC)


class StepRows:
    """The rows of one sample, one per channel of :data:`CHANNELS`, and how a step fills them.

    The master owns one instance per run; every recorder gets ``rows`` at each sample.
    ``rows[0]`` (the state) is the FMU's output buffer itself and ``rows[1]`` (the
    reference) is filled in place by the trajectory through :attr:`ref3`;
    :attr:`pack` fills the others from the controller's step.

    Parameters
    ----------
    state : (24,) ndarray
        eta [m, rad], nu [m/s, rad/s], nu_dot: the plant's output buffer.

    Attributes
    ----------
    rows : list of ndarray
        One row per channel, in the order of :data:`CHANNELS`.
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
        controller's ``diagnostics()`` bit for bit (tests/unit).
    """

    def __init__(self, state: np.ndarray) -> None:
        self.rows = [state] + [np.zeros(len(ch.fields)) for ch in CHANNELS[1:]]
        _, ref, ctrl, err, fnn, cur = self.rows
        self.ref3 = ref.reshape(3, 6)
        eta = state[0:6]
        eta_d = self.ref3[0]
        # views created once: the per-step path only fills them
        ctrl_tau, ctrl_pd, ctrl_f, ctrl_alpha = ctrl[0:6], ctrl[6:12], ctrl[12:18], ctrl[18:24]
        self.tau = ctrl_tau
        err6 = err[0:6]
        w_norms = fnn[2:8]
        hypot, cos, sin, nan = math.hypot, math.cos, math.sin, math.nan
        subtract = np.subtract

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
            err[6] = hypot(e[0], e[1], e[2])
            part = diag.get("s")
            err[7] = nan if part is None else hypot(*part.tolist())
            # /controller/fnn
            added = diag.get("rules_added", 0)
            part = diag.get("w_norms")
            if part is not None:
                w_norms[:] = part
            fnn[0] = diag.get("n_rules", 0)
            fnn[1] = diag.get("b_norm", nan)
            fnn[8] = added
            fnn[9] = diag.get("projection_active", 0)
            # /environment/current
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
            err[6] = hypot(e[0], e[1], e[2])
            err[7] = s_norm
            cur[:] = (speed, direction, speed * cos(direction), speed * sin(direction))
            return added

        self.pack = pack
        self.pack_parts = pack_parts
