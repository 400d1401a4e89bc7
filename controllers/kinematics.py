"""Kinematics of the 6-DOF vehicle: J(eta), J(eta)^-1 and the analytic time derivative J_dot.

ZYX Euler angles (Fossen 2021, eqs 2.18-2.41): eta = [x, y, z, phi, theta, psi] in NED,
nu = [u, v, w, p, q, r] in the body frame, eta_dot = J(eta) nu with

    J(eta) = blockdiag(R(Theta), T(Theta)),  R = Rz(psi) Ry(theta) Rx(phi),
    T = [[1, s_phi t_theta, c_phi t_theta], [0, c_phi, -s_phi], [0, s_phi/c_theta, c_phi/c_theta]].

J^-1 = blockdiag(R^T, T^-1) with T^-1 = [[1, 0, -s_theta], [0, c_phi, c_theta s_phi],
[0, -s_phi, c_theta c_phi]] (no singularity), and J_dot = blockdiag(R S(omega), T_dot) where
omega = T^-1 Theta_dot is the body angular rate and T_dot is differentiated entry by entry.
J and J_dot are singular at theta = +-90 deg; :data:`THETA_LIMIT` is the pitch beyond which
the controllers refuse a measurement.

These are the numpy reference implementations (clear, vectorized); the controllers'
per-step path uses the scalar numba kernels of :mod:`controllers._kernels`, which are
tested to agree with these.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["J", "J_inv", "J_dot", "R_nb", "T_Theta", "THETA_LIMIT"]

#: Largest |theta| [rad] accepted (cos theta >= 1e-6): beyond it T(Theta) is numerically singular.
THETA_LIMIT: float = float(np.arccos(1e-6))


def _angles(eta: ArrayLike) -> NDArray[np.float64]:
    eta = np.asarray(eta, dtype=float)
    if eta.shape != (6,):
        raise ValueError(f"eta must have shape (6,), got {eta.shape}")
    return eta


def _skew(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def R_nb(phi: float, theta: float, psi: float) -> NDArray[np.float64]:
    """Rotation matrix body -> NED, R = Rz(psi) Ry(theta) Rx(phi) (Fossen eq 2.18).

    Parameters
    ----------
    phi, theta, psi : float
        Roll, pitch, yaw [rad].

    Returns
    -------
    (3, 3) ndarray
        Orthonormal rotation matrix [-].
    """
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cphi, -sphi], [0.0, sphi, cphi]])
    Ry = np.array([[cth, 0.0, sth], [0.0, 1.0, 0.0], [-sth, 0.0, cth]])
    Rz = np.array([[cpsi, -spsi, 0.0], [spsi, cpsi, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ Ry @ Rx


def T_Theta(phi: float, theta: float) -> NDArray[np.float64]:
    """Euler-rate transformation Theta_dot = T(Theta) omega (Fossen eq 2.41).

    Parameters
    ----------
    phi, theta : float
        Roll and pitch [rad]; |theta| < pi/2.

    Returns
    -------
    (3, 3) ndarray
        T [-].
    """
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, tth = np.cos(theta), np.tan(theta)
    return np.array(
        [[1.0, sphi * tth, cphi * tth], [0.0, cphi, -sphi], [0.0, sphi / cth, cphi / cth]]
    )


def J(eta: ArrayLike) -> NDArray[np.float64]:
    """Return the velocity transformation matrix of eta_dot = J nu (paper eq 7).

    Parameters
    ----------
    eta : (6,) array_like
        [x, y, z, phi, theta, psi] [m, m, m, rad, rad, rad]; |theta| < pi/2.

    Returns
    -------
    (6, 6) ndarray
        blockdiag(R, T).
    """
    eta = _angles(eta)
    out = np.zeros((6, 6))
    out[:3, :3] = R_nb(eta[3], eta[4], eta[5])
    out[3:, 3:] = T_Theta(eta[3], eta[4])
    return out


def J_inv(eta: ArrayLike) -> NDArray[np.float64]:
    """Inverse J(eta)^-1 = blockdiag(R^T, T^-1) in closed form (paper eq 9).

    Parameters
    ----------
    eta : (6,) array_like
        [x, y, z, phi, theta, psi] [m, m, m, rad, rad, rad].

    Returns
    -------
    (6, 6) ndarray
        J^-1, with T^-1 = [[1, 0, -s_theta], [0, c_phi, c_theta s_phi], [0, -s_phi, c_theta c_phi]].
    """
    eta = _angles(eta)
    cphi, sphi = np.cos(eta[3]), np.sin(eta[3])
    cth, sth = np.cos(eta[4]), np.sin(eta[4])
    out = np.zeros((6, 6))
    out[:3, :3] = R_nb(eta[3], eta[4], eta[5]).T
    out[3:, 3:] = np.array([[1.0, 0.0, -sth], [0.0, cphi, cth * sphi], [0.0, -sphi, cth * cphi]])
    return out


def J_dot(eta: ArrayLike, eta_dot: ArrayLike) -> NDArray[np.float64]:
    """Analytic time derivative of J(eta) along eta_dot (needed by eq 16).

    Parameters
    ----------
    eta : (6,) array_like
        [x, y, z, phi, theta, psi] [m, m, m, rad, rad, rad].
    eta_dot : (6,) array_like
        d(eta)/dt [m/s, m/s, m/s, rad/s, rad/s, rad/s] (e.g. J(eta) nu).

    Returns
    -------
    (6, 6) ndarray
        blockdiag(R S(omega), T_dot) with omega = T^-1 Theta_dot [1/s].
    """
    eta = _angles(eta)
    eta_dot = np.asarray(eta_dot, dtype=float)
    if eta_dot.shape != (6,):
        raise ValueError(f"eta_dot must have shape (6,), got {eta_dot.shape}")
    phi, theta = eta[3], eta[4]
    dphi, dth = eta_dot[3], eta_dot[4]
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth, tth = np.cos(theta), np.sin(theta), np.tan(theta)
    omega = J_inv(eta)[3:, 3:] @ eta_dot[3:]
    out = np.zeros((6, 6))
    out[:3, :3] = R_nb(phi, theta, eta[5]) @ _skew(omega)
    sec2 = 1.0 / cth**2
    out[3:, 3:] = np.array(
        [
            [0.0, cphi * tth * dphi + sphi * sec2 * dth, -sphi * tth * dphi + cphi * sec2 * dth],
            [0.0, -sphi * dphi, -cphi * dphi],
            [
                0.0,
                cphi / cth * dphi + sphi * sth * sec2 * dth,
                -sphi / cth * dphi + cphi * sth * sec2 * dth,
            ],
        ]
    )
    return out
