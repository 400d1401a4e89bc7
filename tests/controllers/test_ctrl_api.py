"""Public API of PDController and AdaptiveFNNController: defaults, checks, diagnostics, backends."""

import math

import numpy as np
import pytest

from controllers import (
    AdaptiveConfig,
    AdaptiveFNNController,
    ConfigError,
    MeasurementError,
    PDConfig,
    PDController,
)
from controllers import _kernels as K

DIAG_KEYS = {
    "tau_pd", "f_hat", "alpha", "s", "b_norm", "n_rules", "w_norms", "rules_added",
    "projection_active",
}  # fmt: skip
Z = np.zeros(6)


def random_step_args(rng, scale=1.0):
    eta = rng.uniform(-1, 1, 6) * [50, 50, 10, 0.3, 0.3, 4]
    nu = rng.uniform(-1, 1, 6) * [2, 0.5, 0.5, 0.2, 0.2, 0.2] * scale
    eta_d = eta + rng.uniform(-1, 1, 6) * [5, 5, 2, 0.1, 0.1, 0.3] * scale
    eta_d_dot = rng.uniform(-1, 1, 6) * [2, 2, 0.5, 0.1, 0.1, 0.1] * scale
    eta_d_ddot = rng.uniform(-1, 1, 6) * [0.2, 0.2, 0.1, 0.05, 0.05, 0.05] * scale
    return eta, nu, eta_d, eta_d_dot, eta_d_ddot


def test_paper_defaults():
    a = AdaptiveConfig()
    assert a.lam == (0.1,) * 6
    assert np.allclose(np.diag(a.K_d), [2e4, 2e4, 2e4, 3e5, 3e5, 3e5])
    assert (a.gamma_w, a.sigma, a.k_e, a.k_md, a.rho, a.delta) == (
        1000.0, 0.1, 100.0, 0.083, 1500.0, 0.05,
    )  # fmt: skip
    assert a.inputs == "body" and a.n_inputs == 20
    assert AdaptiveConfig(inputs="eta").n_inputs == 24
    np.testing.assert_allclose(
        a.projection_radius, np.array([3e3, 3e3, 3e3, 2e3, 5e3, 5e3]) * math.sqrt(a.max_rules)
    )
    assert PDConfig().K_d == a.K_d


def test_pd_is_J_transpose_K_d_s():
    from controllers.kinematics import J

    rng = np.random.default_rng(0)
    pd = PDController()
    args = random_step_args(rng)
    tau = pd.step(0.0, *args)
    eta, nu, eta_d, eta_d_dot, _ = args
    s = eta_d_dot + 0.1 * (eta_d - eta) - J(eta) @ nu
    Kd = np.diag([2e4, 2e4, 2e4, 3e5, 3e5, 3e5])
    np.testing.assert_allclose(tau, J(eta).T @ Kd @ s, rtol=1e-12)
    d = pd.diagnostics()
    assert DIAG_KEYS <= set(d)
    np.testing.assert_allclose(d["s"], s, rtol=1e-12)
    assert d["n_rules"] == 0 and np.all(d["f_hat"] == 0) and np.all(d["alpha"] == 0)
    assert pd.n_rules == 0


def test_adaptive_diagnostics_have_the_same_keys_and_types():
    pd, ad = PDController(), AdaptiveFNNController()
    rng = np.random.default_rng(1)
    args = random_step_args(rng)
    pd.step(0.0, *args)
    tau = ad.step(0.0, *args)
    dp, da = pd.diagnostics(), ad.diagnostics()
    assert set(dp) == set(da) and DIAG_KEYS <= set(da)
    for key in ("tau_pd", "f_hat", "alpha", "s", "w_norms"):
        assert da[key].shape == (6,) and dp[key].shape == (6,)
    for key in ("n_rules", "rules_added", "projection_active"):
        assert type(da[key]) is int and type(dp[key]) is int
    assert type(da["b_norm"]) is float
    np.testing.assert_allclose(tau, da["f_hat"] + da["tau_pd"] + da["alpha"], rtol=1e-12)
    np.testing.assert_allclose(da["tau_pd"], dp["tau_pd"])
    assert da["n_rules"] == 1 and da["rules_added"] == 1  # first step: no rule covers x


def test_robust_term_boundary_layer():
    ad = AdaptiveFNNController(gamma_w=0)
    eta_d = np.array([1.0, 0, 0, 0, 0, 0])
    ad.step(0.0, Z, Z, eta_d, Z, Z)  # s = b = (0.1, 0, ...): outside the layer
    np.testing.assert_allclose(ad.diagnostics()["alpha"], [1500, 0, 0, 0, 0, 0])
    ad.reset()
    ad.step(0.0, Z, Z, 0.1 * eta_d, Z, Z)  # ||b|| = 0.01 < delta: linear gain rho/delta
    np.testing.assert_allclose(ad.diagnostics()["alpha"], [1500 * 0.01 / 0.05, 0, 0, 0, 0, 0])
    ad = AdaptiveFNNController(gamma_w=0, robust="tanh")
    ad.step(0.0, Z, Z, 0.1 * eta_d, Z, Z)
    np.testing.assert_allclose(ad.diagnostics()["alpha"][0], 1500 * math.tanh(0.2))
    ad.reset()
    ad.step(0.0, Z, Z, Z, Z, Z)  # b = 0: no 0/0
    assert np.all(ad.diagnostics()["alpha"] == 0)


def test_gamma_w_zero_is_pd_plus_robust_term():
    rng = np.random.default_rng(2)
    pd, off = PDController(), AdaptiveFNNController(gamma_w=0)
    for k in range(50):
        args = random_step_args(rng)
        tp = pd.step(0.01 * k, *args)
        to = off.step(0.01 * k, *args)
        d = off.diagnostics()
        np.testing.assert_allclose(to, tp + d["alpha"], rtol=1e-12, atol=1e-9)
        assert d["n_rules"] == 0 and np.all(d["f_hat"] == 0)


def test_time_must_increase_and_dt_is_zero_after_reset():
    ad = AdaptiveFNNController()
    rng = np.random.default_rng(3)
    args = random_step_args(rng)
    ad.step(1.0, *args)
    assert np.all(ad.diagnostics()["w_norms"] == 0)  # dt = 0 on the first step
    with pytest.raises(MeasurementError, match="t = 1.0"):
        ad.step(1.0, *args)
    with pytest.raises(ValueError, match="does not increase"):
        ad.step(0.5, *args)
    ad.step(1.01, *args)
    assert np.all(ad.diagnostics()["w_norms"] > 0)
    ad.reset()
    assert ad.n_rules == 0
    ad.step(0.0, *args)  # allowed again after reset
    with pytest.raises(MeasurementError, match="t = nan"):
        ad.step(float("nan"), *args)


@pytest.mark.parametrize("ctrl_cls", [PDController, AdaptiveFNNController])
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_non_finite_and_malformed_inputs_raise_naming_them(ctrl_cls, backend):
    ctrl = ctrl_cls(backend=backend)
    rng = np.random.default_rng(4)
    args = list(random_step_args(rng))
    names = ["eta", "nu", "eta_d", "eta_d_dot", "eta_d_ddot"]
    for i, name in enumerate(names):
        bad = [a.copy() for a in args]
        bad[i][2] = np.inf if i % 2 else np.nan
        with pytest.raises(MeasurementError, match=rf"{name}\[2\]"):
            ctrl.step(0.0, *bad)
        bad = list(args)
        bad[i] = np.zeros(5)
        with pytest.raises(MeasurementError, match=rf"{name} must have shape"):
            ctrl.step(0.0, *bad)
    bad = [a.copy() for a in args]
    bad[0][4] = np.pi / 2
    with pytest.raises(MeasurementError, match="theta"):
        ctrl.step(0.0, *bad)
    # a failed step leaves no trace: the same t is still accepted
    tau = ctrl.step(0.0, *args)
    assert np.all(np.isfinite(tau))
    # lists are accepted
    ctrl.step(0.1, *[a.tolist() for a in args])


@pytest.mark.parametrize(
    "options, name",
    [
        ({"lam": -0.1}, "lam"),
        ({"lam": [0.1] * 5}, "lam"),
        ({"K_d": [1.0] * 5 + [-1.0]}, "K_d"),
        ({"K_d": np.ones((6, 6))}, "K_d"),
        ({"K_d": np.triu(np.ones((6, 6)))}, "K_d"),
        ({"gamma_w": -1.0}, "gamma_w"),
        ({"gamma_w": float("inf")}, "gamma_w"),
        ({"sigma": 0.0}, "sigma"),
        ({"k_e": -1.0}, "k_e"),
        ({"k_md": float("nan")}, "k_md"),
        ({"max_rules": 10.5}, "max_rules"),
        ({"F_max": [1.0] * 6 + [2.0]}, "F_max"),
        ({"M": 0.0}, "M"),
        ({"rho": -1.0}, "rho"),
        ({"delta": 0.0}, "delta"),
        ({"robust": "sign"}, "robust"),
        ({"inputs": "all"}, "inputs"),
        ({"input_scale": [1.0] * 19}, "input_scale"),
        ({"backend": "cuda"}, "backend"),
        ({"gamma": 1000.0}, "gamma"),
        ({"gamma_w": True}, "gamma_w"),
    ],
)
def test_bad_configuration_names_the_option(options, name):
    with pytest.raises(ConfigError, match=name):
        AdaptiveFNNController(**options)
    if set(options) <= {"lam", "K_d", "backend"}:
        with pytest.raises(ValueError, match=name):
            PDController(**options)


def test_config_object_and_overrides():
    cfg = AdaptiveConfig(gamma_w=5.0)
    ctrl = AdaptiveFNNController(cfg, sigma=0.2)
    assert ctrl.config.gamma_w == 5.0 and ctrl.config.sigma == 0.2
    with pytest.raises(AttributeError):
        cfg.gamma_w = 1.0  # frozen
    with pytest.raises(ConfigError, match="config"):
        AdaptiveFNNController(PDConfig())


@pytest.mark.parametrize("inputs", ["body", "eta"])
@pytest.mark.parametrize("robust", ["boundary", "tanh"])
def test_numba_path_equals_numpy_reference(inputs, robust):
    """A few hundred steps with rule growth, projection and both input sets: same tau."""
    opts = dict(
        inputs=inputs, robust=robust, gamma_w=1e5, max_rules=40, initial_capacity=4, M=[300.0] * 6
    )
    a = AdaptiveFNNController(backend="numba", **opts)
    b = AdaptiveFNNController(backend="numpy", **opts)
    rng = np.random.default_rng(5)
    n_proj = 0
    for k in range(300):
        args = random_step_args(rng, scale=0.3)
        ta = a.step(0.01 * k, *args)
        tb = b.step(0.01 * k, *args)
        np.testing.assert_allclose(ta, tb, rtol=1e-7, atol=1e-4)  # roundoff only
        da, db = a.diagnostics(), b.diagnostics()
        for key in DIAG_KEYS:
            np.testing.assert_allclose(da[key], db[key], rtol=1e-7, atol=1e-4, err_msg=key)
        n_proj += da["projection_active"]
    np.testing.assert_allclose(a.W_hat, b.W_hat, rtol=1e-7, atol=1e-4)
    assert a.n_rules == 40 and n_proj > 0


def test_projection_keeps_weights_in_the_ball_under_adversarial_inputs():
    """Theorem 1: ||w_k|| <= M_k whatever the inputs (huge errors, huge gain, random states)."""
    M = np.array([100.0, 200.0, 300.0, 50.0, 60.0, 70.0])
    ctrl = AdaptiveFNNController(gamma_w=1e9, M=M, max_rules=30)
    rng = np.random.default_rng(6)
    worst = 0.0
    projections = 0
    for k in range(2000):
        args = random_step_args(rng, scale=float(rng.choice([0.01, 1.0, 100.0])))
        args[0][4] = np.clip(args[0][4], -1.5, 1.5)
        ctrl.step(0.01 * k, *args)
        d = ctrl.diagnostics()
        norms = np.linalg.norm(ctrl.W_hat, axis=0)
        worst = max(worst, float(np.max(norms / M)))
        np.testing.assert_allclose(norms, d["w_norms"], rtol=1e-12)
        assert np.all(np.abs(d["f_hat"]) <= M * (1 + 1e-12))  # sum psi = 1
        projections += d["projection_active"]
    assert worst <= 1.0 + 1e-12
    assert projections > 1000  # the ball was actually pushed against


def test_new_rule_is_bump_free():
    """A rule added at x carries f_hat(x) of the network before the addition: tau is unchanged."""
    ctrl = AdaptiveFNNController(gamma_w=1e4, k_md=0.05)
    rng = np.random.default_rng(7)
    checked = 0
    base = random_step_args(rng, scale=0.3)
    for k in range(400):
        args = [a + 0.02 * rng.normal(size=6) * (k // 50 + 1) for a in base]
        W_before = ctrl.W_hat
        C_before = ctrl.fnn.centres
        tau = ctrl.step(0.01 * k, *args)
        d = ctrl.diagnostics()
        room = np.linalg.norm(W_before, axis=0) < 0.5 * ctrl._Mk  # clipping not involved
        if d["rules_added"] and len(W_before) and np.all(room):
            # prediction of the old network at the new centre
            x_bar = ctrl.fnn.centres[-1]
            z = -np.sum((x_bar - C_before) ** 2, axis=1) / 0.01
            psi = np.exp(z - z.max())
            psi /= psi.sum()
            np.testing.assert_allclose(d["f_hat"], psi @ W_before, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(tau, d["f_hat"] + d["tau_pd"] + d["alpha"], rtol=1e-12)
            checked += 1
    assert checked >= 5


def test_max_rules_and_storage_growth_in_the_controller():
    ctrl = AdaptiveFNNController(max_rules=20, initial_capacity=2)
    rng = np.random.default_rng(8)
    for k in range(200):
        ctrl.step(0.01 * k, *random_step_args(rng))
    assert ctrl.n_rules == 20 and ctrl.fnn.capacity == 32
    assert ctrl.diagnostics()["rules_added"] == 0


def test_max_step_gives_25_ms_on_the_default_vehicle():
    """h lambda_max(M^-1 (K_d + rho/delta I)) < 2; roll: 3.3e5 / 4181 -> h < 25 ms."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from controllers_plant import M

    h_ad = AdaptiveFNNController().max_step(M)
    h_pd = PDController().max_step(M)
    assert 0.023 < h_ad < 0.0255
    assert h_pd > h_ad
    assert K.OUT_LEN == 54
