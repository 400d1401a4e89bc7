"""Scenarios: TOML and dataclasses, validation naming the dotted key, the paper's files."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from cosim.errors import ScenarioError
from cosim.paper import paper_scenarios
from cosim.plant_spec import stability_limit
from cosim.scenario import (
    ControllerSpec,
    Scenario,
    TrajectorySpec,
    load_scenario,
    scenario_from_dict,
    scenario_to_toml,
)

RESULTS = Path(__file__).resolve().parents[2] / "results"

BASE = """
name = "t"
h = 0.01
duration = 10.0
[trajectory]
kind = "triangle"
corners = "rounded"
radius = 50.0
[trajectory.geometry]
side = 600.0
[current]
model = "paper"
[controller]
kind = "adaptive"
[controller.options]
gamma_w = 1000.0
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_committed_paper_scenarios_are_the_generated_ones(fmu_file: Path) -> None:
    files = sorted((RESULTS / "scenarios").glob("*.toml"))
    expected = {s.name: s for s in paper_scenarios()}
    assert {f.stem for f in files} == set(expected)
    for f in files:
        s = load_scenario(f)
        assert s == expected[f.stem]
        assert f.read_text() == scenario_to_toml(s)


def test_toml_round_trip_and_defaults(fmu_file: Path, tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, BASE))
    assert s.trajectory.kind == "triangle" and s.controller.options == {"gamma_w": 1000.0}
    assert s.current.model == "paper" and s.start.eta0 is None and s.seed == 0
    again = load_scenario(write(tmp_path, scenario_to_toml(s)))
    assert again == s
    minimal = load_scenario(write(tmp_path, '[trajectory]\nkind = "comb"\n'))
    assert minimal.name == "s" and minimal.h == 0.01 and minimal.duration is None
    assert minimal.controller.kind == "adaptive"


@pytest.mark.parametrize("name", ["two\nlines", "cr\rlf", 'a "quote" and a \\ backslash',
                                  "tab\tbell\x07del\x7f", "ünïcødé ψ"])
def test_any_name_is_written_as_toml_that_reads_back(tmp_path: Path, name: str) -> None:
    # the hand-written writer put a newline raw into a basic string, which tomllib refuses
    import tomllib

    s = load_scenario(write(tmp_path, BASE)).replace(name=name)
    text = scenario_to_toml(s)
    assert tomllib.loads(text)["name"] == name
    assert load_scenario(write(tmp_path, text)) == s


def test_lists_and_quoted_keys_round_trip(fmu_file: Path, tmp_path: Path) -> None:
    K_d = [[2e4 if i == j else 1.0 for j in range(6)] for i in range(6)]
    s = scenario_from_dict({
        "name": "lists", "duration": 5.0, "trajectory": {"kind": "comb"},
        "start": {"eta0": [50.0, 0.0, 10.0, 0.0, 0.0, 0.0]},
        "controller": {"kind": "pd", "options": {"K_d": K_d, "lam": [0.1] * 6}},
        "plant": {"parameters": {"I_o[3,3]": 14000.0, "r_g.x": 0.05}},
    })
    again = load_scenario(write(tmp_path, scenario_to_toml(s)))
    assert again == s and again.controller.options["K_d"] == K_d


def test_python_objects_are_validated_on_construction(fmu_file: Path) -> None:
    ok = Scenario(name="x", trajectory=TrajectorySpec(kind="rectangle"))
    assert ok.replace(h=0.005).h == 0.005
    with pytest.raises(ScenarioError, match=r"^trajectory\.radius: "):
        TrajectorySpec(kind="rectangle", radius=-1.0)
    with pytest.raises(ScenarioError, match=r"^h: "):
        ok.replace(h=math.inf)
    with pytest.raises(ScenarioError, match=r"^controller\.options\.gamma_w: "):
        ControllerSpec(kind="adaptive", options={"gamma_w": -1.0})
    with pytest.raises(ScenarioError, match=r"^trajectory: expected a TrajectorySpec"):
        Scenario(name="x", trajectory={"kind": "rectangle"})


def test_stability_bound_matches_the_design_figure(fmu_file: Path) -> None:
    h_max, lam = stability_limit(ControllerSpec(kind="adaptive"))
    assert lam == pytest.approx(79.0, rel=0.03)  # controller.md §5: ~79 1/s (roll)
    assert h_max == pytest.approx(0.025, rel=0.03)
    h_pd, _ = stability_limit(ControllerSpec(kind="pd"))
    assert h_pd > h_max


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (lambda t: "foo = 1\n" + t, "foo"),
        (lambda t: t.replace("radius = 50.0", "radius = 50.0\nbend = 2"), "trajectory.bend"),
        (lambda t: t.replace("side = 600.0", "sides = 600.0"), "trajectory.geometry.sides"),
        (lambda t: t.replace("gamma_w = 1000.0", "gama_w = 1.0"), "controller.options.gama_w"),
        (lambda t: t.replace('model = "paper"', 'model = "paper"\nspeed = 1'), "current.speed"),
        (lambda t: t.replace("radius = 50.0", 'radius = "big"'), "trajectory.radius"),
        (lambda t: t.replace("radius = 50.0", "radius = -5.0"), "trajectory.radius"),
        (lambda t: t.replace("side = 600.0", "side = nan"), "trajectory.geometry.side"),
        (lambda t: t.replace("duration = 10.0", "duration = inf"), "duration"),
        (lambda t: t.replace("h = 0.01", "h = 0.03"), "h"),
        (lambda t: t.replace("h = 0.01", 'h = "fast"'), "h"),
        (lambda t: t.replace('kind = "triangle"', 'kind = "circle"'), "trajectory.kind"),
        (lambda t: t.replace('corners = "rounded"', 'corners = "soft"'), "trajectory.corners"),
        (lambda t: t.replace('kind = "adaptive"', 'kind = "mpc"'), "controller.kind"),
        (lambda t: t.replace('model = "paper"', 'model = "tidal"'), "current.model"),
        (lambda t: t.replace("gamma_w = 1000.0", "gamma_w = -1.0"), "controller.options.gamma_w"),
        (lambda t: t + "\n[start]\neta0 = [0, 0, 0]\n", "start.eta0"),
        (lambda t: t + "\n[start]\nnu0 = [1, 0, 0, 0, 0, nan]\n", "start.nu0[5]"),
        (lambda t: t.replace('name = "t"', "name = 3"), "name"),
        (lambda t: t.replace('name = "t"', 'name = "t"\nseed = -1'), "seed"),
    ],
)
def test_bad_values_name_the_key(fmu_file: Path, tmp_path: Path, edit, key: str) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, edit(BASE)))
    msg = str(info.value)
    assert msg.startswith(f"{key}: "), msg
    assert "\n" not in msg


def test_h_refusal_says_why(fmu_file: Path, tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="stability bound") as info:
        load_scenario(write(tmp_path, BASE.replace("h = 0.01", "h = 0.03")))
    assert "λ_max" in str(info.value)
    # PD alone tolerates a larger step than the adaptive controller with its rho/delta gain
    pd = BASE.replace('kind = "adaptive"', 'kind = "pd"').replace("gamma_w = 1000.0", "")
    assert load_scenario(write(tmp_path, pd.replace("h = 0.01", "h = 0.026"))).h == 0.026


def test_file_problems(fmu_file: Path, tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(write(tmp_path, "name = \n"))
    with pytest.raises(ScenarioError, match=r"^trajectory: missing"):
        scenario_from_dict({"name": "x"})
    with pytest.raises(ScenarioError, match=r"^trajectory\.kind: missing"):
        scenario_from_dict({"trajectory": {}})
    with pytest.raises(ScenarioError, match=r"^trajectory: expected a table"):
        scenario_from_dict({"trajectory": 3})


def test_the_documented_toml_layout_loads(fmu_file: Path, tmp_path: Path) -> None:
    import textwrap

    import cosim.scenario as mod

    doc = mod.__doc__ or ""
    rest = doc.split("TOML layout (every table but ``[trajectory]`` is optional)::", 1)[1]
    lines = []
    for line in rest.splitlines():  # the indented block, up to the next paragraph
        if line and not line.startswith(" "):
            break
        lines.append(line)
    block = textwrap.dedent("\n".join(lines))
    s = load_scenario(write(tmp_path, block))
    assert s.name == "triangle_adaptive" and s.duration == 120.0
    assert s.trajectory.geometry == {"side": 600.0}
    assert s.current.params["direction_deg"] == 50.0
    assert s.start.nu0 == (2.0578, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_a_loaded_scenario_that_runs_once_builds_each_part_once(tmp_path: Path,
                                                                monkeypatch) -> None:
    import pickle
    from collections import Counter

    import cosim.scenario as sc
    from cosim.run import run_scenario

    built: Counter[str] = Counter()

    def counting(part, make):
        def counted(*args, **kwargs):
            built[part] += 1
            return make(*args, **kwargs)
        return counted

    monkeypatch.setattr(sc, "make_trajectory", counting("trajectory", sc.make_trajectory))
    monkeypatch.setattr(sc, "make_current", counting("current", sc.make_current))
    monkeypatch.setattr(sc, "CONTROLLER_CLASSES", {k: counting("controller", c)
                                                   for k, c in sc.CONTROLLER_CLASSES.items()})
    scenario = load_scenario(write(tmp_path, BASE.replace("duration = 10.0", "duration = 2.0")))
    assert built == {"trajectory": 1, "current": 1, "controller": 1}  # the checks built them
    first = run_scenario(scenario)
    assert built == {"trajectory": 1, "current": 1, "controller": 1}  # and the run used them
    second = run_scenario(scenario)  # a second run: a new controller, the same path and current
    assert built == {"trajectory": 1, "current": 1, "controller": 2}
    assert (first.data.signals["/auv/state"] == second.data.signals["/auv/state"]).all()
    # a scenario shipped to a worker (pickled) brings its path and current, not a controller
    shipped = pickle.loads(pickle.dumps(scenario))
    assert shipped == scenario and shipped.n_steps == scenario.n_steps == 200
    third = run_scenario(shipped)
    assert built == {"trajectory": 1, "current": 1, "controller": 3}
    assert (third.data.signals["/auv/state"] == first.data.signals["/auv/state"]).all()
