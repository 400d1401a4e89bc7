"""The controller and mission FMUs in our master (``[models]``, ``--controller/--mission fmu``).

Shortened Table 1 runs with the FMUs in place of the Python controller, reference and current
record the same samples as the Python runs, every channel bit for bit (the full-length
comparison of all 8 runs is ``benchmarks/bench_experiment_fmus.py``); changed options reach the
FMU; bad keys and a refusing FMU end in one line naming what is wrong.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.fmu_models import controller_parameters, mission_parameters
from cosim.run import run_scenario
from cosim.scenario import ModelsSpec, ScenarioError, load_scenario, scenario_from_dict

SCENARIOS = Path(__file__).resolve().parents[2] / "results" / "scenarios"


def scenario(name: str, seconds: float, **models: str):
    s = load_scenario(SCENARIOS / f"{name}.toml", duration=seconds)
    return s.replace(models=ModelsSpec(**models)) if models else s


def assert_same_samples(a, b) -> None:
    """Every recorded channel of two runs equal in every bit."""
    assert a.status == b.status == "completed", (a.message, b.message)
    assert np.array_equal(a.data.t, b.data.t)
    assert set(a.data.signals) == set(b.data.signals)
    for topic, values in a.data.signals.items():
        other = b.data.signals[topic]
        if not np.array_equal(values, other, equal_nan=True):
            k, j = np.argwhere(~((values == other) | (np.isnan(values) & np.isnan(other))))[0]
            pytest.fail(f"{topic} field {j} differs first at sample {k}: "
                        f"{values[k, j]!r} != {other[k, j]!r}")
    assert a.data.events == b.data.events  # the rules' events too


@pytest.mark.parametrize(("name", "seconds"), [("triangle_adaptive", 90.0), ("comb_pd", 30.0),
                                               ("3d_adaptive", 40.0)])
@pytest.mark.parametrize("fmi", ["2.0", "3.0"])
def test_fmu_runs_record_the_python_runs_bit_for_bit(name, seconds, fmi):
    python = run_scenario(scenario(name, seconds), fmu=fmi)
    both = run_scenario(scenario(name, seconds, controller="fmu", mission="fmu"), fmu=fmi)
    assert_same_samples(python, both)
    assert python.metrics == both.metrics
    if name == "triangle_adaptive":  # the first corner grows the rule base
        assert both.metrics.final_rules >= 1
    general = run_scenario(scenario(name, seconds, controller="fmu", mission="fmu"), fmu=fmi,
                           compiled=False)
    assert_same_samples(general, both)  # the compiled loop's steps are the general loop's
    assert general.compiled_samples == 0
    if fmi == "2.0" and both.compiled_samples == 0:
        # a short run may stay interpreted (controllers.jit's policy): compile and run again
        from controllers import jit

        jit.compile_kernels()
        both = run_scenario(scenario(name, seconds, controller="fmu", mission="fmu"), fmu=fmi)
        assert_same_samples(python, both)
    if fmi == "2.0":  # the controller FMU's loop step kernel ran most steps
        assert both.compiled_samples > 0.9 * both.data.t.size


def test_each_fmu_alone_and_changed_options():
    data = {
        "name": "custom", "h": 0.01, "duration": 25.0,
        "trajectory": {"kind": "rectangle", "corners": "sharp", "radius": 30.0, "speed": 1.5,
                       "laps": 1, "geometry": {"length": 300.0, "width": 120.0}},
        "current": {"model": "constant", "speed_kn": 0.8, "direction_deg": -40.0},
        "start": {"eta0": [8.0, -5.0, 14.0, 0.05, 0.0, 0.4]},  # off the path: it learns
        "controller": {"kind": "adaptive", "options": {
            "gamma_w": 1e4, "lam": [0.1, 0.2, 0.15, 0.3, 0.25, 0.12], "max_rules": 40,
            "K_d": [[2e4, 1e3, 0, 0, 0, 0], [1e3, 3e4, 0, 0, 0, 0], [0, 0, 2.5e4, 0, 0, 0],
                    [0, 0, 0, 3e5, 0, 0], [0, 0, 0, 0, 2e5, 0], [0, 0, 0, 0, 0, 4e5]],
            "robust": "tanh", "sigma": 0.2}},
    }
    base = scenario_from_dict(data)
    python = run_scenario(base)
    assert python.metrics.final_rules > 1  # the options make it learn
    for models in ({"controller": "fmu"}, {"mission": "fmu"}):
        assert_same_samples(python, run_scenario(base.replace(models=ModelsSpec(**models))))


def test_parameter_names_are_the_fmus():
    from cosim import fmu_path
    from cosim.model_description import fmu_variables

    s = load_scenario(SCENARIOS / "comb_adaptive.toml")
    ctrl = controller_parameters("adaptive", {"K_d": [1.0] * 6, "lam": 0.2, "M": None,
                                              "backend": "numpy", "gamma_w": 10})
    assert ctrl["K_d[3,3]"] == 1.0 and ctrl["K_d[3,4]"] == 0.0 and ctrl["lam[6]"] == 0.2
    assert "M[1]" not in ctrl and "backend" not in ctrl and ctrl["gamma_w"] == 10.0
    mission = mission_parameters(s.trajectory, s.current)
    assert mission["trajectory.kind"] == "comb"
    for values, model in ((ctrl, "controller"), (mission, "mission")):
        known = fmu_variables(fmu_path("2.0", model=model), key=model)
        assert set(values) <= {n for n, v in known.items() if v.causality == "parameter"}


def test_bad_models_keys_name_the_key():
    base = {"name": "x", "trajectory": {"kind": "triangle"}}
    with pytest.raises(ScenarioError, match=r"^models\.controller: .*python, fmu"):
        scenario_from_dict({**base, "models": {"controller": "c++"}})
    with pytest.raises(ScenarioError, match=r"^models\.plant: unknown key"):
        scenario_from_dict({**base, "models": {"plant": "fmu"}})
    with pytest.raises(ScenarioError, match=r"^coupling: .*gauss-seidel, jacobi"):
        scenario_from_dict({**base, "coupling": "newton"})


def test_defaults_leave_the_scenario_text_as_before():
    s = load_scenario(SCENARIOS / "triangle_adaptive.toml")
    from cosim.scenario import scenario_to_toml

    text = scenario_to_toml(s)
    assert "models" not in text and "coupling" not in text
    changed = s.replace(models=ModelsSpec(controller="fmu"), coupling="jacobi")
    again = scenario_from_dict(changed.to_dict())
    assert again.models == changed.models and again.coupling == "jacobi"


def test_a_step_the_controller_fmu_refuses_fails_the_run_naming_it():
    # theta at 90 deg: the FMU refuses the step with a log line, the run fails (exit 1)
    data = {"name": "bad", "duration": 1.0, "trajectory": {"kind": "triangle"},
            "start": {"eta0": [0, 0, 10, 0, 1.5707963, 0]}, "models": {"controller": "fmu"}}
    res = run_scenario(scenario_from_dict(data))
    assert res.status == "failed"
    assert "controller refused the step at t = 0 s" in res.message
    assert "theta" in res.message, res.message


def test_cli_controller_and_mission_flags(tmp_path):
    out = tmp_path / "run.mcap"
    proc = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", str(SCENARIOS / "rectangle_pd.toml"),
         "--duration", "5", "--controller", "fmu", "--mission", "fmu", "--out", str(out)],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    from cosim.recording import read_run

    recorded = read_run(out)
    python = run_scenario(scenario("rectangle_pd", 5.0))
    assert np.array_equal(recorded.signals["/auv/state"], python.data.signals["/auv/state"])
    bad = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", str(SCENARIOS / "rectangle_pd.toml"),
         "--controller", "matlab"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--controller" in bad.stderr
