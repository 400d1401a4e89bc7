"""Recompute the shortened paper runs and compare them with the committed results/."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from cosim.paper import (
    CONTROLLERS,
    PAPER_TABLE1,
    REGRESSION_DURATION_S,
    TRAJECTORIES,
    regression_scenarios,
)
from cosim.plant_fmu import PlantFMU
from cosim.run import run_scenario

RESULTS = Path(__file__).resolve().parents[2] / "results"


@pytest.fixture(scope="module")
def committed() -> dict:
    return json.loads((RESULTS / "regression.json").read_text())


def test_regression_runs_reproduce_the_committed_numbers(fmu_file: Path, committed: dict) -> None:
    assert committed["duration_s"] == REGRESSION_DURATION_S
    scenarios = regression_scenarios()
    assert sorted(committed["runs"]) == sorted(s.name for s in scenarios)
    with PlantFMU(fmu_file) as plant:
        for s in scenarios:
            res = run_scenario(s, plant=plant)
            assert res.status == "completed", res.message
            want = committed["runs"][s.name]
            got = res.metrics.as_dict()
            for key in ("rms_m", "max_m", "min_m"):
                assert got[key] == pytest.approx(want[key], rel=1e-6), (s.name, key)
            assert got["final_rules"] == want["final_rules"], s.name
            assert got["n_samples"] == want["n_samples"], s.name


def test_committed_table_is_complete_and_carries_the_paper_numbers() -> None:
    with (RESULTS / "table1.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["trajectory", "corners", "controller", "rms_m", "max_m", "min_m",
                             "paper_rms_m", "paper_max_m", "paper_min_m"]
    keys = {(r["trajectory"], r["corners"], r["controller"]) for r in rows}
    for traj in TRAJECTORIES:
        for c in ("pd", "adaptive"):
            assert (traj, "rounded", c) in keys and (traj, "sharp", c) in keys
        for c in CONTROLLERS:
            assert (traj, "rounded", c) in keys
    for r in rows:
        assert float(r["rms_m"]) > 0 and float(r["max_m"]) >= float(r["rms_m"])
        assert float(r["min_m"]) <= float(r["rms_m"])
        if r["corners"] == "rounded" and r["controller"] in ("pd", "adaptive"):
            assert float(r["paper_rms_m"]) == PAPER_TABLE1[r["trajectory"]][(r["controller"],
                                                                             "rms")]
        else:
            assert r["paper_rms_m"] == ""
