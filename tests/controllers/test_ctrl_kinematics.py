"""Kinematics J, J^-1, J_dot (ZYX Euler) against identities and finite differences."""

import numpy as np
import pytest

from controllers import _kernels as K
from controllers._base import tracking_front_numpy
from controllers.kinematics import THETA_LIMIT, J, J_dot, J_inv, R_nb, T_Theta

rng = np.random.default_rng(1)


def random_eta(n=20, theta_max=1.3):
    eta = rng.uniform(-3, 3, (n, 6))
    eta[:, :3] *= 100
    eta[:, 4] = rng.uniform(-theta_max, theta_max, n)
    eta[:, 5] = rng.uniform(-10, 10, n)  # unwrapped psi
    return eta


@pytest.mark.parametrize("eta", random_eta())
def test_J_inverse_and_rotation_identities(eta):
    Jm = J(eta)
    np.testing.assert_allclose(J_inv(eta) @ Jm, np.eye(6), atol=1e-12)
    R = R_nb(*eta[3:])
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-13)
    np.testing.assert_allclose(Jm[:3, :3], R)
    np.testing.assert_allclose(Jm[3:, 3:], T_Theta(eta[3], eta[4]))
    assert np.all(Jm[:3, 3:] == 0) and np.all(Jm[3:, :3] == 0)


def test_rotation_matches_elementary_rotations():
    # yaw of 90 deg maps body x onto NED east
    np.testing.assert_allclose(R_nb(0, 0, np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    # pitch up 90 deg (limit) maps body x onto NED up (-z)
    np.testing.assert_allclose(R_nb(0, np.pi / 2, 0) @ [1, 0, 0], [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(R_nb(np.pi / 2, 0, 0) @ [0, 1, 0], [0, 0, 1], atol=1e-15)


@pytest.mark.parametrize("eta", random_eta(10))
def test_J_dot_matches_central_differences(eta):
    eta_dot = rng.uniform(-1, 1, 6)
    h = 1e-6
    fd = (J(eta + h * eta_dot) - J(eta - h * eta_dot)) / (2 * h)
    np.testing.assert_allclose(J_dot(eta, eta_dot), fd, atol=2e-7 * max(1, np.abs(fd).max()))


def test_J_dot_along_a_trajectory():
    # d/dt (J(eta(t)) nu(t)) with eta_dot = J nu, checked on an integrated trajectory
    eta = np.array([1.0, 2.0, 3.0, 0.3, -0.4, 2.0])
    nu = np.array([2.0, 0.1, -0.2, 0.05, 0.1, -0.2])
    h = 1e-5
    e_p = eta + h * J(eta) @ nu
    e_m = eta - h * J(eta) @ nu
    fd = (J(e_p) - J(e_m)) / (2 * h)
    np.testing.assert_allclose(J_dot(eta, J(eta) @ nu), fd, rtol=1e-6, atol=1e-9)


def test_shape_errors_name_the_argument():
    with pytest.raises(ValueError, match="eta"):
        J(np.zeros(5))
    with pytest.raises(ValueError, match="eta_dot"):
        J_dot(np.zeros(6), np.zeros(3))


def test_theta_limit_is_just_below_90_degrees():
    assert np.pi / 2 - 1e-5 < THETA_LIMIT < np.pi / 2


@pytest.mark.parametrize("seed", range(10))
def test_numba_front_equals_numpy_reference(seed):
    r = np.random.default_rng(seed)
    eta = random_eta(1)[0]
    args = [eta] + [r.uniform(-2, 2, 6) for _ in range(4)]
    lam = r.uniform(0.05, 0.5, 6)
    A = r.normal(size=(6, 6))
    Kd = A @ A.T + 6 * np.eye(6)
    out_nb = np.zeros(K.OUT_LEN)
    out_np = np.zeros(K.OUT_LEN)
    assert K.tracking_front(*args, lam, Kd.ravel(), out_nb) == K.OK
    assert tracking_front_numpy(*args, lam, Kd, out_np) == K.OK
    np.testing.assert_allclose(out_nb, out_np, rtol=1e-11, atol=1e-11)


def test_nu_r_dot_is_the_derivative_of_nu_r():
    """nu_r_dot of eq 16 equals d/dt J^-1(eta(t)) eta_r_dot(t) along a trajectory."""
    lam = np.full(6, 0.1)
    Kd = np.eye(6)

    def refs(t):
        # smooth reference and smooth actual motion with consistent derivatives
        eta_d = np.array([np.sin(t), t, 0.5 * t**2, 0.1 * np.sin(t), 0.2 * t, t**2])
        eta_d_dot = np.array([np.cos(t), 1, t, 0.1 * np.cos(t), 0.2, 2 * t])
        eta_d_ddot = np.array([-np.sin(t), 0, 1, -0.1 * np.sin(t), 0, 2])
        eta = np.array([0.3 * t, np.cos(t), 0.1, 0.2 * np.sin(t), -0.3 * t, 0.5 * t])
        eta_dot = np.array([0.3, -np.sin(t), 0, 0.2 * np.cos(t), -0.3, 0.5])
        nu = J_inv(eta) @ eta_dot
        return eta, nu, eta_d, eta_d_dot, eta_d_ddot

    t0, h = 0.7, 1e-6
    outs = []
    for t in (t0 - h, t0, t0 + h):
        out = np.zeros(K.OUT_LEN)
        assert tracking_front_numpy(*refs(t), lam, Kd, out) == K.OK
        outs.append(out)
    fd = (outs[2][K.NU_R : K.NU_R + 6] - outs[0][K.NU_R : K.NU_R + 6]) / (2 * h)
    np.testing.assert_allclose(outs[1][K.NU_R_DOT : K.NU_R_DOT + 6], fd, rtol=1e-6, atol=1e-7)
