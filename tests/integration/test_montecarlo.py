"""The Monte Carlo study: the committed study file and its summary (table and figure).

The committed ``results/montecarlo/study.toml`` must give 200 full-length runs, every path
with both controllers on the same draws; ``cosim.montecarlo`` pairs the runs of one draw and
summarizes them. Here on a small draw of the same file (2 draws, 30 s runs).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from controllers import jit
from cosim.montecarlo import main, paired_ratios, read_results, summarize
from cosim.paper import make_scenario
from cosim.study import RunTask, load_study, run_task
from cosim.study.table import table_schema, write_csv

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "results/montecarlo/study.toml"


def test_the_committed_study_is_200_paired_full_length_runs():
    study = load_study(STUDY)
    assert len(study.runs) == 200
    assert study.columns[:2] == ("path", "controller")
    full = {p: make_scenario(p, "rounded", "pd").n_steps
            for p in ("triangle", "rectangle", "comb", "3d")}
    by = {}
    for r in study.runs:
        assert r.scenario.n_steps == full[r.values["path"]]  # the whole path
        by.setdefault((r.values["path"], r.values["draw"]), {})[r.values["controller"]] = r
    assert len(by) == 100
    for runs in by.values():
        pd, ad = runs["pd"].scenario, runs["adaptive"].scenario
        assert pd.plant.parameters == ad.plant.parameters  # the same vehicle ...
        assert pd.current == ad.current  # ... and current
        assert (pd.controller.kind, ad.controller.kind) == ("pd", "adaptive")
    speeds = [r.scenario.current.params["speed_kn"] for r in study.runs]
    assert 0.2 <= min(speeds) < max(speeds) <= 1.0


@pytest.fixture(scope="module")
def small_study(tmp_path_factory) -> Path:
    jit.compile_kernels()
    d = tmp_path_factory.mktemp("mc")
    text = STUDY.read_text(encoding="utf-8")
    text = re.sub(r"(?m)^n = \d+$", "n = 2", text, count=1)
    text = text.replace('base = "../scenarios/', f'base = "{ROOT / "results/scenarios"}/')
    text = text.replace('name = "montecarlo"', 'name = "montecarlo"\nduration = 30.0')
    (d / "study.toml").write_text(text, encoding="utf-8")
    study = load_study(d / "study.toml")
    assert len(study.runs) == 16
    rows = [{**run_task(RunTask(r.run_id, r.scenario)), **r.values} for r in study.runs]
    write_csv(d / "results.csv", rows, table_schema(study.columns,
                                                    [r.values for r in study.runs]))
    return d


def test_summary_pairs_the_draws_and_writes_table_and_figure(small_study):
    rows = read_results(small_study / "results.csv")
    pairs = paired_ratios(rows)
    assert len(pairs) == 8  # 4 paths x 2 draws
    for p in pairs:
        pd = next(r for r in rows if (r["path"], r["draw"], r["controller"])
                  == (p["path"], p["draw"], "pd"))
        ad = next(r for r in rows if (r["path"], r["draw"], r["controller"])
                  == (p["path"], p["draw"], "adaptive"))
        assert p["ratio"] == pd["rms_m"] / ad["rms_m"]
        assert p["current.speed_kn"] == pd["current.speed_kn"] == ad["current.speed_kn"]
    table, figure = summarize(small_study)
    text = table.read_text(encoding="utf-8")
    for path in ("triangle", "rectangle", "comb", "3d", "all"):
        assert f"| {path} | " in text
    all_ratio = np.median([p["ratio"] for p in pairs])
    assert f"| all | 8 | {all_ratio:.2f} |" in text
    assert "`current.speed_kn`" in text  # the rank correlations name every drawn number
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_command_line(small_study, tmp_path, capsys):
    assert main([str(small_study)]) == 0
    assert "table.md" in capsys.readouterr().out
    assert main([str(tmp_path)]) == 2
    assert "no results.csv" in capsys.readouterr().out
