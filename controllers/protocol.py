"""What a co-simulation master needs of a controller: its methods, its rows, its loop kernel.

A controller is any object with the methods of :class:`Controller`. A step of it has parts
that a master records beside tau, in two rows whose layout is defined here once, by field
name (the offsets below are computed from the names):

- the control row (:data:`CONTROL_FIELDS`): tau = f_hat + tau_pd + alpha, each part (6,) in
  :data:`DOF_NAMES` order;
- the learning row (:data:`FNN_FIELDS`): the FNN's rule count, ||b||, ||w_k||, the rules
  added and the outputs projected in this step (a PD controller fills zeros).

A controller may also write those rows itself (``write_parts``) and give the master's
compiled loop a numba kernel of its step (:class:`KernelController`): then its ordinary
steps run many at a time in one compiled call (``controllers/README.md``, "The kernel
protocol"). Nothing here depends on the co-simulation: ``cosim`` imports this module
(its ``/auv/control`` and ``/controller/fnn`` channels are these rows), not the other way
round, so the controllers stay usable without the FMU or the master.

Units: forces [N], moments [N·m]; ``b_norm`` and ``s`` [m/s | rad/s].
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "ALPHA",
    "B_NORM",
    "CONTROL_FIELDS",
    "DOF_NAMES",
    "FNN_FIELDS",
    "F_HAT",
    "N_RULES",
    "PROJECTION_ACTIVE",
    "RULES_ADDED",
    "STEP_OK",
    "TAU",
    "TAU_PD",
    "W_NORMS",
    "Controller",
    "KernelController",
]

#: The six generalized force components of tau (Fossen's notation).
DOF_NAMES = ("X", "Y", "Z", "K", "M", "N")

#: The control row: tau, then its PD, network and robust parts, six components each.
CONTROL_FIELDS = tuple(f"{part}_{n}" for part in ("tau", "tau_pd", "f_hat", "alpha")
                       for n in DOF_NAMES)
#: The learning row: rule count, ||b||, ||w_k|| per output, rules added, outputs projected.
FNN_FIELDS = (("n_rules", "b_norm") + tuple(f"w_norm_{n}" for n in DOF_NAMES)
              + ("rules_added", "projection_active"))

#: Where each (6,) part starts in the control row.
TAU, TAU_PD, F_HAT, ALPHA = (CONTROL_FIELDS.index(f"{p}_X") for p in
                             ("tau", "tau_pd", "f_hat", "alpha"))
#: Where each field sits in the learning row (``W_NORMS``: the first of six).
N_RULES, B_NORM, W_NORMS, RULES_ADDED, PROJECTION_ACTIVE = (
    FNN_FIELDS.index(n) for n in ("n_rules", "b_norm", "w_norm_X", "rules_added",
                                  "projection_active"))

#: What a loop step kernel returns for an ordinary step; any other value hands the step to
#: the controller's Python ``step``.
STEP_OK = 0


class Controller(Protocol):
    """The methods a master calls on a controller (the built-in ones: PD and adaptive).

    A controller never reads a clock: time comes in as ``t``. It may also have
    ``write_parts(ctrl_row, fnn_row) -> (|s|, rules_added)``: the parts of the last step
    written straight into the control and learning rows (what :meth:`diagnostics` says,
    bit for bit), which saves the master a dict per step.
    """

    def reset(self) -> None:
        """Forget everything learnt; back to the initial configuration."""

    def step(
        self,
        t: float,
        eta: np.ndarray,
        nu: np.ndarray,
        eta_d: np.ndarray,
        eta_d_dot: np.ndarray,
        eta_d_ddot: np.ndarray,
    ) -> np.ndarray:
        """Return tau (6,) [N, N, N, N·m, N·m, N·m] for the measurement and reference at t [s].

        ``t`` increases from step to step; eta [m, rad] is the NED pose with continuous
        psi, nu [m/s, rad/s] the body velocity, eta_d and its two derivatives the
        reference. A refused input raises ``ValueError`` (or ``ArithmeticError``).
        """

    def diagnostics(self) -> dict[str, Any]:
        """Return the parts of the last step.

        Keys (each may be absent; the master records 0 then): ``tau_pd``, ``f_hat``,
        ``alpha``, ``s`` ((6,) arrays), ``b_norm`` (float), ``n_rules``, ``rules_added``,
        ``projection_active`` (int), ``w_norms`` ((6,) array).
        """

    def max_step(self, M: Any) -> float:
        """Return the largest stable communication step h [s] for a plant inertia M (6, 6).

        A scenario refuses an h at or above it (``docs/design/controller.md`` §5); return
        ``math.inf`` for a controller that sets no bound.
        """


@runtime_checkable
class KernelController(Protocol):
    """A controller whose ordinary steps the master's compiled loop may run (optional).

    ``kernel_args()`` returns ``(loop_step, args)``, or None when the compiled loop must not
    run this controller now (e.g. its numpy backend). ``loop_step`` is a compiled numba
    function (:func:`controllers.jit.kernel` or ``numba.njit``) called once per step as::

        status = loop_step(t, eta, nu, eta_d, eta_d_dot, eta_d_ddot, args, ctrl_row, fnn_row, s)

    with the arrays of :meth:`Controller.step` ((6,) float64 views), ``args`` as given, the
    sample's control and learning rows (:data:`CONTROL_FIELDS`, :data:`FNN_FIELDS`) and
    ``s`` (6,). For an ordinary step it fills both rows (tau in the control row is what the
    plant gets) and ``s`` exactly as :meth:`Controller.step` followed by ``write_parts``
    would, updates whatever state it keeps in ``args`` and returns :data:`STEP_OK`. Any
    other status leaves the controller's state as it was: the master then calls
    :meth:`sync_from_kernel` and runs that step in Python (a rule to add, an input to
    refuse). ``kernel_args`` is called before every compiled call (the arrays may have
    grown) and :meth:`sync_from_kernel` after it.
    """

    def kernel_args(self) -> tuple[Callable[..., int], tuple[Any, ...]] | None:
        """Return the loop step kernel and its arguments, or None (see the class)."""

    def sync_from_kernel(self) -> None:
        """Take over the state the kernel's last ordinary step left in its arguments."""
