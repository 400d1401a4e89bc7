"""The paper's adaptive FNN controller (eqs 21, 23, 30, 40 as corrected in controller.md §3).

    tau = f_hat + J^T K_d s + alpha,   f_hat = W_hat^T Psi(x),   b = J^-1(eta) s

- f_hat approximates f = M nu_r_dot + C(nu) nu_r + D(nu) nu_r + g(eta) (eq 19) with the
  self-constructing :class:`controllers.fnn.FNN`; the controller does not know the model.
- Weight law (eq 30 with the sign that makes the Lyapunov proof work): column k of W_hat follows
  w_k_dot = gamma_w Psi b_k, projected onto ||w_k|| <= M_k. Discrete time: at step t the
  increment gamma_w (t - t_prev) Psi(x_t) b_k(t) is applied after tau(t) is formed (so tau never
  depends on its own step's update), then w_k is rescaled radially onto the ball.
  M_k = F_k,max sqrt(max_rules): since sum_j psi_j = 1, |f_hat_k| <= ||w_k||. (The paper's
  M_k = ||w_k(0)|| would freeze weights that start at 0.)
- Robust term (eq 40 with a boundary layer): alpha = rho b / max(||b||, delta),
  rho = eps_N + d_B. Outside the layer it equals the paper's rho b/||b||; inside it is a linear
  gain rho/delta on b. The layer trades s -> 0 for uniform ultimate boundedness: the Lyapunov
  derivative is negative whenever ||b|| >= delta, so b ends in (a neighbourhood of) the set
  ||b|| <= delta.
- Growth (feedback-error learning): e = tau - f_hat = J^T K_d s + alpha, the part of tau the
  network does not yet supply; a rule is added when ||e|| > k_e and the nearest centre is farther
  than k_md. Because ||alpha|| = rho min(1, ||b||/delta) and rho = 1500 N > k_e = 100 N, the
  error criterion holds almost always and k_md governs growth. The new rule's weights are
  f_hat(x_bar) of the network before the addition (tau does not jump), clipped into the ball.
- gamma_w = 0 switches learning off entirely (no weight updates, no rules): PD plus the robust
  term, the ablation every adaptive result must be reported beside.

Discrete-time stability: tau is held over the communication step h, which needs
h lambda_max(M^-1 (K_d + (rho/delta) I)) < 2; with the defaults on the default vehicle (roll,
lambda_max ~ 79 1/s) h < 25 ms (see :meth:`AdaptiveFNNController.max_step`). The proofs hold
between structure changes only (V jumps when a rule is added); additions are finite because of
max_rules and the distance criterion.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers import _kernels as K
from controllers import _validate as v
from controllers._base import (
    StepArrays,
    TrackingController,
    raise_bad_inputs,
    step_arrays,
    tracking_front_numpy,
)
from controllers.errors import ConfigError
from controllers.fnn import FNN
from controllers.pd import PAPER_K_D, PAPER_LAM

__all__ = ["AdaptiveConfig", "AdaptiveFNNController", "INPUT_SCALES"]

#: Default physical bounds x_max of the FNN inputs per input set (controller.md §4).
INPUT_SCALES: dict[str, tuple[float, ...]] = {
    # nu_r_dot [m/s^2, rad/s^2], nu_r and nu [m/s, rad/s], phi, theta [rad]
    "body": (0.5, 0.5, 0.5, 0.2, 0.2, 0.2) + (3.0, 1.0, 1.0, 0.5, 0.5, 0.5) * 2 + (0.5, 0.5),
    # ... then x, y, z [m], phi, theta [rad], psi wrapped to (-pi, pi] [rad]
    "eta": (0.5, 0.5, 0.5, 0.2, 0.2, 0.2)
    + (3.0, 1.0, 1.0, 0.5, 0.5, 0.5) * 2
    + (1000.0, 1000.0, 100.0, 0.5, 0.5, math.pi),
}
_ROBUST_MODES = ("boundary", "tanh")


@dataclass(frozen=True)
class AdaptiveConfig:
    """Options of :class:`AdaptiveFNNController` (defaults: the paper's, default vehicle).

    Parameters
    ----------
    lam : float or (6,) floats
        lambda of s = eta_tilde_dot + lambda eta_tilde [1/s] (paper: 0.1).
    K_d : float, (6,) or (6, 6)
        PD gain (paper: diag(2e4, 2e4, 2e4, 3e5, 3e5, 3e5)) [N s/m | N m s].
    gamma_w : float
        Weight-law gain gamma_w >= 0 (paper's k = 1000); 0 = learning off (no rules, no update).
    sigma : float
        Width of a new rule in scaled input units (paper: 0.1).
    k_e : float
        Error threshold of the growth criterion [N] (paper: 100).
    k_md : float
        Distance threshold [scaled units] (paper: 0.083).
    max_rules : int
        Rule cap.
    F_max : float or (6,) floats
        Bound on each output of the network [N, N, N, N m, N m, N m]
        (default (3, 3, 3, 2, 5, 5) kN / kN m).
    M : None, float or (6,) floats
        Projection radii M_k; None: F_max sqrt(max_rules).
    rho : float
        Robust gain rho = eps_N + d_B [N] (default 300 + 1200 = 1500).
    delta : float
        Boundary-layer width on ||b|| [m/s | rad/s] (default 0.05).
    robust : {"boundary", "tanh"}
        alpha = rho b / max(||b||, delta) or rho tanh(||b||/delta) b/||b||.
    inputs : {"body", "eta"}
        FNN input set: (nu_r_dot, nu_r, nu, phi, theta) (20 inputs) or
        (nu_r_dot, nu_r, nu, eta with psi wrapped) (24 inputs).
    input_scale : None or floats
        Bounds x_max of the inputs (None: :data:`INPUT_SCALES` of the input set).
    backend : {"numba", "numpy"}
        Per-step implementation; "numpy" is the reference path.
    initial_capacity : int
        Preallocated rule slots (storage doubles when full).
    """

    lam: Any = PAPER_LAM
    K_d: Any = PAPER_K_D
    gamma_w: float = 1000.0
    sigma: float = 0.1
    k_e: float = 100.0
    k_md: float = 0.083
    max_rules: int = 500
    F_max: Any = (3e3, 3e3, 3e3, 2e3, 5e3, 5e3)
    M: Any = None
    rho: float = 1500.0
    delta: float = 0.05
    robust: str = "boundary"
    inputs: str = "body"
    input_scale: Any = None
    backend: str = "numba"
    initial_capacity: int = 64

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "lam", v.vector("lam", self.lam, 6, strict=True))
        s(self, "K_d", v.gain_matrix("K_d", self.K_d))
        s(self, "gamma_w", v.real("gamma_w", self.gamma_w))
        s(self, "sigma", v.real("sigma", self.sigma, strict=True))
        s(self, "k_e", v.real("k_e", self.k_e))
        s(self, "k_md", v.real("k_md", self.k_md))
        s(self, "max_rules", v.integer("max_rules", self.max_rules))
        s(self, "F_max", v.vector("F_max", self.F_max, 6, strict=True))
        if self.M is not None:
            s(self, "M", v.vector("M", self.M, 6, strict=True))
        s(self, "rho", v.real("rho", self.rho))
        s(self, "delta", v.real("delta", self.delta, strict=True))
        s(self, "robust", v.choice("robust", self.robust, _ROBUST_MODES))
        s(self, "inputs", v.choice("inputs", self.inputs, tuple(INPUT_SCALES)))
        n_in = len(INPUT_SCALES[self.inputs])
        if self.input_scale is None:
            s(self, "input_scale", INPUT_SCALES[self.inputs])
        else:
            s(self, "input_scale", v.vector("input_scale", self.input_scale, n_in, strict=True))
        s(self, "backend", v.choice("backend", self.backend, ("numba", "numpy")))
        s(self, "initial_capacity", v.integer("initial_capacity", self.initial_capacity, low=1))
        v.rule_storage(self.initial_capacity, self.max_rules, 1, self.n_inputs, 6)

    @property
    def n_inputs(self) -> int:
        """Number of FNN inputs of the chosen input set (20 or 24)."""
        return len(self.input_scale)

    @property
    def projection_radius(self) -> tuple[float, ...]:
        """M_k [N | N m]: ``M`` if given, else F_max sqrt(max_rules)."""
        if self.M is not None:
            return self.M
        root = math.sqrt(max(self.max_rules, 1))
        return tuple(f * root for f in self.F_max)


class AdaptiveFNNController(TrackingController):
    """Adaptive controller of the paper: FNN + PD + robust term (see the module docstring).

    Parameters
    ----------
    config : AdaptiveConfig, optional
        Options; keyword ``options`` override its fields.
    **options
        Any field of :class:`AdaptiveConfig`.

    Examples
    --------
    >>> ctrl = AdaptiveFNNController()
    >>> z = np.zeros(6)
    >>> tau = ctrl.step(0.0, z, z, np.array([1.0, 0, 0, 0, 0, 0]), z, z)
    >>> ctrl.diagnostics()["n_rules"]
    1
    """

    def __init__(self, config: AdaptiveConfig | None = None, **options: Any) -> None:
        super().__init__()
        cfg: AdaptiveConfig = v.build(AdaptiveConfig, config, options)
        self.config = cfg
        self._lam = np.array(cfg.lam)
        self._K_d = np.array(cfg.K_d)
        self._Mk = np.array(cfg.projection_radius)
        self._scale = np.array(cfg.input_scale)
        self._numba = cfg.backend == "numba"
        # packed parameters and mode flags of the numba kernel (offsets K.P_*)
        self._P = np.concatenate(
            [
                self._lam,
                self._K_d.ravel(),
                self._Mk,
                [cfg.rho, cfg.delta, cfg.k_e, cfg.k_md * cfg.k_md],
                self._scale,
            ]
        )
        self._flags = (K.FLAG_TANH if cfg.robust == "tanh" else 0) | (
            K.FLAG_ETA if cfg.inputs == "eta" else 0
        )
        try:
            self.fnn = FNN(
                cfg.n_inputs,
                6,
                self._scale,
                sigma=cfg.sigma,
                k_e=cfg.k_e,
                k_md=cfg.k_md,
                max_rules=cfg.max_rules,
                weight_bound=self._Mk,
                initial_capacity=cfg.initial_capacity,
                window=1,
            )
        except ConfigError as exc:  # pragma: no cover - every field is validated above
            raise ConfigError(f"FNN configuration: {exc}") from None
        self._out = np.zeros(K.OUT_LEN + cfg.n_inputs)
        self._xbar = self._out[K.X_BAR :]  # a view: the kernel writes x_bar there
        self._rules_added = 0
        self._n_proj = 0

    def reset(self) -> None:
        """Remove every rule, zero the weights and forget the previous step time."""
        super().reset()
        self.fnn.reset()
        self._rules_added = 0
        self._n_proj = 0

    def _stiffness(self) -> NDArray[np.float64]:
        return self._K_d + (self.config.rho / self.config.delta) * np.eye(6)

    @property
    def n_rules(self) -> int:
        """Current number of fuzzy rules."""
        return self.fnn.n_rules

    @property
    def W_hat(self) -> NDArray[np.float64]:
        """(n_rules, 6) weight matrix W_hat (a copy; column k is w_k)."""
        return self.fnn.W_hat

    def step(
        self,
        t: float,
        eta: ArrayLike,
        nu: ArrayLike,
        eta_d: ArrayLike,
        eta_d_dot: ArrayLike,
        eta_d_ddot: ArrayLike,
    ) -> NDArray[np.float64]:
        """Control force tau = f_hat + J^T K_d s + alpha at time t, then one learning step.

        Parameters
        ----------
        t : float
            Time [s]; must increase. The weight law's Euler step uses dt = t - t_prev
            (0 on the first step after :meth:`reset`).
        eta : (6,) array_like
            Pose [m, m, m, rad, rad, rad], NED, continuous psi.
        nu : (6,) array_like
            Body velocity [m/s, m/s, m/s, rad/s, rad/s, rad/s].
        eta_d, eta_d_dot, eta_d_ddot : (6,) array_like
            Reference pose and its first two time derivatives.

        Returns
        -------
        tau : (6,) ndarray
            [N, N, N, N m, N m, N m] (a new array).

        Raises
        ------
        MeasurementError
            For a non-increasing t, a wrong shape, a non-finite value or |theta| at 90 deg.
        """
        t, dt = self._dt(t)
        arrays = step_arrays(eta, nu, eta_d, eta_d_dot, eta_d_ddot)
        cfg = self.config
        fnn = self.fnn
        gain = cfg.gamma_w * dt
        can_grow = self._can_grow()
        out = self._out
        if self._numba:
            n = fnn._n
            flags = self._flags | (K.FLAG_GROW if can_grow else 0)
            status, nb, n_proj = K.adaptive_step(
                *arrays, self._P, fnn._C, fnn._inv_sig2, fnn._W, fnn._psi, out, n, flags, gain
            )
            added = 0
            if status == K.GROW:
                fnn.add_rule(self._xbar, out[K.F_HAT : K.F_HAT + 6])
                n_proj = K.adaptive_finish(
                    self._P, fnn._C, fnn._inv_sig2, fnn._W, fnn._psi, out, n + 1, gain, True
                )
                added = 1
            elif status != K.OK:
                raise_bad_inputs(status, arrays)
        else:
            nb, n_proj, added = self._step_numpy(arrays, gain, can_grow)
        self._b_norm = nb
        self._n_proj = n_proj
        self._rules_added = added
        self._t_prev = t
        return out[K.TAU : K.TAU + 6].copy()

    def _features_numpy(self, eta: NDArray[np.float64]) -> NDArray[np.float64]:
        o = self._out
        head = [o[K.NU_R_DOT : K.NU_R_DOT + 6], o[K.NU_R : K.NU_R + 6], self._nu]
        if self.config.inputs == "body":
            tail = eta[3:5]
        else:
            tail = np.concatenate([eta[:5], [math.atan2(math.sin(eta[5]), math.cos(eta[5]))]])
        return self.fnn.scale(np.concatenate(head + [tail]))

    def _step_numpy(
        self, arrays: StepArrays, gain: float, can_grow: bool
    ) -> tuple[float, int, int]:
        """Run one step on the reference path (vectorized numpy, same results as numba)."""
        cfg = self.config
        fnn = self.fnn
        out = self._out
        eta, nu, eta_d, eta_d_dot, eta_d_ddot = arrays
        status = tracking_front_numpy(
            eta, nu, eta_d, eta_d_dot, eta_d_ddot, self._lam, self._K_d, out
        )
        if status != K.OK:
            raise_bad_inputs(status, arrays)
        b = out[K.B : K.B + 6].copy()
        nb = float(np.linalg.norm(b))
        if cfg.robust == "boundary":
            alpha = cfg.rho * b / max(nb, cfg.delta)
        else:
            g = cfg.rho * np.tanh(nb / cfg.delta) / nb if nb > 0 else cfg.rho / cfg.delta
            alpha = g * b
        out[K.ALPHA : K.ALPHA + 6] = alpha
        self._nu = arrays[1]
        x_bar = self._features_numpy(arrays[0])
        self._xbar[:] = x_bar
        psi, d_min_sq = fnn.firing_sq(x_bar)
        f_hat = psi @ fnn._W[: fnn._n] if fnn._n else np.zeros(6)
        e = out[K.TAU_PD : K.TAU_PD + 6] + alpha  # feedback-error learning: e = tau - f_hat
        added = 0
        if can_grow and all(K.growth_criteria(float(e @ e), d_min_sq, cfg.k_e,
                                              cfg.k_md * cfg.k_md)):
            fnn.add_rule(x_bar, f_hat)
            psi, _ = fnn.firing(x_bar)
            f_hat = psi @ fnn._W[: fnn._n]
            added = 1
        out[K.F_HAT : K.F_HAT + 6] = f_hat
        out[K.TAU : K.TAU + 6] = f_hat + out[K.TAU_PD : K.TAU_PD + 6] + alpha
        n = fnn._n
        n_proj = 0
        if n:
            W = fnn._W[:n]
            W += gain * np.outer(psi, b)  # eq 30, Euler step
            nrm = np.linalg.norm(W, axis=0)
            over = nrm > self._Mk
            W[:, over] *= self._Mk[over] / nrm[over]  # radial projection onto ||w_k|| <= M_k
            n_proj = int(np.count_nonzero(over))
            out[K.W_NORMS : K.W_NORMS + 6] = np.minimum(nrm, self._Mk)
        else:
            out[K.W_NORMS : K.W_NORMS + 6] = 0.0
        return nb, n_proj, added

    def diagnostics(self) -> dict[str, Any]:
        """Parts of the last step, for recording.

        Returns
        -------
        dict
            ``tau``, ``tau_pd`` (J^T K_d s), ``f_hat``, ``alpha``, ``s`` ((6,) arrays in
            N | N m, and m/s | rad/s for ``s``), ``b_norm`` (float, ||J^-1 s||), ``n_rules``
            (int), ``w_norms`` ((6,) ||w_k||), ``rules_added`` (int, this step) and
            ``projection_active`` (int, outputs projected this step).
        """
        return self._diag_common(self.fnn.n_rules, self._rules_added, self._n_proj)

    def write_parts(
        self, ctrl: NDArray[np.float64], fnn: NDArray[np.float64]
    ) -> tuple[float, int]:
        """Write the last step's parts into the master's rows (what :meth:`diagnostics` says).

        Parameters
        ----------
        ctrl : (24,) ndarray
            The /auv/control row: tau, tau_pd, f_hat, alpha.
        fnn : (10,) ndarray
            The /controller/fnn row: n_rules, b_norm, w_norms (6), rules_added,
            projection_active.

        Returns
        -------
        (float, int)
            ``|s|`` [m/s | rad/s] and ``rules_added``.
        """
        return self._write_common(ctrl, fnn, self.fnn.n_rules, self._rules_added, self._n_proj)

    def kernel_args(self) -> tuple[Callable[..., int], tuple[Any, ...]] | None:
        """Return the loop step kernel and its arguments (controllers/README.md), or None.

        None with the numpy backend, or for a subclass that changes :meth:`step`. The
        arguments hold the network's storage as it is now; a step that would add a rule is
        left to :meth:`step`.
        """
        if not self._kernel_ready(AdaptiveFNNController):
            return None
        fnn, cfg = self.fnn, self.config
        grow = K.FLAG_GROW if self._can_grow() else 0
        state = self._step_state(self._n_proj, self._rules_added)
        return K.adaptive_loop_step, (self._P, fnn._C, fnn._inv_sig2, fnn._W, fnn._psi,
                                      self._out, fnn._n, self._flags | grow, cfg.gamma_w, state)

    def _can_grow(self) -> bool:
        """Whether a step may add a rule: learning on (gamma_w > 0) and below max_rules."""
        return self.config.gamma_w > 0.0 and self.fnn._n < self.config.max_rules

    def _take_counts(self, n_proj: int, rules_added: int) -> None:
        self._n_proj = n_proj
        self._rules_added = rules_added
