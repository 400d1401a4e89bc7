"""PD baseline of the paper: tau_PD = J(eta)^T K_d s (controller.md section 2)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers import _kernels as K
from controllers import _validate as v
from controllers._base import (
    TrackingController,
    raise_bad_inputs,
    step_arrays,
    tracking_front_numpy,
)

__all__ = ["PDConfig", "PDController"]

PAPER_LAM = (0.1,) * 6
PAPER_K_D = (2e4, 2e4, 2e4, 3e5, 3e5, 3e5)


@dataclass(frozen=True)
class PDConfig:
    """Options of :class:`PDController`.

    Parameters
    ----------
    lam : float or (6,) floats
        lambda = diag(lam) > 0 of s = eta_tilde_dot + lambda eta_tilde [1/s] (paper: 0.1).
    K_d : float, (6,) or (6, 6)
        Gain K_d = K_d^T > 0 [N s/m, N s/m, N s/m, N m s, N m s, N m s] (paper:
        diag(2e4, 2e4, 2e4, 3e5, 3e5, 3e5)).
    backend : {"numba", "numpy"}
        Per-step implementation; "numpy" is the reference path (slower, same results).
    """

    lam: Any = PAPER_LAM
    K_d: Any = PAPER_K_D
    backend: str = "numba"

    def __post_init__(self) -> None:
        object.__setattr__(self, "lam", v.vector("lam", self.lam, 6, strict=True))
        object.__setattr__(self, "K_d", v.gain_matrix("K_d", self.K_d))
        object.__setattr__(self, "backend", v.choice("backend", self.backend, ("numba", "numpy")))


class PDController(TrackingController):
    """The paper's comparison controller tau = J^T(eta) K_d s.

    s = eta_r_dot - eta_dot with eta_r_dot = eta_d_dot + lambda (eta_d - eta) (eqs 12-14,
    corrected). Defaults are the paper's gains for the default 5.4 t vehicle.

    Parameters
    ----------
    config : PDConfig, optional
        Options; keyword ``options`` override its fields.
    **options
        ``lam``, ``K_d``, ``backend`` (see :class:`PDConfig`).

    Examples
    --------
    >>> ctrl = PDController()
    >>> z = np.zeros(6)
    >>> tau = ctrl.step(0.0, z, z, np.array([1.0, 0, 0, 0, 0, 0]), z, z)
    >>> float(tau[0])  # J^T K_d lam eta_tilde = 2e4 * 0.1 * 1 m
    2000.0
    """

    def __init__(self, config: PDConfig | None = None, **options: Any) -> None:
        super().__init__()
        self.config: PDConfig = v.build(PDConfig, config, options)
        self._lam = np.array(self.config.lam)
        self._K_d = np.array(self.config.K_d)
        self._K_d_flat = self._K_d.ravel().copy()
        self._numba = self.config.backend == "numba"

    def _stiffness(self) -> NDArray[np.float64]:
        return self._K_d

    @property
    def n_rules(self) -> int:
        """Number of fuzzy rules: always 0 (same interface as the adaptive controller)."""
        return 0

    def step(
        self,
        t: float,
        eta: ArrayLike,
        nu: ArrayLike,
        eta_d: ArrayLike,
        eta_d_dot: ArrayLike,
        eta_d_ddot: ArrayLike,
    ) -> NDArray[np.float64]:
        """Control force for the measurement and reference at time t.

        Parameters
        ----------
        t : float
            Time [s]; must increase from step to step.
        eta : (6,) array_like
            Pose [m, m, m, rad, rad, rad], NED, continuous psi.
        nu : (6,) array_like
            Body velocity [m/s, m/s, m/s, rad/s, rad/s, rad/s].
        eta_d, eta_d_dot, eta_d_ddot : (6,) array_like
            Reference pose and its first two time derivatives (same units, per s, per s^2).

        Returns
        -------
        tau : (6,) ndarray
            [N, N, N, N m, N m, N m] (a new array).

        Raises
        ------
        MeasurementError
            For a non-increasing t, a wrong shape, a non-finite value or |theta| at 90 deg.
        """
        t, _ = self._dt(t)
        arrays = step_arrays(eta, nu, eta_d, eta_d_dot, eta_d_ddot)
        out = self._out
        if self._numba:
            status, nb = K.pd_step(*arrays, self._lam, self._K_d_flat, out)
        else:
            status = tracking_front_numpy(*arrays, self._lam, self._K_d, out)
            out[K.TAU : K.TAU + 6] = out[K.TAU_PD : K.TAU_PD + 6]
            nb = float(np.linalg.norm(out[K.B : K.B + 6]))
        if status != K.OK:
            raise_bad_inputs(status, arrays)
        self._b_norm = nb
        self._t_prev = t
        return out[K.TAU : K.TAU + 6].copy()

    def diagnostics(self) -> dict[str, Any]:
        """Parts of the last step (same keys as the adaptive controller; FNN parts are 0).

        Returns
        -------
        dict
            ``tau``, ``tau_pd``, ``f_hat``, ``alpha``, ``s`` ((6,) arrays), ``b_norm`` (float,
            ||J^-1 s||), ``n_rules``, ``rules_added``, ``projection_active`` (int, 0) and
            ``w_norms`` ((6,) zeros).
        """
        return self._diag_common(0, 0, 0)

    def write_parts(
        self, ctrl: NDArray[np.float64], fnn: NDArray[np.float64]
    ) -> tuple[float, int]:
        """Write the last step's parts into the master's rows (see the adaptive controller's)."""
        return self._write_common(ctrl, fnn, 0, 0, 0)

    def kernel_args(self) -> tuple[Callable[..., int], tuple[Any, ...]] | None:
        """Return the loop step kernel and its arguments (controllers/README.md), or None.

        None with the numpy backend, or for a subclass that changes :meth:`step`.
        """
        if not self._kernel_ready(PDController):
            return None
        return K.pd_loop_step, (self._lam, self._K_d_flat, self._out, self._step_state(0, 0))
