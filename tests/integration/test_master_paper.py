"""The `auv-cosim paper` pipeline end to end, on very short runs (seconds of simulated time)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from cosim import paper
from cosim.recording import read_run


def test_paper_pipeline_writes_every_result_file(fmu_file: Path, tmp_path: Path,
                                                 monkeypatch) -> None:
    monkeypatch.setattr(paper, "QUICK_DURATION_S", 3.0)
    monkeypatch.setattr(paper, "REGRESSION_DURATION_S", 2.0)
    logged: list[str] = []
    results = paper.run_paper(tmp_path, jobs=2, quick=True, log=logged.append)
    n_table = 4 * 6
    assert len(results) == n_table + len(paper.SENSITIVITY) + 8
    assert all(r["status"] == "completed" for r in results.values())
    with (tmp_path / "table1.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == n_table
    assert {r["controller"] for r in rows} == set(paper.CONTROLLERS)
    assert {r["corners"] for r in rows} == {"rounded", "sharp"}
    md = (tmp_path / "table1.md").read_text()
    assert "Quick mode" in md and "| triangle |" in md and "Ablation" in md
    for name in ("fig_triangle.png", "fig_3d.png", "fig_comb_sharp.png", "rules.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG", name
    reg = json.loads((tmp_path / "regression.json").read_text())
    assert reg["duration_s"] == 2.0 and len(reg["runs"]) == 8
    assert all(r["n_samples"] == 201 for r in reg["runs"].values())
    assert len(list((tmp_path / "scenarios").glob("*.toml"))) == 8
    rec = read_run(tmp_path / "runs" / "comb_adaptive.mcap")
    assert rec.status == "completed" and rec.t.size == 301
    assert (tmp_path / "sensitivity.csv").is_file()
    assert any("runs in" in line for line in logged)
