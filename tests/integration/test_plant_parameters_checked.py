"""Parameter values the FMU or the stability bound cannot take are bad input (exit 2), found
before anything runs (issue 18 item 2, issue 17 item 13).

The FMU is asked (``cosim.plant_spec.check_with_fmu``: instantiate with the parameters,
enter and leave initialization, free) and its own message is the one line; values that make
the vehicle's mass matrix overflow or singular are refused by the stability check naming
``plant.parameters``. Valid changes still run.
"""

from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.errors import ScenarioError
from cosim.plant_spec import check_with_fmu
from cosim.scenario import scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
BASE = {"name": "p", "h": 0.01,
        "trajectory": {"kind": "triangle", "geometry": {"side": 600.0}},
        "controller": {"kind": "pd"}}

# (parameters, words of the one-line refusal); the FMU's words for its own rules
REFUSED = [
    ({"m": -7000.0}, "must be >= 0 (min of 'm'"),  # the declared min, read on load
    ({"m": 0.0}, "must be > 0"),
    ({"I_o[1,2]": 50.0}, "must be symmetric"),
    ({"I_o[2,3]": -3.0, "I_o[3,2]": 4.0}, "must be symmetric"),
    ({"r_g.x": 1e308}, "mass matrix M = M_RB + M_A is not finite"),
    ({"r_g.z": -1e300, "m": 1e10}, "mass matrix M = M_RB + M_A is not finite"),
]


def _scenario_file(d: Path, parameters: dict[str, float]) -> Path:
    text = (ROOT / "results" / "scenarios" / "triangle_pd.toml").read_text()
    text += "\n[plant.parameters]\n" + "".join(f'"{k}" = {v!r}\n' for k, v in parameters.items())
    path = d / "s.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("parameters", "words"), REFUSED)
def test_refused_parameters_exit_2_before_the_run(
        tmp_path: Path, parameters: dict[str, float], words: str) -> None:
    path = _scenario_file(tmp_path, parameters)
    for fmu in ([], ["--fmu", "3.0"]):
        r = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(path), "--out",
                            str(tmp_path / "x.mcap"), "--duration", "1", *fmu],
                           capture_output=True, text=True, timeout=120,
                           env=dict(os.environ, PYTHONPATH=str(ROOT)))
        err = r.stderr.strip()
        assert r.returncode == 2, (r.stdout, r.stderr)
        assert len(err.splitlines()) == 1 and words in err and "Traceback" not in err, err
        assert err.startswith("auv-cosim: error: plant.parameters")  # .m for the min
        assert not r.stdout and not (tmp_path / "x.mcap").exists()  # nothing ran


@pytest.mark.parametrize("seed", range(3))
def test_the_fmu_is_asked_about_random_inertia_tensors(seed: int) -> None:
    rng = random.Random(seed)
    i, j = rng.choice([(1, 2), (1, 3), (2, 3)])
    a, b = rng.uniform(-100, 100), rng.uniform(-100, 100)
    sym = scenario_from_dict({**BASE, "plant": {"parameters": {f"I_o[{i},{j}]": a,
                                                               f"I_o[{j},{i}]": a}}})
    check_with_fmu(sym.plant)  # symmetric: taken
    asym = scenario_from_dict({**BASE, "plant": {"parameters": {f"I_o[{i},{j}]": a,
                                                                f"I_o[{j},{i}]": b}}})
    for fmu in (None, "3.0"):
        with pytest.raises(ScenarioError, match="^plant.parameters: AUV6DOF.*refuses them: "
                                                ".*symmetric"):
            check_with_fmu(asym.plant, fmu)


def test_valid_parameters_pass_and_run() -> None:
    from cosim.run import run_scenario

    heavy = scenario_from_dict({**BASE, "duration": 0.5,
                                "plant": {"parameters": {"m": 7000.0, "I_o[3,3]": 14000.0}}})
    check_with_fmu(heavy.plant)
    assert run_scenario(heavy).status == "completed"


def test_a_sweep_with_a_value_the_fmu_refuses_runs_nothing(tmp_path: Path) -> None:
    """Every run of a study is asked of the FMU before the first starts: one run's asymmetric
    inertia tensor refuses the whole sweep (exit 2, the run and its value named, no table)."""
    base = _scenario_file(tmp_path, {"I_o[1,2]": 1.0, "I_o[2,1]": 1.0})
    study = tmp_path / "study.toml"
    study.write_text(f'name = "refused"\nbase = "{base.name}"\nduration = 1.0\n\n'
                     '[[axis]]\nname = "i12"\nkey = "plant.parameters.I_o[1,2]"\n'
                     'values = [1.0, 50.0]\n')
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "sweep", str(study), "--out-dir",
                        str(out), "--workers", "1", "--record", "none"],
                       capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    assert "i12=50.0" in err[-1] and "plant.parameters" in err[-1] and "symmetric" in err[-1]
    assert not (out / "results.csv").exists()  # no run started
