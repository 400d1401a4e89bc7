"""The reference model itself against the checks printed in plant.md section 2 and 5.

The FMU tests are only as good as this reference, so it is checked on its own (no FMU needed).
"""

from __future__ import annotations

import math

import numpy as np
from reference_model import (
    C_A_matrix,
    C_RB_matrix,
    Inputs,
    M_total,
    Plant,
    R_from_euler,
    R_from_q,
    S,
    VehicleParameters,
    euler_from_R,
    n_substeps,
    q_dot,
    q_from_euler,
    simulate_ivp,
)

P = VehicleParameters()


def test_mass_matrix_numbers_of_the_design_page():
    M = M_total(P)
    assert np.array_equal(M, M.T)
    eig = np.linalg.eigvalsh(M)
    assert 4.1e3 < eig[0] < 4.3e3 and 4.9e4 < eig[-1] < 5.1e4
    assert math.isclose(M[3, 3], 4181.0) and math.isclose(M[4, 4], 50022.0)
    bg = P.r_g[2] - P.r_b[2]
    assert math.isclose(2 * math.pi * math.sqrt(M[3, 3] / (P.W * bg)), 7.1, abs_tol=0.05)
    assert math.isclose(2 * math.pi * math.sqrt(M[4, 4] / (P.W * bg)), 24.6, abs_tol=0.05)


def test_cruise_thrust_is_235_newton():
    plant = Plant(P)
    nu = np.array([2.06, 0, 0, 0, 0, 0.0])
    nu_dot = plant.nu_dot(np.eye(3), nu, Inputs(np.array([235.0, 0, 0, 0, 0, 0])))
    assert abs(nu_dot[0]) < 1e-3 / 60  # under 1 mm/s per minute


def test_coriolis_matrices_do_no_work():
    rng = np.random.default_rng(0)
    p_munk = P.with_(munk=True, r_g=[0.03, -0.02, 0.061])
    for _ in range(20):
        nu = rng.normal(size=6)
        for C in (C_RB_matrix(p_munk, nu), C_A_matrix(p_munk, nu), C_A_matrix(P, nu)):
            assert abs(nu @ C @ nu) < 1e-10 * np.abs(C).max() * (nu @ nu)
        assert np.allclose(C_A_matrix(P, nu), -C_A_matrix(P, nu).T)


def test_munk_pairs_are_zeroed_by_default():
    nu = np.array([2.0, 0.3, 0.2, 0.1, 0.1, 0.1])
    off, on = C_A_matrix(P, nu), C_A_matrix(P.with_(munk=True), nu)
    for i, j in ((1, 5), (3, 5), (1, 6), (2, 6)):
        assert off[i - 1, j - 1] == 0.0 and off[j - 1, i - 1] == 0.0
        assert on[i - 1, j - 1] != 0.0
    assert np.count_nonzero(off != on) == 8


def test_attitude_conventions():
    rng = np.random.default_rng(1)
    for _ in range(20):
        e = rng.uniform([-3, -1.5, -3], [3, 1.5, 3])
        q = q_from_euler(*e)
        R = R_from_q(q)
        assert np.allclose(R, R_from_euler(*e), atol=1e-14)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-14)
        assert math.isclose(np.linalg.det(R), 1.0, abs_tol=1e-14)
        assert np.allclose(euler_from_R(R, e[2] + 2 * math.pi), e + [0, 0, 2 * math.pi])
        w = rng.normal(size=3)
        dt = 1e-7
        R_dot = (R_from_q(q + dt * q_dot(q, w)) - R_from_q(q - dt * q_dot(q, w))) / (2 * dt)
        assert np.allclose(R_dot, R @ S(w), atol=1e-7)


def test_substep_rule():
    assert n_substeps(0.07, 0.01) == 7
    assert n_substeps(0.1, 0.01) == 10
    assert n_substeps(0.025, 0.01) == 3
    assert n_substeps(0.001, 0.01) == 1


def test_neutral_level_vehicle_drifts_with_the_current():
    # Released with nu = nu_c, it feels no force and moves with the water (plant.md section 5).
    p = P.with_(r_g=[0.0, 0.0, 0.0])
    speed, direction = 0.5, math.radians(30)
    v_c = speed * np.array([math.cos(direction), math.sin(direction), 0])
    psi = 0.7
    nu0 = np.concatenate([R_from_euler(0, 0, psi).T @ v_c, np.zeros(3)])
    run = simulate_ivp(p, [0, 0, 1, 0, 0, psi], nu0,
                       [(0.5, Inputs(np.zeros(6), speed, direction))] * 4)
    assert np.allclose(run.nu, nu0, atol=1e-9)
    assert np.allclose(run.eta[-1, :3], [0, 0, 1] + 2.0 * v_c, atol=1e-8)
