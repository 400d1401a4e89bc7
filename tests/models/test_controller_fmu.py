"""AUVController.fmu and AUVController-fmi3.fmu against the Python controllers, through fmpy.

- Driven with the same inputs and times as ``AdaptiveFNNController`` / ``PDController`` (random
  inputs that grow the rule base to its cap of 500 with the projection active; every option set
  away from its default; PD; learning off), every output equals the Python step's bit for bit.
- Replaying a recorded closed-loop run (eta, nu and the reference of each sample) gives the
  recorded tau, parts and rule count bit for bit.
- The FMU state with 500 rules: get/set and serialize/deserialize (also into a second instance)
  continue bit for bit; a corrupted or cut blob is refused.
- Bad input: a non-finite input, |theta| at 90 deg, a communication point that does not come
  after the previous one, a bad parameter: refused with a log line naming it, the instance
  unchanged (its serialized state, and the next step equal to an untouched twin's).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmi_harness import ERROR, OK
from model_harness import (
    CONTROLLER_INPUTS,
    CONTROLLER_INTEGERS,
    CONTROLLER_REALS,
    controller_parameters,
    python_row,
    start,
)

from controllers import AdaptiveFNNController, PDController

SCENARIOS = Path(__file__).resolve().parents[2] / "results" / "scenarios"

#: option sets: every option away from its default, the tanh term and the eta inputs with them
CUSTOM = dict(
    lam=[0.1, 0.2, 0.15, 0.3, 0.25, 0.12],
    K_d=np.array([[2e4, 1e3, 0, 0, 0, 0], [1e3, 3e4, 0, 0, 0, 500.0], [0, 0, 2.5e4, 0, 0, 0],
                  [0, 0, 0, 3e5, 0, 0], [0, 0, 0, 0, 2e5, 0], [0, 500.0, 0, 0, 0, 4e5]]),
    gamma_w=1e4, sigma=0.2, k_e=50.0, k_md=0.1, max_rules=60,
    F_max=[2e3, 2e3, 2e3, 1e3, 4e3, 4e3], M=[3e4, 3e4, 3e4, 2e4, 5e4, 5e4], rho=1000.0,
    delta=0.1, robust="tanh", inputs="eta",
    input_scale=[0.4] * 6 + [2.5, 1.0, 1.0, 0.4, 0.4, 0.4] * 2
    + [900.0, 900.0, 90.0, 0.4, 0.4, 3.0],
    initial_capacity=3,
)
CASES = {
    "adaptive": ("adaptive", {}),
    "custom": ("adaptive", CUSTOM),
    "learning_off": ("adaptive", {"gamma_w": 0.0}),
    "pd": ("pd", {"lam": 0.2, "K_d": [1e4, 2e4, 3e4, 1e5, 2e5, 3e5]}),
}


def python_controller(kind: str, options: dict) -> AdaptiveFNNController | PDController:
    return PDController(**options) if kind == "pd" else AdaptiveFNNController(**options)


def random_inputs(rng: np.random.Generator) -> np.ndarray:
    """30 inputs (eta, nu, eta_d, eta_d_dot, eta_d_ddot) in the range a run visits and beyond."""
    scale = np.tile([2.0, 2.0, 2.0, 0.3, 0.3, 0.3], 5)
    x = rng.uniform(-1.0, 1.0, 30) * scale
    x[12:18] = x[0:6] + 0.3 * x[12:18]  # eta_d near eta
    x[24:30] *= 0.1
    return x


def drive(model, ctrl, inputs: np.ndarray, times: np.ndarray, h_next: np.ndarray) -> int:
    """Step the FMU and the Python controller through the same inputs; return the steps compared.

    Fails at the first output that differs in any bit.
    """
    block = model.block(CONTROLLER_INPUTS, CONTROLLER_REALS)
    for k, (t, x) in enumerate(zip(times, inputs, strict=True)):
        ctrl.step(t, x[0:6], x[6:12], x[12:18], x[18:24], x[24:30])
        block.set(x)
        assert model.do_step(t, h_next[k]) == OK, model.messages_since(0)
        reals, ints = python_row(ctrl.diagnostics())
        got = block.get()
        if not np.array_equal(got, reals):
            bad = np.flatnonzero(got != reals)
            names = [CONTROLLER_REALS[i] for i in bad]
            pytest.fail(f"step {k} (t = {t}): {names} differ: FMU {got[bad]}, Python {reals[bad]}")
        assert model.get_integer(CONTROLLER_INTEGERS) == ints, f"step {k}"
    return len(times)


@pytest.mark.parametrize("case", list(CASES))
def test_same_bits_as_the_python_controller(make, version, case):
    kind, options = CASES[case]
    model = make("controller", version)
    assert start(model, controller_parameters(kind, **options)) == OK, model.messages_since(0)
    ctrl = python_controller(kind, options)
    rng = np.random.default_rng(7)
    n = 1500
    # uneven communication steps: the weight law's dt is the time between two steps
    h = rng.choice([0.01, 0.005, 0.02, 0.0125], size=n)
    times = np.concatenate([[0.0], np.cumsum(h[:-1])])
    drive(model, ctrl, np.array([random_inputs(rng) for _ in range(n)]), times, h)
    if case == "adaptive":
        assert ctrl.n_rules == 500  # grown to the cap
    if case == "custom":
        assert ctrl.n_rules == 60
    if kind == "pd" or case == "learning_off":
        assert ctrl.n_rules == 0


def test_outputs_are_zero_until_the_first_step_and_do_not_follow_the_inputs(make, version):
    model = make("controller", version)
    assert start(model) == OK
    assert np.all(model.get_real(CONTROLLER_REALS) == 0.0)
    rng = np.random.default_rng(1)
    x = random_inputs(rng)
    model.set_real(CONTROLLER_INPUTS, x)
    assert np.all(model.get_real(CONTROLLER_REALS) == 0.0)  # no direct feedthrough
    assert model.do_step(0.0, 0.01) == OK
    after = model.get_real(CONTROLLER_REALS)
    model.set_real(CONTROLLER_INPUTS, random_inputs(rng))
    assert np.array_equal(model.get_real(CONTROLLER_REALS), after)  # held until the next step
    assert model.get_integer(["n_rules", "rules_added"]) == [1, 1]


@pytest.mark.slow
def test_replay_of_a_recorded_run_gives_its_control(make, version):
    from cosim.run import run_scenario
    from cosim.scenario import load_scenario

    scenario = load_scenario(SCENARIOS / "triangle_adaptive.toml")
    result = run_scenario(scenario, duration=300.0)  # two corners: 6 rules
    assert result.status == "completed"
    d = result.data
    names = [("/auv/state", n) for n in ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w",
                                         "p", "q", "r")]
    names += [("/auv/reference", f"{n}_d{suffix}") for suffix in ("", "_dot", "_ddot")
              for n in ("x", "y", "z", "phi", "theta", "psi")]
    inputs = np.column_stack([d.column(topic, field) for topic, field in names])
    control = np.column_stack([d.column("/auv/control", f"{part}_{n}")
                               for part in ("tau", "tau_pd", "f_hat", "alpha")
                               for n in ("X", "Y", "Z", "K", "M", "N")])
    rules = d.column("/controller/fnn", "n_rules")
    h = scenario.h
    model = make("controller", version)
    assert start(model, controller_parameters(scenario.controller.kind,
                                              **dict(scenario.controller.options))) == OK
    block = model.block(CONTROLLER_INPUTS, CONTROLLER_REALS[:24])
    for k in range(len(inputs)):
        block.set(inputs[k])
        assert model.do_step(k * h, h) == OK, model.messages_since(0)
        got = block.get()
        assert np.array_equal(got, control[k]), (k, np.flatnonzero(got != control[k]))
        assert model.get_integer(["n_rules"])[0] == rules[k], k
    assert rules[-1] >= 5  # the run learned


def grown(model, n_steps: int = 700, seed: int = 3) -> tuple[np.random.Generator, float]:
    """Step the default controller with random inputs (to its cap of 500 rules by default)."""
    assert start(model) == OK
    rng = np.random.default_rng(seed)
    for k in range(n_steps):
        model.set_real(CONTROLLER_INPUTS, random_inputs(rng))
        assert model.do_step(k * 0.01, 0.01) == OK
    assert model.get_integer(["n_rules"]) == [min(n_steps, 500)]  # random inputs: a rule a step
    return rng, n_steps * 0.01


def continue_run(model, rng: np.random.Generator, t0: float, n: int = 200) -> np.ndarray:
    rows = []
    for k in range(n):
        model.set_real(CONTROLLER_INPUTS, random_inputs(rng))
        assert model.do_step(t0 + k * 0.01, 0.01) == OK
        rows.append(np.concatenate([model.get_real(CONTROLLER_REALS),
                                    model.get_integer(CONTROLLER_INTEGERS)]))
    return np.array(rows)


def test_state_with_500_rules_continues_bit_for_bit(make, version):
    model = make("controller", version, "a")
    rng, t = grown(model)
    status, state = model.get_state()
    assert status == OK
    blob = model.serialize(state)
    assert 500 * 216 < len(blob) < 500 * 216 + 4000  # the rule base is in it
    seed_state = rng.bit_generator.state
    first = continue_run(model, rng, t)
    # the same instance, set back
    assert model.set_state(state) == OK
    rng.bit_generator.state = seed_state
    assert np.array_equal(continue_run(model, rng, t), first)
    # another instance, from the bytes
    other = make("controller", version, "b")
    assert start(other) == OK
    assert other.restore(blob) == OK, other.messages_since(0)
    rng.bit_generator.state = seed_state
    assert np.array_equal(continue_run(other, rng, t), first)
    model.free_state(state)


def test_corrupt_states_are_refused(make, version):
    model = make("controller", version)
    grown(model, n_steps=60)
    before = model.snapshot()
    blob = model.snapshot()
    for where in (0, 20, len(blob) // 2, len(blob) - 9, len(blob) - 1):
        bad = bytearray(blob)
        bad[where] ^= 0x5A
        n = len(model.log)
        status, _ = model.deserialize(bytes(bad))
        assert status == ERROR, where
        assert any("check failed" in m for m in model.messages_since(n)), model.messages_since(n)
    for size in (len(blob) - 1, len(blob) - 216, 100):
        assert model.deserialize(blob[:size])[0] == ERROR
    assert model.snapshot() == before


def twin_step(make, version, setup_steps, x, t, h):
    """Outputs of a fresh instance after the same steps and one more (the untouched twin)."""
    twin = make("controller", version, "twin")
    assert start(twin) == OK
    for tk, xk in setup_steps:
        twin.set_real(CONTROLLER_INPUTS, xk)
        assert twin.do_step(tk, 0.01) == OK
    twin.set_real(CONTROLLER_INPUTS, x)
    assert twin.do_step(t, h) == OK
    return twin.get_real(CONTROLLER_REALS)


def test_bad_inputs_are_refused_and_change_nothing(make, version):
    model = make("controller", version)
    assert start(model) == OK
    rng = np.random.default_rng(5)
    steps = [(k * 0.01, random_inputs(rng)) for k in range(30)]
    for tk, xk in steps:
        model.set_real(CONTROLLER_INPUTS, xk)
        assert model.do_step(tk, 0.01) == OK
    x = random_inputs(rng)
    model.set_real(CONTROLLER_INPUTS, x)
    before = model.snapshot()

    def refused(call, *names):
        n = len(model.log)
        assert call() == ERROR
        text = " ".join(model.messages_since(n))
        for name in names:
            assert name in text, text
        assert model.snapshot() == before

    refused(lambda: model.set_real(["nu.w"], [math.nan]), "nu.w", "not finite")
    refused(lambda: model.set_real(["eta_d.x", "eta.psi"], [1.0, math.inf]), "eta.psi")
    assert model.set_real(["eta.theta"], [math.pi / 2]) == OK  # accepted: it is finite
    at_90 = model.snapshot()
    n = len(model.log)
    assert model.do_step(0.3, 0.01) == ERROR
    assert "eta.theta" in " ".join(model.messages_since(n))
    assert "singularity" in " ".join(model.messages_since(n))
    assert model.snapshot() == at_90
    model.set_real(CONTROLLER_INPUTS, x)
    assert model.snapshot() == before
    refused(lambda: model.do_step(0.2, 0.01), "currentCommunicationPoint")  # in the past
    refused(lambda: model.set_real(["tau.X"], [1.0]), "tau.X")  # an output
    refused(lambda: model.set_real(["gamma_w"], [5.0]), "gamma_w")  # fixed after initialization
    refused(lambda: model.set_string(["kind"], [None]), "kind")
    # the step after the refusals is the untouched twin's
    assert model.do_step(0.3, 0.01) == OK
    twin = twin_step(make, version, steps, x, 0.3, 0.01)
    assert np.array_equal(model.get_real(CONTROLLER_REALS), twin)


def test_a_point_before_the_previous_step_is_refused(make, version):
    # a step of 1e-12 s ends within the core's time tolerance (1e-9 s) of points before it: the
    # controller itself refuses a point that does not come after the previous one
    model = make("controller", version)
    assert start(model) == OK
    model.set_real(CONTROLLER_INPUTS, random_inputs(np.random.default_rng(2)))
    assert model.do_step(0.0, 1e-12) == OK
    before = model.snapshot()
    n = len(model.log)
    assert model.do_step(-5e-10, 0.01) == ERROR
    assert "does not come after the previous step" in " ".join(model.messages_since(n))
    assert model.snapshot() == before


@pytest.mark.parametrize("values, names", [
    ({"sigma": -1.0}, ["sigma", "> 0"]),
    ({"kind": "adaptve"}, ["kind", "adaptve", "adaptive, pd"]),
    ({"robust": "sign"}, ["robust", "boundary, tanh"]),
    ({"inputs": "all"}, ["inputs", "body, eta"]),
    ({"K_d[1,2]": 5.0}, ["K_d[1,2]", "K_d[2,1]", "symmetric"]),
    ({"K_d[1,1]": -1.0}, ["K_d", "positive definite"]),
    ({"lam[4]": 0.0}, ["lam[4]"]),
    ({"F_max[2]": -3.0}, ["F_max[2]"]),
    ({"M[6]": -1.0}, ["M[6]"]),
    ({"input_scale[22]": 1.0}, ["input_scale[22]", "20 inputs"]),
    ({"max_rules": -1}, ["max_rules", ">= 0"]),
    ({"max_rules": 2000000000}, ["max_rules", "GiB"]),
    ({"initial_capacity": 0}, ["initial_capacity"]),
    ({"kind": "pd", "gamma_w": 500.0}, ["gamma_w", "kind = pd"]),
])
def test_bad_parameters_are_refused_by_name(make, version, values, names):
    model = make("controller", version)
    n = len(model.log)
    assert start(model, values) == ERROR
    text = " ".join(model.messages_since(n))
    assert "invalid parameter" in text, text
    for name in names:
        assert name in text, text
    # still in Initialization Mode, nothing applied: put the defaults back and go on
    defaults = {v.name: v.start for v in model.md.modelVariables if v.name in values}
    assert model.set({k: (str(v) if model.kind[k] == "String" else
                          int(v) if model.kind[k] in ("Integer", "Int32") else float(v))
                      for k, v in defaults.items()}) == OK
    assert model.exit_init() == OK


def test_parameters_read_back(make, version):
    model = make("controller", version, "a")
    assert start(model) == OK
    assert model.get_string(["kind", "robust", "inputs"]) == ["adaptive", "boundary", "body"]
    assert model.get_integer(["max_rules", "initial_capacity"]) == [500, 64]
    other = make("controller", version, "b")
    assert start(other, {"kind": "pd", "lam[2]": 0.5}) == OK
    assert other.get_string(["kind"]) == ["pd"]
    assert other.get_real(["lam[2]"])[0] == 0.5
