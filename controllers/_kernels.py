"""Scalar numba kernels of the controllers' per-step path (compiled on demand: controllers.jit).

Why numba: a plain-numpy step spends most of its time in numpy's per-call overhead (building
J, J^-1 and J_dot from scalars alone costs ~18 us, against ~0.07 us of real work per rule), so
the whole step (kinematics, references, robust term, FNN forward pass, weight law with
projection) is fused into one compiled call. numba's cache stores the machine code next to
this file (``__pycache__``), so the JIT cost (a few seconds) is paid once per installation;
``fastmath`` stays off so results equal the numpy reference path (tested to ~1e-12).

Layout of the ``out`` buffer filled by :func:`adaptive_front` (all (6,) blocks)::

    out[0:6] s, out[6:12] b, out[12:18] tau_PD, out[18:24] alpha, out[24:30] f_hat,
    out[30:36] tau, out[36:42] ||w_k||, out[42:48] nu_r, out[48:54] nu_r_dot

The adaptive controller's buffer continues with x_bar at ``out[X_BAR:]``.

Status codes returned by the kernels: 0 ok, 1 a rule should be added (nothing updated yet),
2 a non-finite input, 3 |theta| beyond the kinematic limit.

The compiled loop of the co-simulation master calls a controller's *loop step* kernel
(:func:`pd_loop_step`, :func:`adaptive_loop_step`; the protocol is in
``controllers/README.md``) once per ordinary step::

    status = loop_step(t, eta, nu, eta_d, eta_d_dot, eta_d_ddot, args, ctrl_row, fnn_row, s)

``args`` is what the controller's ``kernel_args()`` gave; on an ordinary step (status OK)
the kernel fills the control and learning rows (:mod:`controllers.protocol`) and ``s`` and
updates its step state ``kstate`` (the KS_* slots); any other status changes nothing the
controller keeps, and the master runs that step in Python. A loop step kernel runs compiled
only (it calls the entry kernels, whose interpreted calls are timed).
"""

from __future__ import annotations

import math

import numpy as np

from controllers import protocol as R
from controllers.jit import entry_kernel, kernel

OUT_LEN = 54
S, B, TAU_PD, ALPHA, F_HAT, TAU, W_NORMS, NU_R, NU_R_DOT = (0, 6, 12, 18, 24, 30, 36, 42, 48)
OK, GROW, NONFINITE, SINGULAR = R.STEP_OK, 1, 2, 3
COS_THETA_MIN = 1e-6
INPUT_BODY, INPUT_ETA = 0, 1
ROBUST_BOUNDARY, ROBUST_TANH = 0, 1
#: x_bar follows the fixed blocks of ``out`` in the adaptive controller's buffer.
X_BAR = OUT_LEN
#: Offsets in the packed parameter vector P of :func:`adaptive_step`.
P_LAM, P_KD, P_MK, P_RHO, P_DELTA, P_KE, P_KMD2, P_SCALE = 0, 6, 42, 48, 49, 50, 51, 52
FLAG_TANH, FLAG_ETA, FLAG_GROW = 1, 2, 4
#: Slots of a controller's step state ``kstate`` that the loop step kernels keep: a previous
#: step exists (1.0) or not (0.0), its time [s], its ||b||, its outputs projected and rules
#: added (the controller reads them back with ``sync_from_kernel``).
KS_HAS_PREV, KS_T_PREV, KS_B_NORM, KS_N_PROJ, KS_RULES_ADDED = 0, 1, 2, 3, 4
KSTATE_LEN = 5


@kernel
def _all_finite(a):
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    return True


@kernel
def growth_criteria(e_sq, d_min_sq, k_e, k_md_sq):
    """Return the two criteria of structure learning (controller.md §4): (error, distance).

    The error criterion is ||e|| > k_e, the distance criterion min_j ||x_bar - c_j|| > k_md,
    both compared squared (``e_sq`` = ||e||^2, ``d_min_sq`` the squared distance to the
    nearest centre, ``k_md_sq`` = k_md^2). A rule is added where both hold (and the rule
    cap allows); the adaptive controller's kernel and numpy path and the supervised
    :meth:`controllers.fnn.FNN.learn` all decide with this one function.
    """
    return e_sq > k_e * k_e, d_min_sq > k_md_sq


@kernel
def tracking_front(eta, nu, eta_d, eta_d_dot, eta_d_ddot, lam, Kd, out):
    """Kinematics, s, eta_r_dot, nu_r, nu_r_dot, b and tau_PD (controller.md sections 1-2).

    ``lam`` holds lambda (6,) and ``Kd`` the gain K_d flattened row-major (36,). Writes
    out[S], out[B], out[TAU_PD], out[NU_R], out[NU_R_DOT]; returns a status code.
    """
    if not (
        _all_finite(eta)
        and _all_finite(nu)
        and _all_finite(eta_d)
        and _all_finite(eta_d_dot)
        and _all_finite(eta_d_ddot)
    ):
        return NONFINITE
    phi, theta, psi = eta[3], eta[4], eta[5]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    if cth < COS_THETA_MIN:
        return SINGULAR
    tth = sth / cth
    # R = Rz Ry Rx (body -> NED)
    R = np.empty((3, 3))
    R[0, 0] = cpsi * cth
    R[0, 1] = -spsi * cphi + cpsi * sth * sphi
    R[0, 2] = spsi * sphi + cpsi * cphi * sth
    R[1, 0] = spsi * cth
    R[1, 1] = cpsi * cphi + sphi * sth * spsi
    R[1, 2] = -cpsi * sphi + sth * spsi * cphi
    R[2, 0] = -sth
    R[2, 1] = cth * sphi
    R[2, 2] = cth * cphi
    T = np.empty((3, 3))
    T[0, 0] = 1.0
    T[0, 1] = sphi * tth
    T[0, 2] = cphi * tth
    T[1, 0] = 0.0
    T[1, 1] = cphi
    T[1, 2] = -sphi
    T[2, 0] = 0.0
    T[2, 1] = sphi / cth
    T[2, 2] = cphi / cth
    Ti = np.empty((3, 3))
    Ti[0, 0] = 1.0
    Ti[0, 1] = 0.0
    Ti[0, 2] = -sth
    Ti[1, 0] = 0.0
    Ti[1, 1] = cphi
    Ti[1, 2] = cth * sphi
    Ti[2, 0] = 0.0
    Ti[2, 1] = -sphi
    Ti[2, 2] = cth * cphi
    # eta_dot = J nu
    eta_dot = np.empty(6)
    for i in range(3):
        a = 0.0
        c = 0.0
        for j in range(3):
            a += R[i, j] * nu[j]
            c += T[i, j] * nu[3 + j]
        eta_dot[i] = a
        eta_dot[3 + i] = c
    # s = eta_r_dot - eta_dot, eta_r_dot = eta_d_dot + lam*eta_tilde,
    # eta_r_ddot = eta_d_ddot + lam*(eta_d_dot - eta_dot)
    eta_r_dot = np.empty(6)
    eta_r_ddot = np.empty(6)
    for i in range(6):
        eta_r_dot[i] = eta_d_dot[i] + lam[i] * (eta_d[i] - eta[i])
        eta_r_ddot[i] = eta_d_ddot[i] + lam[i] * (eta_d_dot[i] - eta_dot[i])
        out[S + i] = eta_r_dot[i] - eta_dot[i]
    # nu_r = J^-1 eta_r_dot, b = J^-1 s
    for i in range(3):
        a = 0.0
        c = 0.0
        d = 0.0
        e = 0.0
        for j in range(3):
            a += R[j, i] * eta_r_dot[j]
            c += Ti[i, j] * eta_r_dot[3 + j]
            d += R[j, i] * out[S + j]
            e += Ti[i, j] * out[S + 3 + j]
        out[NU_R + i] = a
        out[NU_R + 3 + i] = c
        out[B + i] = d
        out[B + 3 + i] = e
    # J_dot nu_r: upper block R S(omega) nu_r1 with omega = nu_2 (omega = T^-1 Theta_dot = nu_2)
    p, q, r = nu[3], nu[4], nu[5]
    v0, v1, v2 = out[NU_R], out[NU_R + 1], out[NU_R + 2]
    sw0 = q * v2 - r * v1
    sw1 = r * v0 - p * v2
    sw2 = p * v1 - q * v0
    dphi, dth = eta_dot[3], eta_dot[4]
    sec2 = 1.0 / (cth * cth)
    Td01 = cphi * tth * dphi + sphi * sec2 * dth
    Td02 = -sphi * tth * dphi + cphi * sec2 * dth
    Td11 = -sphi * dphi
    Td12 = -cphi * dphi
    Td21 = cphi / cth * dphi + sphi * sth * sec2 * dth
    Td22 = -sphi / cth * dphi + cphi * sth * sec2 * dth
    w1, w2 = out[NU_R + 4], out[NU_R + 5]
    a_upper = np.empty(3)
    a_upper[0] = eta_r_ddot[0] - (R[0, 0] * sw0 + R[0, 1] * sw1 + R[0, 2] * sw2)
    a_upper[1] = eta_r_ddot[1] - (R[1, 0] * sw0 + R[1, 1] * sw1 + R[1, 2] * sw2)
    a_upper[2] = eta_r_ddot[2] - (R[2, 0] * sw0 + R[2, 1] * sw1 + R[2, 2] * sw2)
    a_lower = np.empty(3)
    a_lower[0] = eta_r_ddot[3] - (Td01 * w1 + Td02 * w2)
    a_lower[1] = eta_r_ddot[4] - (Td11 * w1 + Td12 * w2)
    a_lower[2] = eta_r_ddot[5] - (Td21 * w1 + Td22 * w2)
    # nu_r_dot = J^-1 (eta_r_ddot - J_dot nu_r)
    for i in range(3):
        a = 0.0
        c = 0.0
        for j in range(3):
            a += R[j, i] * a_upper[j]
            c += Ti[i, j] * a_lower[j]
        out[NU_R_DOT + i] = a
        out[NU_R_DOT + 3 + i] = c
    # tau_PD = J^T K_d s
    ks = np.empty(6)
    for i in range(6):
        a = 0.0
        for j in range(6):
            a += Kd[6 * i + j] * out[S + j]
        ks[i] = a
    for i in range(3):
        a = 0.0
        c = 0.0
        for j in range(3):
            a += R[j, i] * ks[j]
            c += T[j, i] * ks[3 + j]
        out[TAU_PD + i] = a
        out[TAU_PD + 3 + i] = c
    return OK


@kernel
def robust_term(out, rho, delta, mode):
    """Boundary-layer robust term alpha = rho b / max(||b||, delta) (or the tanh form)."""
    nb = 0.0
    for i in range(6):
        nb += out[B + i] * out[B + i]
    nb = math.sqrt(nb)
    if mode == ROBUST_BOUNDARY:
        g = rho / max(nb, delta)
    else:
        g = rho * math.tanh(nb / delta) / nb if nb > 0.0 else rho / delta
    for i in range(6):
        out[ALPHA + i] = g * out[B + i]
    return nb


@kernel
def scale_clip(xbar, scale):
    """x_bar = clip(x / x_max, -1, 1) in place."""
    for i in range(xbar.shape[0]):
        v = xbar[i] / scale[i]
        if v > 1.0:
            v = 1.0
        elif v < -1.0:
            v = -1.0
        xbar[i] = v


@kernel
def fnn_forward(xbar, C, inv_sig2, W, n, psi, f, isotropic):
    """Softmax-normalized firing psi (log-sum-exp) and f = W^T psi; returns min ||x_bar - c_j||^2.

    O(n * n_inputs + n * n_outputs). With n = 0, f = 0 and the distance is +inf. With
    ``isotropic`` only inv_sig2[j, 0] is read (one width per rule).
    """
    n_in = xbar.shape[0]
    n_out = f.shape[0]
    dmin2 = np.inf
    lmax = -np.inf
    for j in range(n):
        d2 = 0.0
        if isotropic:
            # four partial sums break the add-latency chain (the order differs from numpy's
            # pairwise sum only by roundoff)
            a0 = a1 = a2 = a3 = 0.0
            i = 0
            while i + 4 <= n_in:
                d0 = xbar[i] - C[j, i]
                d1 = xbar[i + 1] - C[j, i + 1]
                d2_ = xbar[i + 2] - C[j, i + 2]
                d3 = xbar[i + 3] - C[j, i + 3]
                a0 += d0 * d0
                a1 += d1 * d1
                a2 += d2_ * d2_
                a3 += d3 * d3
                i += 4
            while i < n_in:
                d0 = xbar[i] - C[j, i]
                a0 += d0 * d0
                i += 1
            d2 = (a0 + a1) + (a2 + a3)
            z = d2 * inv_sig2[j, 0]
        else:
            z = 0.0
            for i in range(n_in):
                dx = xbar[i] - C[j, i]
                dd = dx * dx
                d2 += dd
                z += dd * inv_sig2[j, i]
        if d2 < dmin2:
            dmin2 = d2
        psi[j] = -z
        if -z > lmax:
            lmax = -z
    for k in range(n_out):
        f[k] = 0.0
    if n == 0:
        return dmin2
    tot = 0.0
    for j in range(n):
        # a firing below exp(-200) = 1.4e-87 of the largest is set to 0: it changes f_hat by
        # less than 1e-87 relative and keeps subnormal numbers (slow microcode assists on x86)
        # out of the forward pass and the weight law
        dz = psi[j] - lmax
        e = math.exp(dz) if dz > -200.0 else 0.0
        psi[j] = e
        tot += e
        for k in range(n_out):
            f[k] += W[j, k] * e
    inv = 1.0 / tot
    for j in range(n):
        psi[j] *= inv
    for k in range(n_out):
        f[k] *= inv
    return dmin2


@kernel
def weight_update(W, n, psi, b, gain, Mk, wnorms):
    """Euler step of w_k += gain psi b_k, then radial projection onto ||w_k|| <= M_k (eq 30).

    Returns the number of outputs projected. ``wnorms`` receives ||w_k|| after the step.
    """
    n_out = W.shape[1]
    ss = np.zeros(n_out)
    gb = np.empty(n_out)
    for k in range(n_out):
        gb[k] = gain * b[k]
    for j in range(n):
        pj = psi[j]
        for k in range(n_out):
            w = W[j, k] + gb[k] * pj
            W[j, k] = w
            ss[k] += w * w
    nproj = 0
    for k in range(n_out):
        nrm = math.sqrt(ss[k])
        if nrm > Mk[k]:
            c = Mk[k] / nrm
            for j in range(n):
                W[j, k] *= c
            nrm = Mk[k]
            nproj += 1
        wnorms[k] = nrm
    return nproj


@entry_kernel
def adaptive_step(
    eta, nu, eta_d, eta_d_dot, eta_d_ddot, P, C, inv_sig2, W, psi, out, n, flags, gain
):
    """One adaptive step (controller.md section 3). Returns (status, ||b||, n_projected).

    ``P`` packs the parameters (see the P_* offsets), ``flags`` the modes (FLAG_*), ``out``
    ends with x_bar (from X_BAR). Status GROW means the growth criteria hold: nothing of the FNN
    was changed; the caller adds the rule at x_bar and calls :func:`adaptive_finish`.
    """
    status = tracking_front(
        eta, nu, eta_d, eta_d_dot, eta_d_ddot, P[P_LAM : P_LAM + 6], P[P_KD : P_KD + 36], out
    )
    if status != OK:
        return status, 0.0, 0
    nb = robust_term(out, P[P_RHO], P[P_DELTA], ROBUST_TANH if flags & FLAG_TANH else 0)
    xbar = out[X_BAR:]
    for i in range(6):
        xbar[i] = out[NU_R_DOT + i]
        xbar[6 + i] = out[NU_R + i]
        xbar[12 + i] = nu[i]
    if flags & FLAG_ETA:
        for i in range(5):
            xbar[18 + i] = eta[i]
        xbar[23] = math.atan2(math.sin(eta[5]), math.cos(eta[5]))
    else:
        xbar[18] = eta[3]
        xbar[19] = eta[4]
    scale_clip(xbar, P[P_SCALE:])
    dmin2 = fnn_forward(xbar, C, inv_sig2, W, n, psi, out[F_HAT : F_HAT + 6], True)
    if flags & FLAG_GROW:
        ee = 0.0
        for i in range(6):
            e = out[TAU_PD + i] + out[ALPHA + i]
            ee += e * e
        big_error, far = growth_criteria(ee, dmin2, P[P_KE], P[P_KMD2])
        if big_error and far:
            return GROW, nb, 0
    return OK, nb, adaptive_finish(P, C, inv_sig2, W, psi, out, n, gain, False)


@kernel
def adaptive_finish(P, C, inv_sig2, W, psi, out, n, gain, recompute):
    """Form tau = f_hat + tau_PD + alpha, then apply the weight law; return the projections."""
    if recompute:
        fnn_forward(out[X_BAR:], C, inv_sig2, W, n, psi, out[F_HAT : F_HAT + 6], True)
    for i in range(6):
        out[TAU + i] = out[F_HAT + i] + out[TAU_PD + i] + out[ALPHA + i]
    return weight_update(
        W, n, psi, out[B : B + 6], gain, P[P_MK : P_MK + 6], out[W_NORMS : W_NORMS + 6]
    )


@entry_kernel
def pd_step(eta, nu, eta_d, eta_d_dot, eta_d_ddot, lam, Kd, out):
    """PD baseline tau = J^T K_d s (controller.md section 2); fills out like adaptive_step."""
    status = tracking_front(eta, nu, eta_d, eta_d_dot, eta_d_ddot, lam, Kd, out)
    if status != OK:
        return status, 0.0
    nb = 0.0
    for i in range(6):
        nb += out[B + i] * out[B + i]
        out[TAU + i] = out[TAU_PD + i]
    return OK, math.sqrt(nb)


@kernel
def write_rows(out, n_rules, kstate, ctrl, fnn, s):
    """Fill the control and learning rows and ``s`` from ``out`` and the step state.

    The kernel twin of ``TrackingController.write_parts`` (numpy, the general loop); the
    compiled loop's recordings equal the general loop's byte for byte
    (tests/integration/test_compiled_loop.py), which guards the pair.
    """
    for c in range(6):
        ctrl[R.TAU + c] = out[TAU + c]
        ctrl[R.TAU_PD + c] = out[TAU_PD + c]
        ctrl[R.F_HAT + c] = out[F_HAT + c]
        ctrl[R.ALPHA + c] = out[ALPHA + c]
        fnn[R.W_NORMS + c] = out[W_NORMS + c]
        s[c] = out[S + c]
    fnn[R.N_RULES] = n_rules
    fnn[R.B_NORM] = kstate[KS_B_NORM]
    fnn[R.RULES_ADDED] = kstate[KS_RULES_ADDED]
    fnn[R.PROJECTION_ACTIVE] = kstate[KS_N_PROJ]


@kernel
def pd_loop_step(t, eta, nu, eta_d, eta_d_dot, eta_d_ddot, args, ctrl, fnn, s):
    """Run one PD step for the compiled loop (module docstring); args = (lam, Kd, out, kstate)."""
    lam, Kd, out, ks = args
    status, nb = pd_step(eta, nu, eta_d, eta_d_dot, eta_d_ddot, lam, Kd, out)
    if status != OK:
        return status
    ks[KS_HAS_PREV] = 1.0
    ks[KS_T_PREV] = t
    ks[KS_B_NORM] = nb
    write_rows(out, 0, ks, ctrl, fnn, s)
    return OK


@kernel
def adaptive_loop_step(t, eta, nu, eta_d, eta_d_dot, eta_d_ddot, args, ctrl, fnn, s):
    """Run one adaptive step for the compiled loop (the module docstring).

    ``args`` = (P, C, inv_sig2, W, psi, out, n_rules, flags, gamma_w, kstate), the arguments
    of :func:`adaptive_step` with the weight law's gain formed here from the step state. A
    step that would add a rule returns GROW untouched: the controller adds it in Python.
    """
    P, C, inv_sig2, W, psi, out, n, flags, gamma_w, ks = args
    dt = t - ks[KS_T_PREV] if ks[KS_HAS_PREV] != 0.0 else 0.0
    status, nb, n_proj = adaptive_step(
        eta, nu, eta_d, eta_d_dot, eta_d_ddot, P, C, inv_sig2, W, psi, out, n, flags,
        gamma_w * dt,
    )
    if status != OK:
        return status
    ks[KS_HAS_PREV] = 1.0
    ks[KS_T_PREV] = t
    ks[KS_B_NORM] = nb
    ks[KS_N_PROJ] = n_proj
    ks[KS_RULES_ADDED] = 0.0
    write_rows(out, n, ks, ctrl, fnn, s)
    return OK
