"""The compiled closed loop gives the general loop's recordings, byte for byte.

Each case runs one scenario twice, ``compiled=False`` (every step in the Python loop) and
``compiled=True`` (ordinary steps in the kernel of :mod:`cosim.compiled_loop`), and compares
every message of the two MCAP files (topic, log and publish time, sequence, bytes), the
metadata records (including the run summary), the in-memory arrays and the outcome. The
cases reach each way a kernel call ends: blocks, progress pauses, steps handed to Python
(rules added, a refused input), the end of the run, a stop request, a failing FMU step and
a non-finite tau. The chunk boundaries of the two files may differ (they follow the wall
clock), which is why messages are compared rather than file bytes.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from pathlib import Path

import numpy as np
import pytest
from faulty_parts import NaNCurrentAfter
from mcap.reader import make_reader

from controllers import jit
from controllers.adaptive import AdaptiveFNNController
from controllers.pd import PDController
from cosim import fmu_path
from cosim.channels import MEASURED_OUTPUTS, NU_NAMES
from cosim.paper import make_scenario
from cosim.plant_fmu import PlantFMU
from cosim.run import build_current, build_trajectory, run_scenario
from cosim.scenario import StartSpec


@pytest.fixture(scope="module", autouse=True)
def compiled_kernels() -> None:
    jit.compile_kernels()


def _contents(path: Path) -> tuple[list[tuple], dict[str, dict[str, str]]]:
    with path.open("rb") as f:
        reader = make_reader(f)
        messages = [
            (ch.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
            for _, ch, m in reader.iter_messages(log_time_order=False)
        ]
        metadata = {r.name: dict(r.metadata) for r in reader.iter_metadata()}
    return messages, metadata


def _both(tmp_path: Path, scenario, *, expect_compiled: bool = True, **kwargs):
    """Run ``scenario`` in the general and the compiled loop; assert the same results."""
    results = {}
    for compiled in (False, True):
        out = tmp_path / f"{compiled}.mcap"
        extra = {k: (v() if callable(v) else v) for k, v in kwargs.items()}
        results[compiled] = (run_scenario(scenario, out=out, compiled=compiled, **extra), out)
    (general, g_path), (fast, f_path) = results[False], results[True]
    assert general.compiled_samples == 0
    if expect_compiled:
        assert fast.compiled_samples > 0, "the compiled loop did not run"
    assert (fast.status, fast.message) == (general.status, general.message)
    g_msgs, g_meta = _contents(g_path)
    f_msgs, f_meta = _contents(f_path)
    assert len(f_msgs) == len(g_msgs)
    assert f_msgs == g_msgs
    assert f_meta == g_meta
    for topic, values in general.data.signals.items():
        np.testing.assert_array_equal(fast.data.signals[topic], values, err_msg=topic)
    return general, fast


def test_paper_scenario_adaptive(tmp_path):
    general, fast = _both(tmp_path, make_scenario("triangle", "rounded", "adaptive", 60.0))
    assert general.status == "completed"
    assert fast.compiled_samples > 5900  # almost every step in the kernel


def test_rules_added_hand_steps_to_python(tmp_path):
    # off the path, with a small distance threshold: a rule every few steps, up to the cap
    scenario = dataclasses.replace(
        make_scenario("comb", "sharp", "adaptive", 40.0),
        start=StartSpec(eta0=(20.0, -15.0, 5.0, 0.0, 0.0, 1.0)),
    )
    general, fast = _both(
        tmp_path, scenario, controller=lambda: AdaptiveFNNController(k_md=0.005, max_rules=300)
    )
    n_rules = general.data.signals["/controller/fnn"][:, 0]
    assert n_rules[-1] == 300  # grown to the cap (storage reallocated on the way)
    assert fast.compiled_samples < general.data.t.size  # the steps adding a rule ran in Python


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
def test_pd_both_fmi_versions_every_third_sample(tmp_path, fmi_version):
    scenario = make_scenario("3d", "rounded", "pd", 30.0)
    _both(tmp_path, scenario, fmu=fmi_version, record_every=3)


def test_tanh_robust_term_and_eta_inputs(tmp_path):
    scenario = make_scenario("comb", "sharp", "adaptive", 30.0)
    _both(tmp_path, scenario,
          controller=lambda: AdaptiveFNNController(robust="tanh", inputs="eta", k_md=0.05))


def test_stop_request_from_progress(tmp_path):
    scenario = make_scenario("triangle", "rounded", "adaptive", 30.0)

    def stopper():
        stop = threading.Event()

        def progress(k, n):
            if k >= 1500:  # progress comes every 1000 steps: seen at k = 2000
                stop.set()

        return {"stop": stop, "progress": progress}

    results = []
    for compiled in (False, True):
        kw = stopper()
        res = run_scenario(scenario, out=tmp_path / f"{compiled}.mcap", compiled=compiled, **kw)
        results.append(res)
    general, fast = results
    assert general.status == fast.status == "interrupted"
    assert general.message == fast.message == "stopped at t = 20 s (sample 2000)"
    assert fast.compiled_samples > 0
    assert _contents(tmp_path / "False.mcap") == _contents(tmp_path / "True.mcap")


class _BadReferenceAfter:
    """A trajectory that gives a NaN reference from ``t_bad`` on (the controller refuses it)."""

    def __init__(self, inner, t_bad):
        self.inner, self.t_bad = inner, t_bad
        self.duration = inner.duration

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def evaluate(self, t, out):
        self.inner.evaluate(t, out)
        if t >= self.t_bad:
            out[0, 0] = math.nan
        return out

    def evaluate_block(self, times, out):
        self.inner.evaluate_block(times, out)
        out[times >= self.t_bad, 0] = math.nan
        return out


def test_refused_input_ends_both_runs_alike(tmp_path, monkeypatch):
    import cosim.run as run_module

    original = run_module.build_trajectory
    monkeypatch.setattr(run_module, "build_trajectory",
                        lambda spec: _BadReferenceAfter(original(spec), 12.345))
    general, fast = _both(tmp_path, make_scenario("triangle", "rounded", "pd", 30.0))
    assert general.status == "failed"
    assert "controller refused the step at t = 12.35 s" in general.message


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
def test_failing_fmu_step_ends_both_runs_alike(tmp_path, monkeypatch, fmi_version):
    import cosim.run as run_module

    original = run_module.build_current
    monkeypatch.setattr(run_module, "build_current",
                        lambda spec: NaNCurrentAfter(original(spec), 7.5))
    general, _ = _both(tmp_path, make_scenario("rectangle", "rounded", "adaptive", 20.0),
                       fmu=fmi_version)
    assert general.status == "failed"
    assert "step at t = 7.5 s" in general.message


def test_nonfinite_tau_ends_both_runs_alike(tmp_path):
    # gains at the float limit and a start 100 m off the path: J^T K_d s overflows to inf
    scenario = dataclasses.replace(
        make_scenario("triangle", "rounded", "pd", 20.0),
        start=StartSpec(eta0=(100.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
    )
    general, _ = _both(tmp_path, scenario, controller=lambda: PDController(K_d=1.7e308))
    assert general.status == "failed"
    assert "non-finite tau" in general.message


def test_a_subclass_that_changes_step_runs_in_the_general_loop(tmp_path):
    class Halved(PDController):  # its step differs from the kernel's: no kernel
        def step(self, *args):
            return 0.5 * super().step(*args)

    class Same(PDController):  # inherits step, so the kernel still stands for it
        pass

    scenario = make_scenario("triangle", "rounded", "pd", 5.0)
    halved = run_scenario(scenario, controller=Halved())
    assert halved.status == "completed" and halved.compiled_samples == 0
    assert Halved().kernel_args() is None
    _, fast = _both(tmp_path, scenario, controller=Same)
    assert fast.compiled_samples > 400


def test_a_third_controller_joins_the_compiled_loop_through_the_protocol(tmp_path):
    # saturated_pd.py is written to controllers.protocol alone; nothing in cosim/ names it
    from saturated_pd import SaturatedPD

    from controllers.protocol import KernelController

    assert isinstance(SaturatedPD(), KernelController)
    # starting 20 m beside the path: the sway force saturates until the vehicle is back
    scenario = dataclasses.replace(make_scenario("rectangle", "rounded", "pd", 120.0),
                                   start=StartSpec(eta0=(50.0, 20.0, 10.0, 0.0, 0.0, 0.0)))
    general, fast = _both(tmp_path, scenario, controller=SaturatedPD)
    assert general.status == "completed"
    assert fast.compiled_samples == 12001  # every sample in the kernel
    tau_y = fast.data.column("/auv/control", "tau_Y")
    assert np.max(np.abs(tau_y)) == 1500.0  # the saturation acts
    error = fast.data.column("/auv/error", "position_error")
    assert error[0] == 20.0 and error[-1] < 2.0  # and the vehicle comes back to the path


def test_a_refused_input_of_the_third_controller_goes_to_python(tmp_path, monkeypatch):
    from saturated_pd import SaturatedPD

    import cosim.run as run_module

    original = run_module.build_trajectory
    monkeypatch.setattr(run_module, "build_trajectory",
                        lambda spec: _BadReferenceAfter(original(spec), 3.21))
    general, fast = _both(tmp_path, make_scenario("triangle", "rounded", "pd", 10.0),
                          controller=SaturatedPD)
    assert general.status == "failed" and "finite" in general.message


def test_block_evaluators_equal_scalar_ones():
    for kind in ("triangle", "rectangle", "comb", "3d"):
        for corners in ("sharp", "rounded"):
            spec = make_scenario(kind, corners, "pd").trajectory
            traj = build_trajectory(spec)
            times = np.concatenate([np.arange(0.0, traj.duration * 1.01, 0.01),
                                    traj.segment_times, np.nextafter(traj.segment_times, 0)])
            times = times[times >= 0.0]
            block = traj.evaluate_block(times, np.empty((times.size, 18)))
            one = np.array([traj.evaluate(t, np.empty((3, 6))).ravel() for t in times])
            np.testing.assert_array_equal(block, one, err_msg=f"{kind} {corners}")
    current = build_current(make_scenario("triangle", "rounded", "pd").current)
    times = np.arange(0.0, 3000.0, 0.37)
    block = current.evaluate_block(times, np.empty((times.size, 2)))
    np.testing.assert_array_equal(block, np.array([current.evaluate(t) for t in times]))
    with pytest.raises(ValueError, match="finite"):
        current.evaluate_block(np.array([0.0, math.inf]), np.empty((2, 2)))
    with pytest.raises(ValueError, match=">= 0"):
        traj.evaluate_block(np.array([-1.0]), np.empty((1, 18)))


def test_plant_gives_its_step_functions():
    with PlantFMU(fmu_path("3.0")) as plant:
        args = plant.compiled_step_args()
        assert len(args) == 13
        err = plant.step_error(1.5, "terminateSimulation", 0)
        assert "asked to terminate" in str(err)


class _PythonPlant:
    """A plant with the master's PlantFMU interface whose FMI functions are Python callbacks.

    The compiled loop calls them through their C pointers (ctypes thunks), the general loop
    directly, so both meet the same plant. Decoupled double integrators (nu_dot = tau / 1000,
    eta_dot = nu) are enough for the controller; ``warn_at`` makes the step into those
    samples log a warning (as an FMU's logger callback does), ``fail_at`` makes doStep
    return fmi2Error there.
    """

    fmi_version = "2.0"
    STEP_FUNCTIONS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")
    output_names = MEASURED_OUTPUTS + tuple(f"nu_dot.{n}" for n in NU_NAMES)

    def __init__(self, warn_at=(), fail_at=None):
        import ctypes

        self.warn_at, self.fail_at = set(warn_at), fail_at
        self.inputs = np.zeros(8)
        self.outputs = np.zeros(18)
        self.warnings: list[str] = []
        self.warning_count = np.zeros(1, dtype=np.int64)
        self._x = np.zeros(18)
        size_t, c_int, c_double = ctypes.c_size_t, ctypes.c_int, ctypes.c_double
        values = ctypes.CFUNCTYPE(c_int, size_t, size_t, size_t, size_t)
        do_step = ctypes.CFUNCTYPE(c_int, size_t, c_double, c_double, c_int)
        self._c_set = values(lambda c, vr, n, buf: 0)  # the inputs buffer is shared
        self._c_do = do_step(lambda c, t, h, flag: self._do_step(t, h))
        self._c_get = values(lambda c, vr, n, buf: self._get())

    def _do_step(self, t, h):
        k = round((t + h) / h)
        if k == self.fail_at:
            return 3
        x, tau = self._x, self.inputs[:6]
        x[12:18] = tau / 1000.0
        x[6:12] += h * x[12:18]
        x[0:6] += h * x[6:12]
        if k in self.warn_at:
            self.warnings.append(f"sample {k} is a warning sample")
            self.warning_count[0] += 1
            return 1
        return 0

    def _get(self):
        self.outputs[:] = self._x
        return 0

    def initialize(self, t0, eta0, nu0):
        self._x[:] = 0.0
        self._x[0:6], self._x[6:12] = eta0, nu0
        self.inputs[:] = 0.0
        self.warnings.clear()

    def read(self):
        self._get()
        return self.outputs

    def exchange_and_step(self, t, h):
        self._c_set(0, 0, 8, 0)
        status = self._c_do(0, t, h, 1)
        if status > 1:
            raise self.step_error(t, "fmi2DoStep", status)
        self._c_get(0, 0, 18, 0)
        return self.outputs

    def compiled_step_args(self):
        return (self._c_set, self._c_do, self._c_get, 0, 0, 8, 0, 0, 18, 0)

    def step_error(self, t, function, status):
        from cosim.errors import FMUError

        return FMUError(f"step at t = {t:.6g} s: {function} returned {status}")


@pytest.mark.parametrize("fail_at", [None, 1234])
def test_fmu_warnings_and_errors_land_where_the_general_loop_puts_them(tmp_path, fail_at):
    from cosim.master import Master
    from cosim.recording import InMemoryRecorder, McapRecorder

    scenario = make_scenario("triangle", "rounded", "pd", 30.0)
    traj, cur = build_trajectory(scenario.trajectory), build_current(scenario.current)
    eta0, nu0 = traj.start_state()
    runs = {}
    for compiled in (False, True):
        plant = _PythonPlant(warn_at=(1, 500, 999, 1000, 1001, 2047), fail_at=fail_at)
        memory = InMemoryRecorder()
        out = tmp_path / f"{compiled}.mcap"
        outcome = Master(plant, compiled=compiled).run(
            controller=PDController(), trajectory=traj, current=cur, h=0.01, n_steps=3000,
            eta0=eta0, nu0=nu0, recorders=[memory, McapRecorder(out)])
        runs[compiled] = (outcome, memory.data(), _contents(out))
    (g_out, g_data, g_file), (f_out, f_data, f_file) = runs[False], runs[True]
    assert f_out.compiled_samples > 1000
    assert (f_out.status, f_out.message, f_out.n_samples, f_out.n_steps) == (
        g_out.status, g_out.message, g_out.n_samples, g_out.n_steps)
    warned = [e.k for e in g_data.events if e.level == "warning"]
    assert warned == [k for k in (1, 500, 999, 1000, 1001, 2047) if fail_at is None or k < fail_at]
    assert [(e.k, e.level, e.message) for e in f_data.events] == [
        (e.k, e.level, e.message) for e in g_data.events]
    for topic, values in g_data.signals.items():
        np.testing.assert_array_equal(f_data.signals[topic], values, err_msg=topic)
    assert f_file == g_file
    if fail_at is not None:
        assert g_out.status == "failed" and "step at t = 12.33 s" in g_out.message


def test_the_loop_template_is_compiled_once_per_controller_kernel():
    from saturated_pd import saturated_pd_loop_step

    from controllers import _kernels as K
    from cosim import compiled_loop as cl

    pd = jit.bind(cl._run, fmu_step=cl._step_fmi2, controller_step=K.pd_loop_step)
    assert jit.bind(cl._run, fmu_step=cl._step_fmi2, controller_step=K.pd_loop_step) is pd
    other = jit.bind(cl._run, fmu_step=cl._step_fmi2, controller_step=saturated_pd_loop_step)
    assert other is not pd
    # each copy is named after its kernels (and their sources), so numba caches each apart
    assert "controllers__kernels_pd_loop_step" in pd.py_func.__qualname__
    assert "saturated_pd_saturated_pd_loop_step" in other.py_func.__qualname__
    with pytest.raises(TypeError, match="controller_step: a compiled numba function"):
        jit.bind(cl._run, fmu_step=cl._step_fmi2, controller_step=lambda *a: 0)


def _spin_step(n):
    """Busy work of ``n`` iterations (the kernel the GIL test's template calls)."""
    acc = 0.0
    for i in range(n):
        acc += math.sin(i * 1e-3)
    return acc


def _spin_template(n, rounds):
    """A template like the loop's: it calls a kernel it does not define."""
    total = 0.0
    for _ in range(rounds):
        total += spin_step(n)  # noqa: F821 - bound by jit.bind
    return total


@pytest.mark.parametrize("release_gil", [True, False])
def test_a_template_bound_with_release_gil_lets_other_threads_run(release_gil: bool) -> None:
    """While a copy bound with ``release_gil`` runs (as the loop's does), Python runs on
    another thread; without it that thread waits for the call to return."""
    import time

    import numba

    spin = numba.njit(cache=False)(_spin_step)
    run = jit.bind(_spin_template, release_gil=release_gil, spin_step=spin)
    assert run.targetoptions.get("nogil", False) is release_gil
    run(10, 1)  # compiled before the timed call
    span: list[float] = []

    def worker() -> None:
        span.append(time.perf_counter())
        run(1_000_000, 40)  # a few tenths of a second in one call
        span.append(time.perf_counter())

    t = threading.Thread(target=worker)
    ticks: list[float] = []
    t.start()
    while t.is_alive():
        ticks.append(time.perf_counter())  # Python bytecode on this thread: needs the GIL
    t.join()
    t0, t1 = span
    assert t1 - t0 > 0.05, "the call was too short to tell"
    # the longest time this thread did not run while the call lasted: with the GIL held,
    # the call's whole length (but the few ms before the call takes the GIL); without, a
    # scheduler's time slice at most
    inside = [t0, *(x for x in ticks if t0 < x < t1), t1]
    longest = max(b - a for a, b in zip(inside, inside[1:], strict=False))
    if release_gil:
        assert longest < 0.5 * (t1 - t0), (longest, t1 - t0)
    else:
        assert longest > 0.5 * (t1 - t0), (longest, t1 - t0)


def test_the_loop_runs_its_kernel_calls_without_the_gil(monkeypatch) -> None:
    """Every kernel call of a compiled run is of a copy bound with ``release_gil``."""
    from cosim import compiled_loop as cl

    calls = []
    real_bind = jit.bind

    def bind(template, /, **kw):
        calls.append((template, kw.get("release_gil", False)))
        return real_bind(template, **kw)

    monkeypatch.setattr(cl.jit, "bind", bind)
    out = run_scenario(make_scenario("rectangle", "rounded", "pd", duration=30.0),
                       keep="metrics")
    assert out.status == "completed"
    assert calls and all(t is cl._run and nogil for t, nogil in calls)
