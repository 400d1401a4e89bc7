"""The signal schema of a run: topics, their fields, and the display topics.

One place for the names every part uses: the master packs one row per channel of
:data:`CHANNELS` at each sample; the recorders (in memory, MCAP file, live view),
the reader, the metrics, plots and replay verification look the fields up by these
names. The 3-D display topics (Foxglove schemas) are named here too.

Field units: pose x, y, z [m], phi, theta, psi [rad] (NED, ZYX Euler); body velocity
u, v, w [m/s], p, q, r [rad/s]; forces X, Y, Z [N], moments K, M, N [N·m]; current
speed [m/s], direction [rad] (the way the water flows, from north towards east).
"""

from __future__ import annotations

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
