"""The FMI 2.0 CS API of the plant through fmpy's FMU2Slave: FMU state, instances, step sizes.

Each test asserts behaviour that plant.md section 1 and 3 promise: state get/set and
(de)serialization replay bit-identically, instances are independent, the sub-step rule
n = max(1, ceil((h / h_max)(1 - 1e-12))), time after a step is t_c + h, outputs at t0 are eta0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmi_harness import (
    ERROR,
    ETA,
    ETA0,
    NU,
    NU0,
    NU_DOT,
    OK,
    TAU,
    run_open_loop,
)
from reference_model import (
    Inputs,
    Plant,
    R_from_euler,
    VehicleParameters,
    n_substeps,
    simulate_rk4,
)

CHANGED = VehicleParameters().with_(munk=True, W=53700.0, r_g=[0.03, -0.02, 0.061])
ETA_START = [1.5, -2.25, 3.1, 0.3, -0.4, 5.0]
NU_START = [1.2, 0.1, -0.05, 0.02, -0.03, 0.04]


def init_values(params=CHANGED, eta0=ETA_START, nu0=NU_START):
    values = dict(params.fmi_values())
    values.update(zip(ETA0, eta0, strict=True))
    values.update(zip(NU0, nu0, strict=True))
    return values


def schedule(seed: int, n: int, h: float = 0.05):
    rng = np.random.default_rng(seed)
    steps = []
    for k in range(n):
        tau = np.array([300, 200, 200, 100, 300, 1500]) * rng.standard_normal(6)
        steps.append((h, tau, 0.3 + 0.1 * math.sin(0.1 * k), 0.8 + 0.2 * math.cos(0.1 * k)))
    return steps


def continue_from(slave, steps, t0):
    return run_open_loop(slave, steps, t0=t0)


def test_get_set_state_replays_bit_identically(make_slave):
    slave = make_slave("state_a")
    slave.initialize(init_values())
    steps = schedule(1, 60)
    first = run_open_loop(slave, steps[:20])
    t20 = first["t"][-1]
    status, state = slave.get_state()
    assert status == OK
    blob = slave.serialize(state)
    second = continue_from(slave, steps[20:], t20)
    # Replay from the in-memory state.
    assert slave.set_state(state) == OK
    assert np.array_equal(slave.outputs(), np.concatenate(
        [first["eta"][-1], first["nu"][-1], first["nu_dot"][-1]]))
    replay = continue_from(slave, steps[20:], t20)
    for key in ("eta", "nu", "nu_dot"):
        assert np.array_equal(replay[key], second[key]), key
    # Replay from the serialized blob, in the same instance...
    status, restored = slave.deserialize(blob)
    assert status == OK
    assert slave.set_state(restored) == OK
    assert slave.serialize(restored) == blob
    replay2 = continue_from(slave, steps[20:], t20)
    for key in ("eta", "nu", "nu_dot"):
        assert np.array_equal(replay2[key], second[key]), key
    # ... and in another instance that had been initialized with other parameters.
    other = make_slave("state_b")
    other.initialize(init_values(params=VehicleParameters(), eta0=[0.0] * 6, nu0=[0.0] * 6))
    assert other.restore(blob) == OK
    assert other.last_successful_time() == (OK, t20)
    replay3 = continue_from(other, steps[20:], t20)
    for key in ("eta", "nu", "nu_dot"):
        assert np.array_equal(replay3[key], second[key]), key
    assert slave.free_state(state) == OK
    assert slave.free_state(restored) == OK


def test_get_state_into_an_existing_state_overwrites_it(make_slave):
    slave = make_slave("state_reuse")
    slave.initialize(init_values())
    status, state = slave.get_state()
    assert status == OK
    before = slave.serialize(state)
    run_open_loop(slave, schedule(2, 5))
    now = slave.outputs()
    assert slave.get_state(state)[0] == OK
    assert slave.serialize(state) != before
    run_open_loop(slave, schedule(3, 5), t0=0.25)
    assert slave.set_state(state) == OK
    assert np.array_equal(slave.outputs(), now)
    assert slave.free_state(state) == OK


def corrupted_blobs(blob: bytes, guid: str) -> dict[str, tuple[bytes, str]]:
    """Corruptions of a serialized state and the word the refusal must contain."""
    out = {}
    flipped_last = bytearray(blob)
    flipped_last[-1] ^= 0x5A
    out["payload byte"] = (bytes(flipped_last), "checksum")
    flipped_first = bytearray(blob)
    flipped_first[0] ^= 0xFF
    out["magic"] = (bytes(flipped_first), "magic")
    out["truncated"] = (blob[: len(blob) // 2], "size")
    out["empty"] = (b"", "size")
    at = blob.find(guid.encode())
    if at >= 0:
        g = bytearray(blob)
        g[at + 1] = ord("0") if g[at + 1] != ord("0") else ord("1")
        out["guid"] = (bytes(g), "guid")
    return out


def test_corrupt_serialized_state_is_refused_and_changes_nothing(make_slave, model_description):
    slave = make_slave("corrupt")
    slave.initialize(init_values())
    run_open_loop(slave, schedule(4, 10))
    blob = slave.snapshot()
    # Move on so that a wrongly accepted blob would be visible.
    run_open_loop(slave, schedule(5, 4), t0=0.5)
    here = slave.snapshot()
    outputs = slave.outputs()
    cases = corrupted_blobs(blob, model_description.guid)
    assert "guid" in cases, "the serialized state should carry the GUID (plant.md section 4)"
    for label, (bad, word) in cases.items():
        n = len(slave.log)
        status, _state = slave.deserialize(bad)
        assert status == ERROR, f"{label}: status {status}"
        messages = slave.messages_since(n)
        assert messages, f"{label}: no log message"
        assert any(word in m.lower() for m in messages), f"{label}: {messages}"
        assert slave.snapshot() == here, f"{label}: the instance changed"
        assert np.array_equal(slave.outputs(), outputs)
    # The genuine blob still works afterwards.
    assert slave.restore(blob) == OK
    assert slave.last_successful_time() == (OK, pytest.approx(0.5, abs=1e-12))


def test_two_instances_are_independent(make_slave):
    steps_a, steps_b = schedule(6, 40), schedule(7, 40)
    values_a = init_values()
    values_b = init_values(params=VehicleParameters(), eta0=[0, 0, 1, 0, 0, -1],
                           nu0=[0.5] + [0] * 5)
    a, b = make_slave("inter_a"), make_slave("inter_b")
    a.initialize(values_a)
    b.initialize(values_b)
    ya, yb = [a.outputs()], [b.outputs()]
    t = 0.0
    for (h, tau_a, sa, da), (_, tau_b, sb, db) in zip(steps_a, steps_b, strict=True):
        assert a.set_inputs(tau_a, sa, da) == OK
        assert b.set_inputs(tau_b, sb, db) == OK
        assert b.do_step(t, h) == OK  # B first, then A: order must not matter
        assert a.do_step(t, h) == OK
        t += h
        ya.append(a.outputs())
        yb.append(b.outputs())
    alone_a = make_slave("alone_a")
    alone_a.initialize(values_a)
    ra = run_open_loop(alone_a, steps_a)
    alone_b = make_slave("alone_b")
    alone_b.initialize(values_b)
    rb = run_open_loop(alone_b, steps_b)
    for got, ref in ((np.array(ya), ra), (np.array(yb), rb)):
        assert np.array_equal(got[:, :6], ref["eta"])
        assert np.array_equal(got[:, 6:12], ref["nu"])
        assert np.array_equal(got[1:, 12:], ref["nu_dot"])
    assert not np.allclose(ra["eta"][-1], rb["eta"][-1])


def test_variable_step_sizes_equal_the_fine_run_at_the_same_end_times(make_slave):
    # Blocks of one communication step each, inputs held per block; every h is a multiple of
    # h_max = 0.01, so each block is n sub-steps of exactly 0.01 s (0.07 / 7 == 0.01 in IEEE).
    rng = np.random.default_rng(8)
    sizes = [0.01, 0.03, 0.07, 0.02, 0.1, 0.05, 0.04, 0.09, 0.06, 0.08, 0.07, 0.01]
    blocks = [(h, np.array([400, 300, 300, 100, 400, 2000]) * rng.standard_normal(6),
               0.4, 1.0 + 0.1 * k) for k, h in enumerate(sizes)]
    mixed = make_slave("mixed")
    mixed.initialize(init_values())
    t = 0.0
    ends, y_mixed = [], []
    for h, tau, s, d in blocks:
        assert mixed.set_inputs(tau, s, d) == OK
        assert mixed.do_step(t, h) == OK
        assert mixed.last_successful_time() == (OK, t + h)  # exactly t_c + h
        t = t + h
        ends.append(t)
        y_mixed.append(mixed.outputs()[:12])
    fine = make_slave("fine")
    fine.initialize(init_values())
    t = 0.0
    y_fine = []
    for h, tau, s, d in blocks:
        assert fine.set_inputs(tau, s, d) == OK
        for _ in range(round(h / 0.01)):
            assert fine.do_step(t, 0.01) == OK
            t += 0.01
        y_fine.append(fine.outputs()[:12])
    assert abs(t - ends[-1]) < 1e-12
    np.testing.assert_allclose(np.array(y_mixed), np.array(y_fine), rtol=1e-15, atol=1e-15)


def test_substep_count_rule_07_over_001_is_seven(make_slave):
    # A violent state so that 7 and 8 sub-steps differ visibly (checked with the reference).
    values = init_values(nu0=[2.0, 0.8, -0.5, 0.6, -0.4, 0.7])
    tau = [3000.0, -2500.0, 2000.0, 800.0, -3000.0, 5000.0]
    p = CHANGED
    ref_in = [(0.07, Inputs(np.array(tau), 0.5, 0.3))]
    seven = simulate_rk4(p, ETA_START, values_nu0(values), ref_in, n_override=7)
    eight = simulate_rk4(p, ETA_START, values_nu0(values), ref_in, n_override=8)
    assert np.abs(seven.nu[-1] - eight.nu[-1]).max() > 1e-11  # the test can tell them apart

    one = make_slave("one_07")
    one.initialize(values)
    assert one.set_inputs(tau, 0.5, 0.3) == OK
    assert one.do_step(0.0, 0.07) == OK
    assert one.last_successful_time() == (OK, 0.07)
    y_one = one.outputs()
    many = make_slave("seven_001")
    many.initialize(values)
    assert many.set_inputs(tau, 0.5, 0.3) == OK
    t = 0.0
    for _ in range(7):
        assert many.do_step(t, 0.01) == OK
        t += 0.01
    np.testing.assert_allclose(y_one, many.outputs(), rtol=1e-15, atol=1e-15)
    # And it is the 7-sub-step RK4 solution of the equations, not the 8-sub-step one.
    d7 = np.abs(y_one[6:12] - seven.nu[-1]).max()
    d8 = np.abs(y_one[6:12] - eight.nu[-1]).max()
    assert d7 < d8


def values_nu0(values):
    return [values[n] for n in NU0]


def test_outputs_at_t0_equal_eta0_exactly_and_nu_dot_in_initialization_mode(make_slave):
    slave = make_slave("t0")
    assert slave.instantiate()
    assert slave.setup(start=10.0) == OK
    assert slave.enter_init() == OK
    values = init_values()
    assert slave.set(values) == OK
    tau = [250.0, -120.0, 80.0, 30.0, -200.0, 400.0]
    assert slave.set_inputs(tau, 0.4, 2.0) == OK
    p = CHANGED
    plant = Plant(p)
    expected_nu_dot = plant.nu_dot(R_from_euler(*ETA_START[3:]), np.array(NU_START),
                                   Inputs(np.array(tau), 0.4, 2.0))
    in_init = slave.outputs()
    assert np.array_equal(in_init[:6], ETA_START)  # exactly, psi = 5 rad not wrapped
    assert np.array_equal(in_init[6:12], NU_START)
    np.testing.assert_allclose(in_init[12:], expected_nu_dot, rtol=1e-12,
                               atol=1e-12 * np.abs(expected_nu_dot).max())
    # nu_dot follows the inputs while in Initialization Mode.
    tau2 = [0.0] * 6
    assert slave.set_inputs(tau2, 0.0, 0.0) == OK
    expected2 = plant.nu_dot(R_from_euler(*ETA_START[3:]), np.array(NU_START),
                             Inputs(np.zeros(6)))
    np.testing.assert_allclose(slave.get_real(NU_DOT), expected2, rtol=1e-12,
                               atol=1e-12 * np.abs(expected2).max())
    assert slave.exit_init() == OK
    after = slave.outputs()
    assert np.array_equal(after[:12], in_init[:12])
    assert slave.last_successful_time() == (OK, 10.0)
    # After a short step psi stays on the branch of eta0.psi = 5 rad.
    assert slave.do_step(10.0, 0.01) == OK
    assert abs(slave.get_real(["eta.psi"])[0] - 5.0) < 0.01


def test_nu_dot_is_of_the_end_state_and_setreal_does_not_recompute_it(make_slave):
    slave = make_slave("nudot")
    slave.initialize(init_values())
    tau = np.array([500.0, -300.0, 100.0, 50.0, -400.0, 1200.0])
    assert slave.set_inputs(tau, 0.3, 0.7) == OK
    assert slave.do_step(0.0, 0.1) == OK
    y = slave.outputs()
    plant = Plant(CHANGED)
    expected = plant.nu_dot(R_from_euler(*y[3:6]), y[6:12], Inputs(tau, 0.3, 0.7))
    np.testing.assert_allclose(y[12:], expected, rtol=1e-10,
                               atol=1e-10 * np.abs(expected).max())
    assert slave.set_inputs(-tau, 0.0, 0.0) == OK
    assert np.array_equal(slave.get_real(NU_DOT), y[12:])
    assert np.array_equal(slave.get_real(ETA + NU), y[:12])


def test_status_queries_and_inputs_read_back(make_slave):
    slave = make_slave("status")
    slave.initialize(init_values())
    assert slave.terminated() == (OK, False)
    assert slave.set_inputs([1, 2, 3, 4, 5, 6], 0.25, -0.5) == OK
    assert np.array_equal(slave.get_real(TAU + ["current.speed", "current.direction"]),
                          [1, 2, 3, 4, 5, 6, 0.25, -0.5])
    t = 0.0
    for h in (0.05, 0.013, 0.1):
        assert slave.do_step(t, h) == OK
        t += h
        assert slave.last_successful_time() == (OK, t)
    assert slave.terminate() == OK
    assert slave.terminated()[0] == OK


def test_reset_gives_a_fresh_instance(make_slave):
    steps = schedule(9, 20)
    slave = make_slave("reset")
    slave.initialize(init_values())
    first = run_open_loop(slave, steps)
    assert slave.reset() == OK
    slave.initialize(init_values())
    assert np.array_equal(slave.outputs()[:12], np.r_[ETA_START, NU_START])
    again = run_open_loop(slave, steps)
    for key in ("eta", "nu", "nu_dot"):
        assert np.array_equal(first[key], again[key])


def test_steps_that_are_no_multiple_of_h_max_follow_the_substep_rule(make_slave):
    # h / h_max = 2.5, 1.3, 3.33, 0.5, 7.000000000000001 -> n = 3, 2, 4, 1, 7; and with
    # h_max = 0.02: 0.07 / 0.02 = 3.5 -> 4. The FMU must be the RK4 solution with these n
    # (to rounding), visibly different from n + 1.
    rng = np.random.default_rng(12)
    sizes = [0.025, 0.013, 0.0333, 0.005, 0.07]
    for h_max in (0.01, 0.02):
        p = CHANGED.with_(h_max=h_max)
        steps = [(h, np.array([400, 300, 300, 100, 400, 2000]) * rng.standard_normal(6), 0.4, 1.0)
                 for h in sizes]
        slave = make_slave(f"nonmultiple_{h_max}")
        slave.initialize(init_values(params=p, nu0=[2.0, 0.8, -0.5, 0.6, -0.4, 0.7]))
        fmu = run_open_loop(slave, steps)
        ref_steps = [(h, Inputs(tau, s, d)) for h, tau, s, d in steps]
        nu0 = [2.0, 0.8, -0.5, 0.6, -0.4, 0.7]
        ref = simulate_rk4(p, ETA_START, nu0, ref_steps)
        np.testing.assert_allclose(fmu["nu"], ref.nu, rtol=0, atol=1e-13)
        np.testing.assert_allclose(fmu["eta"], ref.eta, rtol=0, atol=1e-13)
        for k, (h, u) in enumerate(ref_steps):
            n = n_substeps(h, h_max)
            other = simulate_rk4(p, ref.eta[k], ref.nu[k], [(h, u)], n_override=n + 1)
            assert np.abs(other.nu[-1] - fmu["nu"][k + 1]).max() > 1e2 * np.abs(
                ref.nu[k + 1] - fmu["nu"][k + 1]).max()


def test_psi_is_unwrapped_after_every_substep(make_slave):
    # Spinning at ~1 rad/s with one 5 s communication step: psi moves by more than pi within
    # the step, so only an unwrap after every sub-step gives the accumulated angle.
    p = VehicleParameters()
    eta0, nu0 = [0.0, 0.0, 3.0, 0.0, 0.0, 0.5], [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    tau = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 12000.0])
    slave = make_slave("spin")
    slave.initialize(init_values(params=p, eta0=eta0, nu0=nu0))
    fmu = run_open_loop(slave, [(5.0, tau, 0.0, 0.0)])
    # Reference: the same 500 RK4 sub-steps, sampled (and unwrapped) every 0.01 s.
    ref = simulate_rk4(p, eta0, nu0, [(0.01, Inputs(tau))] * 500)
    assert ref.eta[-1, 5] - eta0[5] > 1.5 * math.pi
    assert abs(fmu["eta"][-1, 5] - ref.eta[-1, 5]) < 1e-9
    np.testing.assert_allclose(fmu["nu"][-1], ref.nu[-1], rtol=0, atol=1e-9)


def test_works_without_memory_callbacks(make_slave):
    # canNotUseMemoryManagementFunctions="true": NULL allocateMemory/freeMemory must be fine,
    # including FMU states and their serialization.
    slave = make_slave("no_memory_callbacks", memory_callbacks=False)
    slave.initialize(init_values())
    steps = schedule(13, 10)
    run_open_loop(slave, steps[:5])
    blob = slave.snapshot()
    tail = run_open_loop(slave, steps[5:], t0=0.25)
    assert slave.restore(blob) == OK
    again = run_open_loop(slave, steps[5:], t0=0.25)
    assert np.array_equal(tail["eta"], again["eta"])
