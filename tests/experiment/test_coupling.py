"""``coupling = "jacobi"``: the plant gets the previous sample's tau, as in libcosim's loop.

Checked against a construction that does not use the switch: a Gauss-Seidel run of a controller
that hands out its previous tau (0 first) moves the vehicle exactly as the Jacobi run does. The
FMUs under Jacobi coupling record the Python Jacobi run bit for bit; the default coupling is the
old order.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.run import build_controller, run_scenario
from cosim.scenario import ModelsSpec, load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "results" / "scenarios"


class OneStepLate:
    """A controller whose tau is its inner controller's of the previous call (0 at the first)."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.held = np.zeros(6)

    def reset(self) -> None:
        self.inner.reset()
        self.held = np.zeros(6)

    def step(self, t, eta, nu, eta_d, eta_d_dot, eta_d_ddot):
        out, self.held = self.held, self.inner.step(t, eta, nu, eta_d, eta_d_dot,
                                                    eta_d_ddot).copy()
        return out

    def diagnostics(self):
        return self.inner.diagnostics()

    def max_step(self, M):
        return self.inner.max_step(M)


def test_jacobi_is_gauss_seidel_with_tau_one_step_late():
    s = load_scenario(SCENARIOS / "triangle_adaptive.toml", duration=60.0)
    jacobi = run_scenario(s.replace(coupling="jacobi"))
    late = run_scenario(s, controller=OneStepLate(build_controller(s.controller)))
    gauss = run_scenario(s)
    assert jacobi.status == late.status == gauss.status == "completed"
    state = "/auv/state"
    assert np.array_equal(jacobi.data.signals[state], late.data.signals[state])
    assert not np.array_equal(jacobi.data.signals[state], gauss.data.signals[state])
    # the recording keeps the controller's own output of each sample: tau_k, not tau_(k-1)
    tau = [f"tau_{n}" for n in "XYZKMN"]
    jac_tau = np.column_stack([jacobi.data.column("/auv/control", n) for n in tau])
    late_tau = np.column_stack([late.data.column("/auv/control", n) for n in tau])
    assert np.array_equal(jac_tau[:-1], late_tau[1:])
    assert np.all(late_tau[0] == 0.0)
    # one step of delay is a small change of the answer
    assert abs(jacobi.metrics.rms_m / gauss.metrics.rms_m - 1) < 0.01


def test_jacobi_with_the_fmus_is_the_python_jacobi_run():
    s = load_scenario(SCENARIOS / "rectangle_adaptive.toml", duration=40.0).replace(
        coupling="jacobi")
    python = run_scenario(s)
    fmus = run_scenario(s.replace(models=ModelsSpec(controller="fmu", mission="fmu")))
    for topic, values in python.data.signals.items():
        assert np.array_equal(values, fmus.data.signals[topic], equal_nan=True), topic


def test_replay_verify_re_drives_a_jacobi_recording(tmp_path):
    from cosim.recording import read_run
    from cosim.verify import verify_run

    s = load_scenario(SCENARIOS / "comb_adaptive.toml", duration=20.0).replace(coupling="jacobi")
    res = run_scenario(s, out=tmp_path / "jacobi.mcap")
    back = read_run(tmp_path / "jacobi.mcap")
    assert back.metadata["run"]["coupling"] == "jacobi"
    v = verify_run(back)
    assert v.n_steps == s.n_steps and v.max_deviation == 0.0, v
    assert res.status == "completed"
