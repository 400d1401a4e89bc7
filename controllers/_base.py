"""Shared machinery of the two controllers: tracking references, step checks, parts, kernels."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controllers import _kernels as K
from controllers import protocol as R
from controllers.errors import MeasurementError
from controllers.kinematics import THETA_LIMIT, J, J_dot, J_inv

STEP_ARGS = ("eta", "nu", "eta_d", "eta_d_dot", "eta_d_ddot")
_F8 = np.dtype(np.float64)
_SHAPE6 = (6,)
_STRIDE = (8,)
_Vec6 = NDArray[np.float64]
#: The five (6,) float64 arguments of ``step`` in :data:`STEP_ARGS` order (a fixed-length
#: tuple, so that ``*arrays`` type-checks against the kernels' parameters).
StepArrays = tuple[_Vec6, _Vec6, _Vec6, _Vec6, _Vec6]


def as_vec6(name: str, a: Any) -> NDArray[np.float64]:
    """Return ``a`` as a C-contiguous float64 (6,) array or raise MeasurementError naming it."""
    if type(a) is np.ndarray and a.dtype is _F8 and a.shape == _SHAPE6 and a.strides == _STRIDE:
        return a
    try:
        arr = np.ascontiguousarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise MeasurementError(f"{name} must be 6 real numbers, got {a!r}") from None
    if arr.shape != (6,):
        raise MeasurementError(f"{name} must have shape (6,), got {arr.shape}")
    return arr


def step_arrays(
    eta: Any, nu: Any, eta_d: Any, eta_d_dot: Any, eta_d_ddot: Any
) -> StepArrays:
    """Return the five (6,) arguments of ``step`` as float64 arrays, in :data:`STEP_ARGS` order."""
    return (
        as_vec6("eta", eta),
        as_vec6("nu", nu),
        as_vec6("eta_d", eta_d),
        as_vec6("eta_d_dot", eta_d_dot),
        as_vec6("eta_d_ddot", eta_d_ddot),
    )


def raise_bad_inputs(status: int, arrays: tuple[NDArray[np.float64], ...]) -> None:
    """Turn a kernel status code into a MeasurementError that names the offending input."""
    if status == K.NONFINITE:
        for name, a in zip(STEP_ARGS, arrays, strict=True):
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                raise MeasurementError(
                    f"{name}[{bad[0]}] = {a[bad[0]]} is not finite; a controller needs finite "
                    "measurements and references"
                )
    if status == K.SINGULAR:
        raise MeasurementError(
            f"eta[4] (theta) = {arrays[0][4]:.6g} rad is at the Euler-angle singularity "
            f"(|theta| must be < {THETA_LIMIT:.6f} rad); J(eta)^-1 and J_dot are undefined there"
        )
    raise MeasurementError(f"controller kernel failed with status {status}")


def tracking_front_numpy(
    eta: NDArray[np.float64],
    nu: NDArray[np.float64],
    eta_d: NDArray[np.float64],
    eta_d_dot: NDArray[np.float64],
    eta_d_ddot: NDArray[np.float64],
    lam: NDArray[np.float64],
    K_d: NDArray[np.float64],
    out: NDArray[np.float64],
) -> int:
    """Numpy reference of :func:`controllers._kernels.tracking_front` (same ``out`` layout)."""
    arrays = (eta, nu, eta_d, eta_d_dot, eta_d_ddot)
    if not all(np.all(np.isfinite(a)) for a in arrays):
        return K.NONFINITE
    if math.cos(eta[4]) < K.COS_THETA_MIN:
        return K.SINGULAR
    Jm, Ji = J(eta), J_inv(eta)
    eta_dot = Jm @ nu
    eta_r_dot = eta_d_dot + lam * (eta_d - eta)  # eq 14 (corrected)
    eta_r_ddot = eta_d_ddot + lam * (eta_d_dot - eta_dot)
    s = eta_r_dot - eta_dot  # eq 13
    nu_r = Ji @ eta_r_dot  # eq 15
    nu_r_dot = Ji @ (eta_r_ddot - J_dot(eta, eta_dot) @ nu_r)  # eq 16
    out[K.S : K.S + 6] = s
    out[K.B : K.B + 6] = Ji @ s  # eq 29
    out[K.TAU_PD : K.TAU_PD + 6] = Jm.T @ (K_d @ s)
    out[K.NU_R : K.NU_R + 6] = nu_r
    out[K.NU_R_DOT : K.NU_R_DOT + 6] = nu_r_dot
    return K.OK


#: For each field of the control row (:data:`controllers.protocol.CONTROL_FIELDS`), where its
#: value sits in a controller's ``_out`` buffer.
_OUT_OF_PART = {"tau": K.TAU, "tau_pd": K.TAU_PD, "f_hat": K.F_HAT, "alpha": K.ALPHA}
_CTRL_ROW_INDEX = np.array(
    [_OUT_OF_PART[f.rsplit("_", 1)[0]] + R.DOF_NAMES.index(f.rsplit("_", 1)[1])
     for f in R.CONTROL_FIELDS]
)


class TrackingController:
    """Common state of the controllers: last time, output buffer, input checks."""

    _out: NDArray[np.float64]

    def __init__(self) -> None:
        self._out = np.zeros(K.OUT_LEN)
        self._t_prev: float | None = None
        self._b_norm = 0.0
        #: the step state the loop step kernel keeps (K.KS_* slots), see kernel_args
        self._kstate = np.zeros(K.KSTATE_LEN)

    def reset(self) -> None:
        """Forget the previous step time (the next step has dt = 0)."""
        self._t_prev = None
        self._out[:] = 0.0
        self._b_norm = 0.0
        self._kstate[:] = 0.0

    # -- the compiled loop's interface (controllers/README.md, "The kernel protocol") -------
    def _step_state(self, n_proj: int, rules_added: int) -> NDArray[np.float64]:
        """Write the step state the kernel starts from into ``_kstate`` and return it."""
        ks = self._kstate
        ks[K.KS_HAS_PREV] = 0.0 if self._t_prev is None else 1.0
        ks[K.KS_T_PREV] = 0.0 if self._t_prev is None else self._t_prev
        ks[K.KS_B_NORM] = self._b_norm
        ks[K.KS_N_PROJ] = n_proj
        ks[K.KS_RULES_ADDED] = rules_added
        return ks

    def _kernel_ready(self, cls: Any) -> bool:
        """Whether the loop step kernel may stand for :meth:`step` of this object.

        It may when the numba backend is chosen and ``step`` is ``cls``'s own: a subclass
        that changes ``step`` runs in the general loop unless it gives its own kernel.
        """
        numba_backend: bool = getattr(self, "_numba", False)
        return numba_backend and getattr(type(self), "step", None) is cls.step

    def sync_from_kernel(self) -> None:
        """Take over the step state the loop step kernel left (its last ordinary step).

        The compiled loop calls it after every call of the kernel; the next :meth:`step`
        (in Python) then continues from that step, as if every step had run here.
        """
        ks = self._kstate
        if ks[K.KS_HAS_PREV] != 0.0:
            self._t_prev = float(ks[K.KS_T_PREV])
        self._b_norm = float(ks[K.KS_B_NORM])
        self._take_counts(int(ks[K.KS_N_PROJ]), int(ks[K.KS_RULES_ADDED]))

    def _take_counts(self, n_proj: int, rules_added: int) -> None:
        """Keep the step's projection and rule counts (the adaptive controller has them)."""

    def _dt(self, t: Any) -> tuple[float, float]:
        """Return (t, dt) after checking that t is finite and increases."""
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise MeasurementError(f"t must be a real number [s], got {t!r}") from None
        if not math.isfinite(t):
            raise MeasurementError(f"t = {t} is not finite")
        tp = self._t_prev
        if tp is None:
            return t, 0.0
        if not t > tp:
            raise MeasurementError(
                f"t = {t!r} s does not increase (previous step at t = {tp!r} s); "
                "call reset() to start again"
            )
        return t, t - tp

    def max_step(self, M: Any) -> float:
        """Largest communication step h [s] for which the held tau stays stable.

        The controller holds tau over a step h; the stiffest closed-loop mode needs
        h * lambda_max(M^-1 (K_d + (rho/delta) I)) < 2 (controller.md section 5). With the
        paper's gains on the default vehicle (roll: 3.3e5 / 4181) this gives h < 25 ms.

        Parameters
        ----------
        M : (6, 6) array_like
            Plant inertia M = M_RB + M_A [kg, kg m, kg m^2].

        Returns
        -------
        float
            2 / lambda_max [s]; 0 if M^-1 (K_d + (rho/delta) I) overflows.
        """
        M = np.asarray(M, dtype=float)
        if M.shape != (6, 6) or not np.all(np.isfinite(M)):
            raise MeasurementError(f"M must be a finite (6, 6) matrix, got shape {M.shape}")
        with np.errstate(over="ignore", invalid="ignore"):
            A = np.linalg.solve(M, self._stiffness())
        if not np.all(np.isfinite(A)):  # gains near the float limit: no step is stable
            return 0.0
        lam = np.linalg.eigvals(A)
        return float(2.0 / np.max(np.abs(lam)))

    def _stiffness(self) -> NDArray[np.float64]:
        raise NotImplementedError

    def _write_common(
        self, ctrl: NDArray[np.float64], fnn: NDArray[np.float64],
        n_rules: int, rules_added: int, n_proj: int,
    ) -> tuple[float, int]:
        # the numpy twin of the kernel _kernels.write_rows (see its docstring)
        o = self._out
        o.take(_CTRL_ROW_INDEX, out=ctrl)
        fnn[R.N_RULES] = n_rules
        fnn[R.B_NORM] = self._b_norm
        fnn[R.W_NORMS : R.W_NORMS + 6] = o[K.W_NORMS : K.W_NORMS + 6]
        fnn[R.RULES_ADDED] = rules_added
        fnn[R.PROJECTION_ACTIVE] = n_proj
        return math.hypot(*o[K.S : K.S + 6].tolist()), rules_added

    def _diag_common(self, n_rules: int, rules_added: int, n_proj: int) -> dict[str, Any]:
        o = self._out
        return {
            "tau": o[K.TAU : K.TAU + 6].copy(),
            "tau_pd": o[K.TAU_PD : K.TAU_PD + 6].copy(),
            "f_hat": o[K.F_HAT : K.F_HAT + 6].copy(),
            "alpha": o[K.ALPHA : K.ALPHA + 6].copy(),
            "s": o[K.S : K.S + 6].copy(),
            "b_norm": float(self._b_norm),
            "n_rules": int(n_rules),
            "w_norms": o[K.W_NORMS : K.W_NORMS + 6].copy(),
            "rules_added": int(rules_added),
            "projection_active": int(n_proj),
        }
