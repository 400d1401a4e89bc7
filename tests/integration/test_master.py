"""End-to-end runs of the lockstep master through the Python API (short, simulated time)."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from cosim.channels import CHANNELS
from cosim.errors import FMUError
from cosim.master import Master, PlantFMU
from cosim.observer import STATE_TOPIC
from cosim.paper import make_scenario
from cosim.recording import InMemoryRecorder
from cosim.run import build_controller, run_scenario


def short(trajectory: str = "triangle", controller: str = "pd", seconds: float = 20.0):
    return make_scenario(trajectory, "rounded", controller, duration=seconds)


class HugeTauAfter:
    """Wraps a controller; from t_bad on it returns a tau no vehicle survives."""

    def __init__(self, inner, t_bad: float) -> None:
        self.inner = inner
        self.t_bad = t_bad

    def reset(self) -> None:
        self.inner.reset()

    def step(self, t, eta, nu, eta_d, eta_d_dot, eta_d_ddot):
        tau = self.inner.step(t, eta, nu, eta_d, eta_d_dot, eta_d_ddot)
        return np.full(6, 1e12) if t >= self.t_bad else tau

    def diagnostics(self):
        return self.inner.diagnostics()


def test_pd_run_completes_with_the_sample_convention(fmu_file: Path) -> None:
    scenario = short("rectangle", "pd", 20.0)
    res = run_scenario(scenario)
    d = res.data
    n_steps = 2000
    assert res.status == "completed" and res.message == ""
    assert d.t.shape == (n_steps + 1,)
    # t_k = t0 + k*h with integer k: exactly, not accumulated
    assert np.array_equal(d.t, np.arange(n_steps + 1) * 0.01)
    assert set(d.signals) == {ch.topic for ch in CHANNELS}
    for ch in CHANNELS:
        assert d.signals[ch.topic].shape == (n_steps + 1, len(ch.fields))
        assert np.all(np.isfinite(d.signals[ch.topic][:, :7]))
    # the run starts on the path at cruise: the first sample has zero error
    assert d.column("/auv/error", "position_error")[0] == pytest.approx(0.0, abs=1e-9)
    # the vehicle moves along the path at about 4 kn and stays near it
    assert d.column(STATE_TOPIC, "u")[-1] == pytest.approx(2.0578, abs=0.3)
    assert res.metrics.max_m < 5.0
    # error channel = reference - state
    e_x = d.column("/auv/reference", "x_d") - d.column(STATE_TOPIC, "x")
    assert np.allclose(d.column("/auv/error", "e_x"), e_x, rtol=0, atol=1e-12)
    # the current channel is the paper's current in m/s and rad
    speed = d.column("/environment/current", "speed")
    assert speed[0] == pytest.approx(0.5 * 1852 / 3600)
    assert d.column("/environment/current", "direction")[0] == pytest.approx(np.radians(50.0))
    # PD has no FNN
    assert np.all(d.column("/controller/fnn", "n_rules") == 0)
    assert np.all(d.column("/auv/control", "f_hat_X") == 0)


def test_adaptive_run_grows_rules_and_logs_events(fmu_file: Path) -> None:
    res = run_scenario(short("triangle", "adaptive", 10.0))
    d = res.data
    rules = d.column("/controller/fnn", "n_rules")
    assert res.status == "completed"
    assert rules[-1] >= 1
    assert np.all(np.diff(rules) >= 0)
    info = [e for e in d.events if e.level == "info" and "rule" in e.message]
    assert sum(d.column("/controller/fnn", "rules_added")) == rules[-1]
    assert len(info) == np.count_nonzero(d.column("/controller/fnn", "rules_added"))
    # tau = f_hat + tau_pd + alpha, recorded part by part
    c = d.signals["/auv/control"]
    assert np.allclose(c[:, 0:6], c[:, 6:12] + c[:, 12:18] + c[:, 18:24], rtol=1e-9, atol=1e-6)


def test_fmu_error_mid_run_fails_cleanly_with_a_complete_recording(fmu_file: Path,
                                                                   tmp_path: Path) -> None:
    from cosim.recording import read_run

    scenario = short("triangle", "pd", 5.0)
    ctrl = HugeTauAfter(build_controller(scenario.controller), t_bad=1.0)
    rec = InMemoryRecorder()
    res = run_scenario(scenario, recorders=[rec], controller=ctrl, out=tmp_path / "f.mcap")
    assert res.status == "failed"
    assert "fmi2DoStep" in res.message or "step at t" in res.message
    assert "t = 1 s" in res.message  # the step that failed
    assert "FMU log" in res.message  # the FMU's own explanation travels with the error
    d = rec.data()
    assert d.status == "failed" and d.message == res.message
    # every sample up to and including the one whose control broke the plant
    assert d.t.size == 101 and d.t[-1] == pytest.approx(1.0)
    errors = [e for e in d.events if e.level == "error"]
    assert len(errors) == 1 and errors[0].k == 100
    assert np.all(np.isfinite(d.signals[STATE_TOPIC]))
    # the MCAP file is complete too: same samples, the error event, status failed
    back = read_run(tmp_path / "f.mcap")
    assert back.status == "failed" and back.message == res.message
    assert np.array_equal(back.signals[STATE_TOPIC], d.signals[STATE_TOPIC])
    assert any(e.level == "error" and e.k == 100 for e in back.events)


def test_plant_is_reused_with_reset_and_runs_are_identical(fmu_file: Path) -> None:
    scenario = short("comb", "adaptive", 5.0)
    with PlantFMU(fmu_file) as plant:
        a = run_scenario(scenario, plant=plant)
        # a failed run in between leaves the instance in the error state; reset must recover
        bad = HugeTauAfter(build_controller(scenario.controller), t_bad=0.5)
        assert run_scenario(scenario, plant=plant, controller=bad).status == "failed"
        b = run_scenario(scenario, plant=plant)
    for topic in a.data.signals:
        assert np.array_equal(a.data.signals[topic], b.data.signals[topic]), topic


def test_context_manager_cleans_up_also_on_exceptions(fmu_file: Path) -> None:
    with pytest.raises(RuntimeError, match="boom"), PlantFMU(fmu_file) as plant:
        unzip = Path(plant._unzip_dir)
        assert (unzip / "modelDescription.xml").is_file()
        raise RuntimeError("boom")
    assert not unzip.exists()
    with PlantFMU(fmu_file) as plant:
        unzip = Path(plant._unzip_dir)
    assert not unzip.exists()
    with pytest.raises(FMUError, match="outside its `with` block"):
        plant.initialize(0.0, np.zeros(6), np.zeros(6))


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
def test_only_what_loading_needs_is_extracted(fmi_version: str, tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    import zipfile

    import fmpy

    from cosim import fmu_path

    path = fmu_path(fmi_version)
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
    assert any(n.startswith("sources/") for n in names)  # the archive carries them
    with PlantFMU(path) as plant:
        unzip = Path(plant._unzip_dir)
        extracted = [p.relative_to(unzip).as_posix() for p in unzip.rglob("*") if p.is_file()]
        plant.initialize(0.0, np.zeros(6), np.zeros(6))
        plant.exchange_and_step(0.0, 0.01)
    assert "modelDescription.xml" in extracted
    assert not [n for n in extracted if n.startswith(("sources/", "documentation/"))]
    own = {n.split("/")[1] for n in extracted if n.startswith("binaries/")}
    assert len(own) == 1  # this platform's folder only
    # without a binary for this platform the whole archive is extracted (then refused)
    stripped = tmp_path / "no_binary.fmu"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(stripped, "w") as dst:
        for n in names:
            if not n.startswith(f"binaries/{next(iter(own))}/"):
                dst.writestr(n, src.read(n))
    calls: list[bool] = []
    real_extract = fmpy.extract

    def spy(filename, unzipdir=None, include=None):
        calls.append(include is None)
        return real_extract(filename, unzipdir, include=include)

    monkeypatch.setattr(fmpy, "extract", spy)
    with pytest.raises(FMUError, match="cannot load"), PlantFMU(stripped):
        pass
    assert calls == [False, True]  # the selective pass found no binary: everything


def test_missing_fmu_is_an_fmu_error(tmp_path: Path) -> None:
    with pytest.raises(FMUError, match="does not exist"):
        PlantFMU(tmp_path / "nope.fmu")
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    with pytest.raises(FMUError, match="cannot read"), PlantFMU(bad):
        pass


def test_stop_request_ends_the_run_as_interrupted(fmu_file: Path) -> None:
    stop = threading.Event()

    def progress(k: int, n: int) -> None:
        if k >= 300:
            stop.set()

    rec = InMemoryRecorder()
    res = run_scenario(short("3d", "pd", 20.0), recorders=[rec], stop=stop, progress=progress)
    assert res.status == "interrupted"
    d = rec.data()
    assert d.status == "interrupted"
    # progress is called every 1000 steps: the stop lands at the next sample
    assert d.t.size == 1001


def test_master_refuses_bad_run_arguments(fmu_file: Path) -> None:
    scenario = short()
    with PlantFMU(fmu_file) as plant:
        m = Master(plant)
        ctrl = build_controller(scenario.controller)
        for kw, msg in ((dict(h=0.0, n_steps=1), "h must"), (dict(h=0.01, n_steps=-1), "n_steps")):
            with pytest.raises(ValueError, match=msg):
                m.run(
                    controller=ctrl,
                    trajectory=None,
                    current=None,
                    eta0=np.zeros(6),
                    nu0=np.zeros(6),
                    **kw,
                )


def test_mcap_recording_of_a_run_reads_back_to_the_same_arrays(
    fmu_file: Path, tmp_path: Path
) -> None:
    from cosim.recording import read_run

    out = tmp_path / "run.mcap"
    res = run_scenario(short("triangle", "adaptive", 3.0), out=out)
    back = read_run(out)
    assert back.status == "completed"
    assert np.array_equal(back.t, res.data.t)
    for topic, arr in res.data.signals.items():
        assert np.array_equal(back.signals[topic], arr), topic
    assert back.metadata["run"]["dt"] == "0.01"
    assert "toml" in back.metadata["scenario"]


def test_verify_reproduces_a_run_exactly_and_catches_a_tampered_one(fmu_file: Path) -> None:
    from cosim.verify import verify_run

    res = run_scenario(short("3d", "adaptive", 5.0))
    v = verify_run(res.data, fmu_file)
    assert v.n_steps == 500 and v.max_deviation == 0.0 and v.same_fmu is True
    j = res.data.fields[STATE_TOPIC].index("w")
    res.data.signals[STATE_TOPIC][250, j] += 1e-6
    v = verify_run(res.data, fmu_file)
    assert v.max_deviation == pytest.approx(1e-6, rel=1e-3)
    assert v.worst_field == "w" and v.worst_t == pytest.approx(2.5)


class DictOnly:
    """Wraps a controller and hides its ``write_parts``: the master packs from the dict."""

    def __init__(self, inner) -> None:
        self.inner = inner

    def reset(self) -> None:
        self.inner.reset()

    def step(self, t, eta, nu, eta_d, eta_d_dot, eta_d_ddot):
        return self.inner.step(t, eta, nu, eta_d, eta_d_dot, eta_d_ddot)

    def diagnostics(self):
        return self.inner.diagnostics()


@pytest.mark.parametrize("kind", ["adaptive", "pd"])
def test_parts_written_in_place_equal_the_diagnostics_dict_bit_for_bit(
    fmu_file: Path, tmp_path: Path, kind: str
) -> None:
    from mcap.reader import make_reader

    from cosim.paper import regression_scenarios

    # the quarter-size triangle: 11 rules added in 60 s
    scenario = next(s for s in regression_scenarios() if s.name == f"triangle_{kind}")
    scenario = scenario.replace(duration=60.0)
    ctrl = build_controller(scenario.controller)
    assert callable(ctrl.write_parts)
    fast = run_scenario(scenario, out=tmp_path / "fast.mcap", controller=ctrl)
    slow = run_scenario(scenario, out=tmp_path / "slow.mcap",
                        controller=DictOnly(build_controller(scenario.controller)))
    if kind == "adaptive":  # the run exercises rule growth
        assert fast.data.signals["/controller/fnn"][:, 8].sum() > 5
    for topic, rows in slow.data.signals.items():
        assert rows.tobytes() == fast.data.signals[topic].tobytes(), topic
    assert [e.message for e in slow.data.events] == [e.message for e in fast.data.events]

    def messages(path: Path) -> list[tuple[str, int, bytes]]:
        with open(path, "rb") as f:
            return [(ch.topic, m.log_time, bytes(m.data))
                    for _, ch, m in make_reader(f).iter_messages(log_time_order=True)]

    assert messages(tmp_path / "fast.mcap") == messages(tmp_path / "slow.mcap")
