"""The FMU (RK4, h_max = 0.01 s) against the independent reference of ``reference_model.py``.

The reference integrates the same equations with scipy's DOP853 at rtol 1e-10 (its own error on
these runs is ~3e-9, measured against rtol 1e-13). An RK4 plant with 0.01 s sub-steps cannot match
that exactly: its discretization error is measured in the same test by running the reference's own
RK4 (same sub-step rule) against the DOP853 solution, and the FMU must stay within twice that error
(plus 1e-8 for DOP853 itself) in every component, and within 1e-8 of the reference's RK4.
A wrong term shows up orders of magnitude above these bounds: on the "changed" case the
reference with the Munk pairs off is 20 m away after 60 s, with W = B 10 m, with D_Q[1] 1 %
larger 1.2 cm, with the current direction 0.01 rad off 13 cm (bound: ~2e-6 m).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmi_harness import ETA0, NU0, run_open_loop
from reference_model import Inputs, VehicleParameters, simulate_ivp, simulate_rk4


def random_schedule(seed: int, h: float, duration: float, hold: float,
                    tau_mean: np.ndarray, tau_std: np.ndarray):
    """Piecewise-constant random tau (changes every ``hold`` s) and a slowly turning current.

    The current is the paper's model scaled up in rate: 0.26 + 0.05 sin(0.05 t) m/s towards
    50 + 10 sin(0.05 t) degrees, sampled at the start of each communication step.
    """
    rng = np.random.default_rng(seed)
    n = round(duration / h)
    every = max(1, round(hold / h))
    steps = []
    tau = tau_mean
    for k in range(n):
        if k % every == 0:
            tau = tau_mean + tau_std * rng.standard_normal(6)
        t = k * h
        speed = 0.26 + 0.05 * math.sin(0.05 * t)
        direction = math.radians(50.0 + 10.0 * math.sin(0.05 * t))
        steps.append((h, tau.copy(), speed, direction))
    return steps


def fmu_run(make_slave, params: VehicleParameters, eta0, nu0, steps, name: str):
    slave = make_slave(name)
    values = dict(params.fmi_values())
    values.update(dict(zip(ETA0, eta0, strict=True)))
    values.update(dict(zip(NU0, nu0, strict=True)))
    slave.initialize(values)
    return run_open_loop(slave, steps)


def perturbed_vehicle(seed: int = 3) -> VehicleParameters:
    """Every parameter of the default vehicle changed (zeros made non-zero), M_A and I_o symmetric.

    A value reference wired to the wrong parameter, or a parameter read but not used, shows up
    in the agreement with this vehicle even where the default value is 0.
    """
    rng = np.random.default_rng(seed)
    p = VehicleParameters()

    def f(shape):
        return 1.0 + 0.1 * rng.uniform(-1.0, 1.0, shape)

    I_o = p.I_o * f((3, 3))
    I_o = 0.5 * (I_o + I_o.T)
    I_o[0, 2] = I_o[2, 0] = 40.0
    scale = np.sqrt(np.outer(np.diag(p.M_A), np.diag(p.M_A)))
    M_A = p.M_A * f((6, 6)) + np.where(p.M_A == 0.0, 0.02 * scale * rng.uniform(-1, 1, (6, 6)), 0)
    M_A = 0.5 * (M_A + M_A.T)
    return p.with_(
        m=p.m * f(()), W=53700.0, B=53400.0 * f(()), r_g=[0.03, -0.02, 0.061],
        r_b=[0.01, 0.005, -0.01], I_o=I_o, M_A=M_A, D_0=p.D_0 * f(6) + [3, 0, 0, 0, 0, 0],
        D_U=p.D_U * f(6) + [5, 0, 0, 0, 0, 0], D_Q=p.D_Q * f(6) + [0, 0, 0, 10, 0, 0],
        munk=True, h_max=0.008)


CASES = {
    # Munk pairs on, 300 N heavy, CG offset in x and y; starts at psi = 3 rad and turns
    # about three times, so psi passes +pi and accumulates.
    "changed": dict(
        params=VehicleParameters().with_(munk=True, W=53700.0, r_g=[0.03, -0.02, 0.061]),
        h=0.1, eta0=[0.0, 0.0, 5.0, 0.0, 0.0, 3.0], nu0=[1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        tau_mean=np.array([350.0, 0.0, 0.0, 0.0, 0.0, 2200.0]),
        tau_std=np.array([150.0, 200.0, 200.0, 100.0, 300.0, 500.0]), seed=7),
    # Every parameter off its default (and h_max = 0.008 s: 13 sub-steps of 0.1 / 13 s).
    "perturbed": dict(
        params=perturbed_vehicle(), duration=30.0,
        h=0.1, eta0=[0.0, 0.0, 5.0, 0.1, 0.0, 2.5], nu0=[1.0, 0.0, 0.0, 0.0, 0.0, 0.1],
        tau_mean=np.array([350.0, 0.0, 0.0, 0.0, 0.0, 2200.0]),
        tau_std=np.array([150.0, 200.0, 200.0, 100.0, 300.0, 500.0]), seed=5),
    # The default vehicle; yaw to port from psi = -3 rad, passing -pi.
    "default": dict(
        params=VehicleParameters(),
        h=0.05, eta0=[10.0, -5.0, 2.0, 0.05, -0.05, -3.0], nu0=[1.5, 0.0, 0.0, 0.0, 0.0, 0.0],
        tau_mean=np.array([200.0, 0.0, 0.0, 0.0, 0.0, -1500.0]),
        tau_std=np.array([100.0, 150.0, 150.0, 80.0, 250.0, 400.0]), seed=11),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_fmu_agrees_with_reference(make_slave, case):
    c = CASES[case]
    steps = random_schedule(c["seed"], c["h"], c.get("duration", 60.0), 2.0, c["tau_mean"],
                            c["tau_std"])
    ref_steps = [(h, Inputs(np.asarray(tau), s, d)) for h, tau, s, d in steps]

    exact = simulate_ivp(c["params"], c["eta0"], c["nu0"], ref_steps)
    rk4 = simulate_rk4(c["params"], c["eta0"], c["nu0"], ref_steps)
    fmu = fmu_run(make_slave, c["params"], c["eta0"], c["nu0"], steps, f"agree_{case}")

    # The run covers what it claims: psi passes +-pi, the current is felt, motion is 6-DOF.
    psi = exact.eta[:, 5]
    assert psi.max() > math.pi or psi.min() < -math.pi
    assert abs(psi[-1] - psi[0]) > 2.0 * math.pi
    np.testing.assert_array_equal(fmu["t"], exact.t)

    # psi out of the FMU is continuous (no 2 pi jumps between communication points).
    assert np.abs(np.diff(fmu["eta"][:, 5])).max() < 0.5

    rk4_err = {k: np.abs(getattr(rk4, k) - getattr(exact, k)).max(axis=0)
               for k in ("eta", "nu", "nu_dot")}
    fmu_err = {k: np.abs(fmu[k] - getattr(exact, k)).max(axis=0) for k in ("eta", "nu", "nu_dot")}
    fmu_vs_rk4 = {k: np.abs(fmu[k] - getattr(rk4, k)).max(axis=0) for k in ("eta", "nu", "nu_dot")}
    for k in ("eta", "nu", "nu_dot"):
        print(f"[{case}] {k}: FMU-exact {fmu_err[k].max():.3e}  RK4ref-exact "
              f"{rk4_err[k].max():.3e}  FMU-RK4ref {fmu_vs_rk4[k].max():.3e}")
        bound = 2.0 * rk4_err[k] + 1e-8
        assert np.all(fmu_err[k] <= bound), (
            f"{k}: FMU deviates from the reference by {fmu_err[k]} > bound {bound}")
        # The FMU and the reference's RK4 run the same scheme (classic RK4, same sub-steps,
        # renormalized quaternion): what separates them is rounding (seen: <= 3e-14) and the
        # freedom of evaluating R at the non-unit stage quaternions (~h^3 w^2, < 1e-9 here).
        assert fmu_vs_rk4[k].max() <= 1e-8, f"{k}: FMU vs reference RK4 {fmu_vs_rk4[k]}"
    # RK4 at 0.01 s is itself well below a micrometre/microradian level over 60 s here, so the
    # bound above is tight in absolute terms too.
    assert max(e.max() for e in rk4_err.values()) < 1e-5
