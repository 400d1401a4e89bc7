"""A small 6-DOF Fossen-form AUV plant for closed-loop tests of the controllers (no FMU).

M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta) + M_A nu_c_dot,
eta_dot = J(eta) nu (Euler angles), nu_r = nu - nu_c, with the default vehicle of
shared/design/plant.md (NPS AUV II, Munk pairs of C_A removed) and a horizontal current that is
constant over each step. Classic RK4, tau held over the step. Written independently of the
controllers (it does not import them), compiled with numba so the tests stay fast.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

KNOT = 1852.0 / 3600.0

m = 5443.4
W = B = 53400.0
r_g = np.array([0.0, 0.0, 0.061])
I_o = np.array([[2038.0, 13.58, 13.58], [13.58, 13587.0, 13.58], [13.58, 13.58, 13587.0]])
M_A = np.diag([579.9, 4196.0, 18312.0, 2143.0, 36435.0, 7287.0])
for (i, j), val in {(2, 4): -48.5, (2, 6): -485.3, (3, 5): 2749.8, (4, 6): 72.9}.items():
    M_A[i - 1, j - 1] = M_A[j - 1, i - 1] = val
D_U = np.array([0.0, 1440.0, 4319.0, 4448.0, 27498.0, 6470.0])
D_Q = np.array([55.4, 720.0, 864.0, 0.0, 4019.0, 3349.0])
D_0 = np.array([0.0, 288.0, 864.0, 890.0, 5500.0, 1294.0])


def _S(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


M_RB = np.zeros((6, 6))
M_RB[:3, :3] = m * np.eye(3)
M_RB[:3, 3:] = -m * _S(r_g)
M_RB[3:, :3] = m * _S(r_g)
M_RB[3:, 3:] = I_o
M = M_RB + M_A
M_inv = np.linalg.inv(M)
MUNK = np.zeros((6, 6))
for i, j in [(1, 5), (3, 5), (1, 6), (2, 6)]:
    MUNK[i - 1, j - 1] = MUNK[j - 1, i - 1] = 1.0
KEEP = 1.0 - MUNK


@njit(cache=True)
def _skew(a):
    out = np.zeros((3, 3))
    out[0, 1] = -a[2]
    out[0, 2] = a[1]
    out[1, 0] = a[2]
    out[1, 2] = -a[0]
    out[2, 0] = -a[1]
    out[2, 1] = a[0]
    return out


@njit(cache=True)
def _rhs(x, tau, vc_n, M_inv, M_A, I_o, r_g, D_0, D_U, D_Q, KEEP, m, W, B):
    eta = x[:6]
    nu = x[6:]
    phi, th, psi = eta[3], eta[4], eta[5]
    cf, sf, ct, st, cp, sp = (
        math.cos(phi),
        math.sin(phi),
        math.cos(th),
        math.sin(th),
        math.cos(psi),
        math.sin(psi),
    )
    R = np.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ]
    )
    T = np.array([[1.0, sf * st / ct, cf * st / ct], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])
    v1 = nu[:3].copy()
    w = nu[3:].copy()
    vc_b = np.ascontiguousarray(R.T) @ vc_n
    nu_r = nu.copy()
    nu_r[:3] -= vc_b
    # C_RB(nu) nu (linear-velocity-independent form)
    Sw = _skew(w)
    Sr = _skew(r_g)
    c_rb = np.zeros(6)
    c_rb[:3] = m * (Sw @ v1) - m * (Sw @ (Sr @ w))
    c_rb[3:] = m * (Sr @ (Sw @ v1)) - _skew(I_o @ w) @ w
    # C_A(nu_r) nu_r, Kirchhoff form without the Munk pairs
    a = np.zeros(3)
    b = np.zeros(3)
    for i in range(3):
        for j in range(3):
            a[i] += M_A[i, j] * nu_r[j] + M_A[i, 3 + j] * nu_r[3 + j]
            b[i] += M_A[3 + i, j] * nu_r[j] + M_A[3 + i, 3 + j] * nu_r[3 + j]
    CA = np.zeros((6, 6))
    Sa = _skew(a)
    CA[:3, 3:] = -Sa
    CA[3:, :3] = -Sa
    CA[3:, 3:] = -_skew(b)
    CA *= KEEP
    c_a = CA @ nu_r
    d = (D_0 + abs(nu_r[0]) * D_U + D_Q * np.abs(nu_r)) * nu_r
    g = np.zeros(6)
    zg = r_g[2]
    g[0] = (W - B) * st
    g[1] = -(W - B) * ct * sf
    g[2] = -(W - B) * ct * cf
    g[3] = zg * W * ct * sf - r_g[1] * W * ct * cf
    g[4] = zg * W * st + r_g[0] * W * ct * cf
    g[5] = -r_g[0] * W * ct * sf - r_g[1] * W * st
    nu_c_dot = np.zeros(6)
    nu_c_dot[:3] = -(Sw @ vc_b)
    f = tau - c_rb - c_a - d - g + M_A @ nu_c_dot
    dx = np.empty(12)
    dx[:3] = R @ v1
    dx[3:6] = T @ w
    dx[6:] = M_inv @ f
    return dx


@njit(cache=True)
def _rk4(x, tau, vc_n, h, M_inv, M_A, I_o, r_g, D_0, D_U, D_Q, KEEP, m, W, B):
    args = (M_inv, M_A, I_o, r_g, D_0, D_U, D_Q, KEEP, m, W, B)
    k1 = _rhs(x, tau, vc_n, *args)
    k2 = _rhs(x + 0.5 * h * k1, tau, vc_n, *args)
    k3 = _rhs(x + 0.5 * h * k2, tau, vc_n, *args)
    k4 = _rhs(x + h * k3, tau, vc_n, *args)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def paper_current(t: float) -> tuple[float, float]:
    """The paper's current: speed [m/s] and direction it flows towards [rad] at t [s]."""
    return (0.5 + 0.1 * math.sin(0.01 * t)) * KNOT, math.radians(50.0 + 10.0 * math.sin(0.01 * t))


def step(x: np.ndarray, tau: np.ndarray, t: float, h: float, current=paper_current) -> np.ndarray:
    """Advance the state x = (eta, nu) (12,) by h with tau held and the current at t."""
    Vc, beta = current(t)
    vc_n = np.array([Vc * math.cos(beta), Vc * math.sin(beta), 0.0])
    return _rk4(x, tau, vc_n, h, M_inv, M_A, I_o, r_g, D_0, D_U, D_Q, KEEP, m, W, B)


class TurnPath:
    """North leg, a rounded 90 deg turn to the east (radius R), then an east leg, at speed U.

    eta_d, eta_d_dot, eta_d_ddot analytic; heading = path tangent; constant depth z0.
    """

    def __init__(self, L1: float = 300.0, R: float = 50.0, U: float = 4 * KNOT, z0: float = 10.0):
        self.L1, self.R, self.U, self.z0 = L1, R, U, z0

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return eta_d, eta_d_dot, eta_d_ddot at time t [s]."""
        U, R, L1 = self.U, self.R, self.L1
        s = U * t
        arc = 0.5 * math.pi * R
        e = np.zeros(6)
        ed = np.zeros(6)
        edd = np.zeros(6)
        e[2] = self.z0
        if s <= L1:
            e[0], ed[0] = s, U
        elif s <= L1 + arc:
            a = (s - L1) / R
            e[0], e[1], e[5] = L1 + R * math.sin(a), R - R * math.cos(a), a
            ed[0], ed[1], ed[5] = U * math.cos(a), U * math.sin(a), U / R
            edd[0], edd[1] = -U * U / R * math.sin(a), U * U / R * math.cos(a)
        else:
            e[0], e[1], e[5] = L1 + R, R + (s - L1 - arc), 0.5 * math.pi
            ed[1] = U
        return e, ed, edd


def run_closed_loop(ctrl, duration: float, h: float = 0.01, path: TurnPath | None = None):
    """Simulate the plant under ``ctrl`` from the reference's start state.

    Returns
    -------
    t : (N,) ndarray
    pos_err : (N,) ndarray
        ||eta_d[:3] - eta[:3]|| [m] at each step.
    diags : list of dict
        ``ctrl.diagnostics()`` every 100 steps (with the step time under "t").
    """
    path = path or TurnPath()
    n = int(round(duration / h))
    e0, ed0, _ = path(0.0)
    x = np.zeros(12)
    x[:6] = e0
    x[6] = ed0[0]
    ts = np.arange(n) * h
    err = np.empty(n)
    diags = []
    ctrl.reset()
    for k in range(n):
        t = ts[k]
        ed, edd, eddd = path(t)
        tau = ctrl.step(t, x[:6].copy(), x[6:].copy(), ed, edd, eddd)
        err[k] = float(np.linalg.norm(ed[:3] - x[:3]))
        if k % 100 == 0:
            d = ctrl.diagnostics()
            d["t"] = t
            diags.append(d)
        x = step(x, tau, t, h)
        if not np.all(np.isfinite(x)):
            raise RuntimeError(f"test plant diverged at t = {t}")
    return ts, err, diags
