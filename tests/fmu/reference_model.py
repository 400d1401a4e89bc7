"""Independent numpy/scipy reference of the AUV6DOF plant (design page plant.md, sections 1-2).

Written from the equations of the design page, not from ``fmu_src/``: Fossen (2021) form

    (M_RB + M_A) nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta) + M_A nu_c_dot

with the relative velocity nu_r = nu - nu_c of an irrotational, horizontal current that is constant
in {n} over each communication step, and the attitude integrated as a unit quaternion (Hamilton
convention, q = [q_w, q_x, q_y, q_z], body rates) with ZYX Euler angles reported from R.

The state vector used here is x = [p (3, m, in {n}), q (4), nu (6, SI, in {b})], shape (13,).

Two integrators:

* :func:`simulate_ivp`: scipy ``solve_ivp`` (DOP853, rtol 1e-10) over each communication step
  with the inputs held, the "exact" solution the FMU is compared with;
* :func:`simulate_rk4`: classic RK4 with the sub-step rule of plant.md section 1, used to
  estimate the discretization error that an RK4 plant must show (its distance from
  :func:`simulate_ivp`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

Array = NDArray[np.float64]

ETA_NAMES = ("x", "y", "z", "phi", "theta", "psi")
NU_NAMES = ("u", "v", "w", "p", "q", "r")
TAU_NAMES = ("X", "Y", "Z", "K", "M", "N")

# Munk pairs of C_A (1-based) that are zeroed when ``munk`` is false (plant.md section 1).
MUNK_PAIRS_1BASED = ((1, 5), (3, 5), (1, 6), (2, 6))


def _default_I_o() -> Array:
    return np.array([[2038.0, 13.58, 13.58], [13.58, 13587.0, 13.58], [13.58, 13.58, 13587.0]])


def _default_M_A() -> Array:
    M_A = np.diag([579.9, 4196.0, 18312.0, 2143.0, 36435.0, 7287.0])
    for (i, j), value in {(2, 4): -48.5, (2, 6): -485.3, (3, 5): 2749.8, (4, 6): 72.9}.items():
        M_A[i - 1, j - 1] = value
        M_A[j - 1, i - 1] = value
    return M_A


@dataclass(frozen=True)
class VehicleParameters:
    """Vehicle parameters of plant.md section 2 (default: NPS AUV II in Fossen form).

    Attributes
    ----------
    m : float [kg]
    W, B : float [N]
        Weight and buoyancy.
    r_g, r_b : (3,) ndarray [m]
        Centre of gravity and of buoyancy in {b}, relative to CO.
    I_o : (3, 3) ndarray [kg m^2]
        Inertia tensor about CO.
    M_A : (6, 6) ndarray [kg | kg m | kg m^2]
        Added mass (symmetric).
    D_0, D_U, D_Q : (6,) ndarray
        Damping: D(nu_r) = diag(D_0) + |u_r| diag(D_U) + diag(D_Q * |nu_r|).
    munk : bool
        Keep the Munk pairs of C_A.
    h_max : float [s]
        Largest RK4 sub-step.
    """

    m: float = 5443.4
    W: float = 53400.0
    B: float = 53400.0
    r_g: Array = field(default_factory=lambda: np.array([0.0, 0.0, 0.061]))
    r_b: Array = field(default_factory=lambda: np.zeros(3))
    I_o: Array = field(default_factory=_default_I_o)
    M_A: Array = field(default_factory=_default_M_A)
    D_U: Array = field(default_factory=lambda: np.array([0, 1440, 4319, 4448, 27498, 6470.0]))
    D_Q: Array = field(default_factory=lambda: np.array([55.4, 720, 864, 0, 4019, 3349.0]))
    D_0: Array = field(default_factory=lambda: np.array([0, 288, 864, 890, 5500, 1294.0]))
    munk: bool = False
    h_max: float = 0.01

    def with_(self, **changes: object) -> VehicleParameters:
        """Return a copy with some fields replaced (arrays are copied as float arrays)."""
        fixed = {k: (np.array(v, dtype=float) if isinstance(v, (list, tuple, np.ndarray)) else v)
                 for k, v in changes.items()}
        return replace(self, **fixed)

    def fmi_values(self) -> dict[str, float | bool]:
        """Values of every vehicle parameter under its FMI name (plant.md section 3).

        Returns
        -------
        dict
            ``{"m": ..., "r_g.x": ..., "I_o[1,2]": ..., "M_A[3,5]": ..., "D_0[2]": ...,
            "munk": bool, "h_max": ...}``; indices are 1-based.
        """
        values: dict[str, float | bool] = {"m": self.m, "W": self.W, "B": self.B}
        for k, axis in enumerate("xyz"):
            values[f"r_g.{axis}"] = float(self.r_g[k])
            values[f"r_b.{axis}"] = float(self.r_b[k])
        for i in range(3):
            for j in range(3):
                values[f"I_o[{i + 1},{j + 1}]"] = float(self.I_o[i, j])
        for i in range(6):
            for j in range(6):
                values[f"M_A[{i + 1},{j + 1}]"] = float(self.M_A[i, j])
        for i in range(6):
            values[f"D_0[{i + 1}]"] = float(self.D_0[i])
            values[f"D_U[{i + 1}]"] = float(self.D_U[i])
            values[f"D_Q[{i + 1}]"] = float(self.D_Q[i])
        values["munk"] = bool(self.munk)
        values["h_max"] = float(self.h_max)
        return values


# ----------------------------------------------------------------------------- kinetics


def S(a: Array) -> Array:
    """Skew-symmetric cross-product matrix, S(a) b = a x b; a : (3,) -> (3, 3)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def M_RB(p: VehicleParameters) -> Array:
    """Rigid-body mass matrix about CO, (6, 6) [kg | kg m | kg m^2]."""
    Sg = S(p.r_g)
    M = np.zeros((6, 6))
    M[:3, :3] = p.m * np.eye(3)
    M[:3, 3:] = -p.m * Sg
    M[3:, :3] = p.m * Sg
    M[3:, 3:] = p.I_o
    return M


def M_total(p: VehicleParameters) -> Array:
    """M = M_RB + M_A, (6, 6)."""
    return M_RB(p) + p.M_A


def C_RB_matrix(p: VehicleParameters, nu: Array) -> Array:
    """Fossen's linear-velocity-independent C_RB(nu), (6, 6); nu : (6,) [m/s, rad/s]."""
    nu2 = nu[3:]
    S2 = S(nu2)
    Sg = S(p.r_g)
    C = np.empty((6, 6))
    C[:3, :3] = p.m * S2
    C[:3, 3:] = -p.m * S2 @ Sg
    C[3:, :3] = p.m * Sg @ S2
    C[3:, 3:] = -S(p.I_o @ nu2)
    return C


def C_A_matrix(p: VehicleParameters, nu_r: Array, munk: bool | None = None) -> Array:
    """Kirchhoff-form added-mass Coriolis matrix C_A(nu_r), (6, 6).

    Parameters
    ----------
    nu_r : (6,) ndarray [m/s, rad/s]
        Velocity relative to the water.
    munk : bool, optional
        Keep the Munk pairs; default ``p.munk``. When false the symmetric pairs
        (1,5), (3,5), (1,6), (2,6) (1-based, and their mirrors) are set to 0.
    """
    A = p.M_A
    a = A[:3, :3] @ nu_r[:3] + A[:3, 3:] @ nu_r[3:]
    b = A[3:, :3] @ nu_r[:3] + A[3:, 3:] @ nu_r[3:]
    Sa = S(a)
    C = np.zeros((6, 6))
    C[:3, 3:] = -Sa
    C[3:, :3] = -Sa
    C[3:, 3:] = -S(b)
    if not (p.munk if munk is None else munk):
        for i, j in MUNK_PAIRS_1BASED:
            C[i - 1, j - 1] = 0.0
            C[j - 1, i - 1] = 0.0
    return C


def D_matrix(p: VehicleParameters, nu_r: Array) -> Array:
    """Damping D(nu_r) = diag(D_0) + |u_r| diag(D_U) + diag(D_Q * |nu_r|), (6, 6)."""
    return np.diag(p.D_0 + abs(nu_r[0]) * p.D_U + p.D_Q * np.abs(nu_r))


def g_vector(p: VehicleParameters, phi: float, theta: float) -> Array:
    """Restoring forces g(eta), (6,) [N, N m] (Fossen 2021, eq. 4.6, as in plant.md)."""
    W, B = p.W, p.B
    xg, yg, zg = p.r_g
    xb, yb, zb = p.r_b
    sph, cph = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    return np.array([
        (W - B) * sth,
        -(W - B) * cth * sph,
        -(W - B) * cth * cph,
        -(yg * W - yb * B) * cth * cph + (zg * W - zb * B) * cth * sph,
        (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cph,
        -(xg * W - xb * B) * cth * sph - (yg * W - yb * B) * sth,
    ])


# ----------------------------------------------------------------------------- kinematics


def R_from_q(q: Array) -> Array:
    """Rotation matrix {b} -> {n} of a (not necessarily unit) quaternion [w, x, y, z], (3, 3)."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def q_from_euler(phi: float, theta: float, psi: float) -> Array:
    """Unit quaternion of R = Rz(psi) Ry(theta) Rx(phi), [w, x, y, z]."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return np.array([
        cy * cp * cr + sy * sp * sr,
        cy * cp * sr - sy * sp * cr,
        cy * sp * cr + sy * cp * sr,
        sy * cp * cr - cy * sp * sr,
    ])


def R_from_euler(phi: float, theta: float, psi: float) -> Array:
    """R = Rz(psi) Ry(theta) Rx(phi), built from the elementary rotations, (3, 3)."""
    c, s = math.cos, math.sin
    Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def euler_from_R(R: Array, psi_prev: float) -> tuple[float, float, float]:
    """ZYX Euler angles of R with psi unwrapped to the branch nearest ``psi_prev`` [rad]."""
    theta = math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2]))
    phi = math.atan2(R[2, 1], R[2, 2])
    psi_raw = math.atan2(R[1, 0], R[0, 0])
    psi = psi_prev + math.remainder(psi_raw - psi_prev, 2.0 * math.pi)
    return phi, theta, psi


def q_dot(q: Array, omega: Array) -> Array:
    """Quaternion rate 0.5 q (x) [0, omega] (omega in {b}), (4,)."""
    w, x, y, z = q
    p, qq, r = omega
    return 0.5 * np.array([
        -x * p - y * qq - z * r,
        w * p + y * r - z * qq,
        w * qq + z * p - x * r,
        w * r + x * qq - y * p,
    ])


# ----------------------------------------------------------------------------- the model


@dataclass(frozen=True)
class Inputs:
    """Inputs held over one communication step.

    Attributes
    ----------
    tau : (6,) ndarray [N, N, N, N m, N m, N m]
    current_speed : float [m/s]
    current_direction : float [rad]
        Direction the water flows towards, clockwise from north.
    """

    tau: Array
    current_speed: float = 0.0
    current_direction: float = 0.0

    @property
    def v_c_n(self) -> Array:
        """Current velocity in {n}, (3,) [m/s]."""
        return self.current_speed * np.array(
            [math.cos(self.current_direction), math.sin(self.current_direction), 0.0])


class Plant:
    """Right-hand side of the plant for fixed parameters.

    Parameters
    ----------
    p : VehicleParameters
    """

    def __init__(self, p: VehicleParameters):
        self.p = p
        self.M = M_total(p)
        self.M_inv = np.linalg.inv(self.M)

    def nu_dot(self, R: Array, nu: Array, u: Inputs) -> Array:
        """Solve the kinetics for nu_dot, (6,) [m/s^2, rad/s^2]; R : (3, 3) {b} -> {n}."""
        p = self.p
        v_c_b = R.T @ u.v_c_n
        nu_c = np.concatenate([v_c_b, np.zeros(3)])
        nu_c_dot = np.concatenate([-S(nu[3:]) @ v_c_b, np.zeros(3)])
        nu_r = nu - nu_c
        theta = math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2]))
        phi = math.atan2(R[2, 1], R[2, 2])
        rhs = (u.tau - C_RB_matrix(p, nu) @ nu - C_A_matrix(p, nu_r) @ nu_r
               - D_matrix(p, nu_r) @ nu_r - g_vector(p, phi, theta) + p.M_A @ nu_c_dot)
        return self.M_inv @ rhs

    def x_dot(self, x: Array, u: Inputs) -> Array:
        """State derivative of x = [p, q, nu], (13,)."""
        q = x[3:7]
        nu = x[7:]
        R = R_from_q(q)
        return np.concatenate([R @ nu[:3], q_dot(q, nu[3:]), self.nu_dot(R, nu, u)])


def initial_state(eta0: Sequence[float], nu0: Sequence[float]) -> Array:
    """State x0 = [p, q, nu] of the initial eta0 (6,) and nu0 (6,)."""
    eta0 = np.asarray(eta0, dtype=float)
    return np.concatenate([eta0[:3], q_from_euler(*eta0[3:]), np.asarray(nu0, dtype=float)])


@dataclass
class Trajectory:
    """Samples at the communication points t_0 ... t_N.

    Attributes
    ----------
    t : (N+1,) ndarray [s]
    eta : (N+1, 6) ndarray [m, rad] (psi continuous)
    nu : (N+1, 6) ndarray [m/s, rad/s]
    nu_dot : (N, 6) ndarray
        nu_dot of the end state of step k with the inputs of step k (k = 0 ... N-1).
    x : (N+1, 13) ndarray
        The integrator's state.
    """

    t: Array
    eta: Array
    nu: Array
    nu_dot: Array
    x: Array


def _eta_of(x: Array, psi_prev: float) -> Array:
    phi, theta, psi = euler_from_R(R_from_q(x[3:7]), psi_prev)
    return np.array([x[0], x[1], x[2], phi, theta, psi])


def _simulate(plant: Plant, eta0: Sequence[float], nu0: Sequence[float],
              steps: Sequence[tuple[float, Inputs]], advance, t0: float = 0.0) -> Trajectory:
    x = initial_state(eta0, nu0)
    n = len(steps)
    t = np.empty(n + 1)
    eta = np.empty((n + 1, 6))
    xs = np.empty((n + 1, 13))
    nud = np.empty((n, 6))
    t[0] = t0
    eta[0] = np.asarray(eta0, dtype=float)
    xs[0] = x
    for k, (h, u) in enumerate(steps):
        x = advance(x, h, u)
        t[k + 1] = t[k] + h
        eta[k + 1] = _eta_of(x, eta[k, 5])
        xs[k + 1] = x
        nud[k] = plant.nu_dot(R_from_q(x[3:7]), x[7:], u)
    return Trajectory(t=t, eta=eta, nu=xs[:, 7:].copy(), nu_dot=nud, x=xs)


def simulate_ivp(p: VehicleParameters, eta0: Sequence[float], nu0: Sequence[float],
                 steps: Sequence[tuple[float, Inputs]], rtol: float = 1e-10,
                 atol: float = 1e-12) -> Trajectory:
    """Integrate with scipy ``solve_ivp`` (DOP853) over each communication step, inputs held.

    Parameters
    ----------
    p : VehicleParameters
    eta0, nu0 : (6,) array_like
        Initial state [m, rad] and [m/s, rad/s].
    steps : sequence of (h [s], Inputs)
        Communication steps in order.
    rtol, atol : float
        Tolerances of ``solve_ivp``.
    """
    plant = Plant(p)

    def advance(x: Array, h: float, u: Inputs) -> Array:
        sol = solve_ivp(lambda _t, y: plant.x_dot(y, u), (0.0, h), x, method="DOP853",
                        rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        return sol.y[:, -1]

    return _simulate(plant, eta0, nu0, steps, advance)


def n_substeps(h: float, h_max: float) -> int:
    """Sub-step count of plant.md section 1: max(1, ceil((h / h_max)(1 - 1e-12)))."""
    return max(1, math.ceil((h / h_max) * (1.0 - 1e-12)))


def simulate_rk4(p: VehicleParameters, eta0: Sequence[float], nu0: Sequence[float],
                 steps: Sequence[tuple[float, Inputs]], h_max: float | None = None,
                 n_override: int | None = None) -> Trajectory:
    """Classic RK4 with n equal sub-steps per communication step, quaternion renormalized.

    Parameters
    ----------
    h_max : float, optional [s]
        Largest sub-step (default ``p.h_max``).
    n_override : int, optional
        Force this number of sub-steps per communication step.
    """
    plant = Plant(p)
    hm = p.h_max if h_max is None else h_max

    def advance(x: Array, h: float, u: Inputs) -> Array:
        n = n_override or n_substeps(h, hm)
        dt = h / n
        for _ in range(n):
            k1 = plant.x_dot(x, u)
            k2 = plant.x_dot(x + 0.5 * dt * k1, u)
            k3 = plant.x_dot(x + 0.5 * dt * k2, u)
            k4 = plant.x_dot(x + dt * k3, u)
            x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            x[3:7] /= np.linalg.norm(x[3:7])
        return x

    return _simulate(plant, eta0, nu0, steps, advance)
