"""Self-constructing fuzzy neural network (paper section 2, eqs 1-5; controller.md section 4).

Five layers: inputs, Gaussian memberships, rule firing phi_j = exp(-sum_i (x_i - c_ij)^2 /
sigma_ij^2), normalization psi_j = phi_j / sum_k phi_k, and the zero-order Takagi-Sugeno-Kang
output y = W^T Psi (eq 5), W of shape (rules, outputs). Psi is computed as a softmax of
-d_j^2/sigma_j^2 (log-sum-exp), so it stays finite far from every centre, where every raw phi_j
underflows to 0 (sigma = 0.1 in 20 dimensions).

Inputs are scaled by fixed physical bounds, x_bar = clip(x / x_max, -1, 1); centres, widths and
the distance criterion live in these units.

Structure learning (no rules at start; GD-FNN, Wu & Er 2000): a rule is added at x_bar when the
error criterion ||e|| > k_e and the distance criterion min_j ||x_bar - c_j|| > k_md both hold and
fewer than ``max_rules`` rules exist. k_md = 0.083 ~ 0.1 sqrt(ln 2) is the radius at which the
nearest rule (sigma = 0.1) fires at 0.5 (epsilon-completeness with epsilon = 0.5).

Rule storage is preallocated and grows by doubling; every per-sample operation is
O(rules x (inputs + outputs)). Only structure changes (an added or pruned rule) touch the
bounded window of recent samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers import _kernels as K
from controllers import _validate as v
from controllers.errors import ConfigError, MeasurementError

__all__ = ["FNN", "FNNConfig", "LearnResult"]


@dataclass(frozen=True)
class FNNConfig:
    """Options of :class:`FNN` (all validated on construction).

    Parameters
    ----------
    sigma : float
        Width sigma_0 of a new rule in scaled input units (paper: 0.1).
    k_e : float
        Error threshold of the growth criterion, in output units (paper: 100 N).
    k_md : float
        Distance threshold: a rule is added only if the nearest centre is farther than k_md
        (Euclidean, scaled units; paper: 0.083).
    max_rules : int
        Cap on the rule count.
    weight_bound : None, float or (n_outputs,) floats
        Radius M_k of the projection ball ||w_k|| <= M_k (None: unbounded). New-rule weights are
        clipped into the ball and supervised updates are projected onto it.
    learning_rate : float
        Supervised mode: normalized-LMS step size between structure changes, in (0, 2).
    window : int
        Supervised mode: number of recent samples kept for the regularized least-squares
        re-solve of the weights after a structure change (and for ERR pruning).
    ridge : float
        Supervised mode: regularization of that re-solve, pulling towards the current weights.
        It must be large enough that a rule which barely fires on the window keeps its weights
        (1e-6 let such weights reach 30x the target's range on sorted Hermite input, grid RMSE
        19.5; 0.1 gives 0.039 there and leaves the shuffled benchmark unchanged, 17 rules).
    decay_horizon : int
        GD-FNN decaying thresholds (0 = off): over this many samples k_e and k_md decay
        geometrically from ``k_e_start``/``k_md_start`` to ``k_e``/``k_md``.
    k_e_start, k_md_start : float or None
        Start values of the decaying thresholds (None: 10 k_e and 3 k_md).
    per_input_widths : bool
        GD-FNN per-input widths: a new rule's width along input i is
        |x_bar_i - c_nearest,i| / sqrt(ln(1/completeness)), clipped to [sigma_min, sigma].
    completeness : float
        epsilon of the epsilon-completeness used by ``per_input_widths``, in (0, 1).
    sigma_min : float
        Smallest width produced by ``per_input_widths`` and ``width_reduction``.
    width_reduction : bool
        GD-FNN sensitivity-based width reduction: when the error criterion holds but the input
        is already covered, the nearest rule's widths along the inputs whose share of the width
        sensitivity is at least 1/n_inputs are multiplied by ``k_w`` (not at the ``max_rules`` cap
        for an input no rule covers: shrinking the nearest rule would not cover it).
    k_w : float
        Width reduction factor, in (0, 1).
    prune : bool
        GD-FNN error-reduction-ratio pruning (QR over the window), every ``prune_every`` samples:
        rules whose significance eta_j = sqrt(sum_k err_jk^2 / n_outputs) < ``k_err`` are removed.
    k_err : float
        ERR significance threshold.
    prune_every : int
        Pruning period in samples.
    initial_capacity : int
        Preallocated rule slots (storage doubles when full).
    """

    sigma: float = 0.1
    k_e: float = 100.0
    k_md: float = 0.083
    max_rules: int = 500
    weight_bound: Any = None
    learning_rate: float = 0.5
    window: int = 200
    ridge: float = 0.1
    decay_horizon: int = 0
    k_e_start: float | None = None
    k_md_start: float | None = None
    per_input_widths: bool = False
    completeness: float = 0.5
    sigma_min: float = 0.02
    width_reduction: bool = False
    k_w: float = 0.9
    prune: bool = False
    k_err: float = 0.002
    prune_every: int = 50
    initial_capacity: int = 16

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "sigma", v.real("sigma", self.sigma, strict=True))
        s(self, "k_e", v.real("k_e", self.k_e))
        s(self, "k_md", v.real("k_md", self.k_md))
        s(self, "max_rules", v.integer("max_rules", self.max_rules))
        if self.weight_bound is not None:
            wb = np.asarray(self.weight_bound, dtype=object)
            n = 1 if wb.ndim == 0 else len(wb)
            s(self, "weight_bound", v.vector("weight_bound", self.weight_bound, n, strict=True))
        lr = v.real("learning_rate", self.learning_rate, strict=True)
        if lr >= 2.0:
            raise ConfigError(f"option 'learning_rate' must be in (0, 2), got {lr:g}")
        s(self, "learning_rate", lr)
        s(self, "window", v.integer("window", self.window, low=1))
        s(self, "ridge", v.real("ridge", self.ridge, strict=True))
        s(self, "decay_horizon", v.integer("decay_horizon", self.decay_horizon))
        if self.k_e_start is not None:
            s(self, "k_e_start", v.real("k_e_start", self.k_e_start))
        if self.k_md_start is not None:
            s(self, "k_md_start", v.real("k_md_start", self.k_md_start))
        s(self, "per_input_widths", v.flag("per_input_widths", self.per_input_widths))
        c = v.real("completeness", self.completeness, strict=True)
        if c >= 1.0:
            raise ConfigError(f"option 'completeness' must be in (0, 1), got {c:g}")
        s(self, "completeness", c)
        s(self, "sigma_min", v.real("sigma_min", self.sigma_min, strict=True))
        if self.sigma_min > self.sigma:
            raise ConfigError(
                f"option 'sigma_min' ({self.sigma_min:g}) must not exceed 'sigma' ({self.sigma:g})"
            )
        s(self, "width_reduction", v.flag("width_reduction", self.width_reduction))
        kw = v.real("k_w", self.k_w, strict=True)
        if kw >= 1.0:
            raise ConfigError(f"option 'k_w' must be in (0, 1), got {kw:g}")
        s(self, "k_w", kw)
        s(self, "prune", v.flag("prune", self.prune))
        s(self, "k_err", v.real("k_err", self.k_err))
        s(self, "prune_every", v.integer("prune_every", self.prune_every, low=1))
        s(self, "initial_capacity", v.integer("initial_capacity", self.initial_capacity, low=1))


@dataclass(frozen=True)
class LearnResult:
    """What one supervised :meth:`FNN.learn` step did.

    Attributes
    ----------
    error : (n_outputs,) ndarray
        target - prediction before the step.
    rule_added : bool
        Whether a rule was added.
    n_pruned : int
        Rules removed by ERR pruning in this step.
    n_rules : int
        Rule count after the step.
    """

    error: NDArray[np.float64]
    rule_added: bool
    n_pruned: int
    n_rules: int


class FNN:
    """Online self-constructing zero-order TSK fuzzy neural network (paper eqs 1-5).

    Parameters
    ----------
    n_inputs : int
        Input dimension r.
    n_outputs : int
        Output dimension (6 for the controller).
    input_scale : float or (n_inputs,) array_like
        Physical bounds x_max > 0 [input units]; x_bar = clip(x / x_max, -1, 1).
    config : FNNConfig, optional
        Options; keyword ``options`` override its fields (see :class:`FNNConfig`).
    **options
        Any field of :class:`FNNConfig`.

    Examples
    --------
    >>> net = FNN(1, 1, 4.0, k_e=0.01)
    >>> for x in np.linspace(-4, 4, 50):
    ...     _ = net.learn([x], [np.sin(x)])
    >>> net.n_rules > 0
    True
    """

    def __init__(
        self,
        n_inputs: int,
        n_outputs: int,
        input_scale: ArrayLike,
        config: FNNConfig | None = None,
        **options: Any,
    ) -> None:
        self.n_inputs = v.integer("n_inputs", n_inputs, low=1)
        self.n_outputs = v.integer("n_outputs", n_outputs, low=1)
        self.input_scale = np.array(
            v.vector("input_scale", input_scale, self.n_inputs, strict=True)
        )
        self.config: FNNConfig = v.build(FNNConfig, config, options)
        c = self.config
        v.rule_storage(c.initial_capacity, c.max_rules, c.window, self.n_inputs, self.n_outputs)
        wb = self.config.weight_bound
        if wb is not None and len(wb) not in (1, self.n_outputs):
            raise ConfigError(
                f"option 'weight_bound' must be a scalar or have {self.n_outputs} entries, "
                f"got {len(wb)}"
            )
        self.weight_bound = (
            np.full(self.n_outputs, np.inf)
            if wb is None
            else np.broadcast_to(np.asarray(wb, dtype=float), (self.n_outputs,)).copy()
        )
        self.reset()

    # ------------------------------------------------------------------ storage
    def reset(self) -> None:
        """Remove every rule and forget the sample window."""
        cap = self.config.initial_capacity
        self._C = np.zeros((cap, self.n_inputs))
        self._inv_sig2 = np.zeros((cap, self.n_inputs))
        self._W = np.zeros((cap, self.n_outputs))
        self._psi = np.zeros(cap)
        self._n = 0
        self._n_seen = 0
        wn = self.config.window
        self._win_x = np.zeros((wn, self.n_inputs))
        self._win_t = np.zeros((wn, self.n_outputs))
        self._win_len = 0
        self._win_pos = 0

    @property
    def n_rules(self) -> int:
        """Number of fuzzy rules u."""
        return self._n

    @property
    def capacity(self) -> int:
        """Preallocated rule slots (doubles when full)."""
        return self._C.shape[0]

    @property
    def centres(self) -> NDArray[np.float64]:
        """(n_rules, n_inputs) rule centres c_j in scaled units (a copy)."""
        return self._C[: self._n].copy()

    @property
    def widths(self) -> NDArray[np.float64]:
        """(n_rules, n_inputs) widths sigma_ij in scaled units (a copy)."""
        return 1.0 / np.sqrt(self._inv_sig2[: self._n])

    @property
    def W_hat(self) -> NDArray[np.float64]:
        """(n_rules, n_outputs) consequent weights W_hat (a copy; column k is w_k)."""
        return self._W[: self._n].copy()

    def _grow_storage(self) -> None:
        cap = 2 * self._C.shape[0]
        for name in ("_C", "_inv_sig2", "_W"):
            old = getattr(self, name)
            new = np.zeros((cap, old.shape[1]))
            new[: self._n] = old[: self._n]
            setattr(self, name, new)
        self._psi = np.zeros(cap)

    def add_rule(
        self, c: ArrayLike, w: ArrayLike, sigma: float | ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Append a rule with centre ``c`` (scaled units) and weights ``w``.

        The weights are clipped into the projection ball: |w_k| <= sqrt(M_k^2 - ||w_k||^2),
        so the existing weights are untouched and ||w_k|| <= M_k still holds.

        Parameters
        ----------
        c : (n_inputs,) array_like
            Centre in scaled units.
        w : (n_outputs,) array_like
            Desired weights of the new rule [output units].
        sigma : float or (n_inputs,) array_like, optional
            Width(s); default ``config.sigma``.

        Returns
        -------
        (n_outputs,) ndarray
            The weights actually stored.

        Raises
        ------
        ConfigError
            If ``max_rules`` rules exist already, or ``c``, ``w`` or ``sigma`` is not finite or
            has the wrong shape (or a width is not positive).
        """
        if self._n >= self.config.max_rules:
            raise ConfigError(f"max_rules = {self.config.max_rules} reached")
        c_arr = np.asarray(c, dtype=float)
        if c_arr.shape != (self.n_inputs,) or not np.all(np.isfinite(c_arr)):
            raise ConfigError(f"c must be {self.n_inputs} finite numbers, got {c!r}")
        w_arr = np.asarray(w, dtype=float)
        if w_arr.shape != (self.n_outputs,) or not np.all(np.isfinite(w_arr)):
            raise ConfigError(f"w must be {self.n_outputs} finite numbers, got {w!r}")
        if sigma is not None:
            s_arr = np.asarray(sigma, dtype=float)
            if s_arr.shape not in ((), (self.n_inputs,)) or not np.all(
                np.isfinite(s_arr) & (s_arr > 0)
            ):
                raise ConfigError(
                    f"sigma must be a positive finite width or {self.n_inputs} of them, "
                    f"got {sigma!r}"
                )
        if self._n == self._C.shape[0]:
            self._grow_storage()
        j = self._n
        w_new: NDArray[np.float64] = w_arr.copy()
        if np.any(np.isfinite(self.weight_bound)):
            room = np.sqrt(np.maximum(self.weight_bound**2 - np.sum(self._W[:j] ** 2, axis=0), 0.0))
            w_new = np.clip(w_new, -room, room)
        sig = self.config.sigma if sigma is None else sigma
        self._C[j] = c_arr
        self._inv_sig2[j] = (
            1.0 / np.broadcast_to(np.asarray(sig, dtype=float), (self.n_inputs,)) ** 2
        )
        self._W[j] = w_new
        self._n = j + 1
        return w_new

    def _remove_rules(self, keep: NDArray[np.bool_]) -> None:
        n = int(np.count_nonzero(keep))
        for name in ("_C", "_inv_sig2", "_W"):
            arr = getattr(self, name)
            arr[:n] = arr[: self._n][keep]
            arr[n : self._n] = 0.0
        self._n = n

    # ------------------------------------------------------------------ forward pass
    def scale(self, x: ArrayLike) -> NDArray[np.float64]:
        """Scaled input x_bar = clip(x / x_max, -1, 1), shape (n_inputs,) or (N, n_inputs)."""
        return np.clip(np.asarray(x, dtype=float) / self.input_scale, -1.0, 1.0)

    def firing(self, x_bar: ArrayLike) -> tuple[NDArray[np.float64], float]:
        """Return the normalized firing Psi(x_bar) (eq 3, log-sum-exp) and the nearest distance.

        Parameters
        ----------
        x_bar : (n_inputs,) array_like
            Scaled input.

        Returns
        -------
        Psi : (n_rules,) ndarray
            Sums to 1 (empty without rules).
        d_min : float
            min_j ||x_bar - c_j|| (inf without rules).
        """
        psi, d_min_sq = self.firing_sq(x_bar)
        return psi, math.sqrt(d_min_sq)

    def firing_sq(self, x_bar: ArrayLike) -> tuple[NDArray[np.float64], float]:
        """:meth:`firing` with the squared distance min_j ||x_bar - c_j||^2 (inf without rules)."""
        n = self._n
        if n == 0:
            return np.zeros(0), math.inf
        diff = np.asarray(x_bar, dtype=float) - self._C[:n]
        dd = diff * diff
        z = -np.einsum("ji,ji->j", dd, self._inv_sig2[:n])
        z -= z.max()
        psi = np.exp(z)
        psi /= psi.sum()
        return psi, float(dd.sum(axis=1).min())

    def _psi_batch(self, X_bar: NDArray[np.float64]) -> NDArray[np.float64]:
        n = self._n
        diff = X_bar[:, None, :] - self._C[None, :n, :]
        z = -np.einsum("nji,ji->nj", diff * diff, self._inv_sig2[:n])
        z -= z.max(axis=1, keepdims=True)
        psi = np.exp(z)
        psi /= psi.sum(axis=1, keepdims=True)
        return psi

    def predict(self, x: ArrayLike) -> NDArray[np.float64]:
        """Network output y = W^T Psi(x_bar) (eq 5).

        Parameters
        ----------
        x : (n_inputs,) or (N, n_inputs) array_like
            Unscaled input(s) [input units].

        Returns
        -------
        (n_outputs,) or (N, n_outputs) ndarray
            Output(s); zero without rules.
        """
        x_arr = np.asarray(x, dtype=float)
        if x_arr.shape[-1:] != (self.n_inputs,) or x_arr.ndim not in (1, 2):
            raise MeasurementError(
                f"x must have shape ({self.n_inputs},) or (N, {self.n_inputs}), got {x_arr.shape}"
            )
        if not np.all(np.isfinite(x_arr)):
            raise MeasurementError("x contains a non-finite value")
        x_bar = self.scale(x_arr)
        if self._n == 0:
            return np.zeros(x_arr.shape[:-1] + (self.n_outputs,))
        if x_arr.ndim == 1:
            return self.firing(x_bar)[0] @ self._W[: self._n]
        return self._psi_batch(x_bar) @ self._W[: self._n]

    # ------------------------------------------------------------------ supervised learning
    def thresholds(self, i: int | None = None) -> tuple[float, float]:
        """(k_e, k_md) in force at sample ``i`` (default: the next sample).

        Without ``decay_horizon`` they are constant; with it they decay geometrically from the
        start values to ``k_e`` and ``k_md`` over the horizon (GD-FNN).
        """
        cfg = self.config
        i = self._n_seen if i is None else i
        if cfg.decay_horizon == 0:
            return cfg.k_e, cfg.k_md
        ke0 = 10.0 * cfg.k_e if cfg.k_e_start is None else cfg.k_e_start
        kd0 = 3.0 * cfg.k_md if cfg.k_md_start is None else cfg.k_md_start
        frac = min(i / cfg.decay_horizon, 1.0)

        def decay(start: float, end: float) -> float:
            if start <= end or end <= 0.0:
                return end if frac >= 1.0 else start + (end - start) * frac
            return start * (end / start) ** frac

        return decay(ke0, cfg.k_e), decay(kd0, cfg.k_md)

    def _new_rule_widths(self, x_bar: NDArray[np.float64]) -> float | NDArray[np.float64]:
        cfg = self.config
        if not cfg.per_input_widths or self._n == 0:
            return cfg.sigma
        diff = np.abs(x_bar - self._C[: self._n])
        nearest = np.argmin(np.sum(diff * diff, axis=1))
        sig = diff[nearest] / math.sqrt(math.log(1.0 / cfg.completeness))
        return np.clip(sig, cfg.sigma_min, cfg.sigma)

    def _reduce_widths(self, x_bar: NDArray[np.float64], psi: NDArray[np.float64]) -> None:
        """Sensitivity-based width reduction of the nearest rule (GD-FNN)."""
        cfg = self.config
        diff = x_bar - self._C[: self._n]
        j = int(np.argmin(np.sum(diff * diff, axis=1)))
        # d y / d sigma_ij is proportional to (x_i - c_ij)^2 / sigma_ij^3 for a fixed rule j
        inv = self._inv_sig2[j]
        sens = diff[j] ** 2 * inv * np.sqrt(inv)
        tot = sens.sum()
        if tot <= 0.0:
            return
        share = sens / tot
        hit = share >= 1.0 / self.n_inputs
        sig = 1.0 / np.sqrt(inv)
        sig[hit] = np.maximum(sig[hit] * cfg.k_w, cfg.sigma_min)
        self._inv_sig2[j] = 1.0 / sig**2

    def _window(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        m = self._win_len
        return self._win_x[:m], self._win_t[:m]

    def _resolve_weights(self) -> None:
        """Regularized least squares over the window, pulled towards the current weights."""
        X, T = self._window()
        n = self._n
        if n == 0 or len(X) == 0:
            return
        P = self._psi_batch(X)
        lam = self.config.ridge
        A = P.T @ P + lam * np.eye(n)
        rhs = P.T @ T + lam * self._W[:n]
        self._W[:n] = np.linalg.solve(A, rhs)
        self._project()

    def _project(self) -> None:
        if not np.any(np.isfinite(self.weight_bound)):
            return
        nrm = np.linalg.norm(self._W[: self._n], axis=0)
        over = nrm > self.weight_bound
        if np.any(over):
            self._W[: self._n, over] *= self.weight_bound[over] / nrm[over]

    def _prune(self) -> int:
        """Error-reduction-ratio pruning with a QR factorization of the window's Psi."""
        X, T = self._window()
        n = self._n
        if n < 2 or len(X) < n:
            return 0
        P = self._psi_batch(X)
        Q, _ = np.linalg.qr(P)
        tt = np.sum(T * T, axis=0)
        tt[tt == 0.0] = 1.0
        err = (Q.T @ T) ** 2 / tt  # (n, n_outputs): share of the output energy per rule
        eta = np.sqrt(np.sum(err**2, axis=1) / self.n_outputs)
        keep = eta >= self.config.k_err
        if not np.any(keep):
            keep[np.argmax(eta)] = True
        n_pruned = int(n - np.count_nonzero(keep))
        if n_pruned:
            self._remove_rules(keep)
            self._resolve_weights()
        return n_pruned

    def learn(self, x: ArrayLike, target: ArrayLike) -> LearnResult:
        """One supervised online step: structure learning, then parameter learning.

        If the error and distance criteria hold, a rule is added at x_bar (its weights
        interpolate the sample) and all weights are re-solved by regularized least squares over
        the window of recent samples; otherwise one normalized-LMS step
        W += mu Psi e^T / (Psi^T Psi) is taken (O(rules x outputs)). With ``width_reduction``,
        a large error at a covered input shrinks the nearest rule instead.

        Parameters
        ----------
        x : (n_inputs,) array_like
            Input [input units].
        target : (n_outputs,) array_like
            Desired output [output units].

        Returns
        -------
        LearnResult
        """
        x_arr = np.asarray(x, dtype=float)
        t_arr = np.asarray(target, dtype=float)
        if x_arr.shape != (self.n_inputs,):
            raise MeasurementError(f"x must have shape ({self.n_inputs},), got {x_arr.shape}")
        if t_arr.shape != (self.n_outputs,):
            raise MeasurementError(f"target must have shape ({self.n_outputs},), got {t_arr.shape}")
        for name, arr in (("x", x_arr), ("target", t_arr)):
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise MeasurementError(
                    f"{name} has a non-finite entry: {name}[{bad[0]}] = {arr[bad[0]]}"
                )
        cfg = self.config
        k_e, k_md = self.thresholds()
        x_bar = self.scale(x_arr)
        psi, d_min_sq = self.firing_sq(x_bar)
        y = psi @ self._W[: self._n] if self._n else np.zeros(self.n_outputs)
        e = t_arr - y
        # window of recent samples (ring buffer)
        self._win_x[self._win_pos] = x_bar
        self._win_t[self._win_pos] = t_arr
        self._win_pos = (self._win_pos + 1) % cfg.window
        self._win_len = min(self._win_len + 1, cfg.window)
        added = False
        big_error, far = K.growth_criteria(float(e @ e), d_min_sq, k_e, k_md * k_md)
        if big_error and far and self._n < cfg.max_rules:
            self.add_rule(x_bar, t_arr, self._new_rule_widths(x_bar))
            self._resolve_weights()
            added = True
        elif self._n:
            if big_error and cfg.width_reduction and not far:
                self._reduce_widths(x_bar, psi)
                psi, _ = self.firing(x_bar)
            e_now = t_arr - psi @ self._W[: self._n]
            self._W[: self._n] += (cfg.learning_rate / float(psi @ psi)) * np.outer(psi, e_now)
            self._project()
        self._n_seen += 1
        n_pruned = 0
        if cfg.prune and self._n_seen % cfg.prune_every == 0:
            n_pruned = self._prune()
        return LearnResult(error=e, rule_added=added, n_pruned=n_pruned, n_rules=self._n)
