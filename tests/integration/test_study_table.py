"""The results table of a study: pyarrow's CSV writer, read back by the resume logic.

The committed results/robustness/results.csv was written by the earlier hand-written writer
(text unquoted, Python's repr of floats): it reads back, is rewritten by pyarrow, and reads
back to the same rows. A row is on disk as soon as it is appended (a killed study keeps it),
a torn last line is dropped, text with commas, quotes and newlines survives, and the
Parquet file carries the same types.
"""

from __future__ import annotations

import math
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from cosim.study import load_study
from cosim.study.table import appender, read_rows, table_schema, write_csv, write_parquet

ROOT = Path(__file__).resolve().parents[2]


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) or a[k] == b[k]
        for k in a)


def _robustness() -> tuple[pa.Schema, list[dict]]:
    study = load_study(ROOT / "results/robustness/study.toml")
    schema = table_schema(study.columns, [r.values for r in study.runs])
    return schema, read_rows(ROOT / "results/robustness/results.csv", schema)


def test_the_committed_table_reads_back_through_the_pyarrow_writer(fmu_file: Path,
                                                                  tmp_path: Path) -> None:
    schema, old = _robustness()
    assert len(old) == 39
    assert schema.field("controller").type == pa.string()
    assert schema.field("mass_inertia_scale").type == pa.float64()
    first = old[0]
    assert first["controller"] == "pd" and first["mass_inertia_scale"] == 1.0
    assert first["final_rules"] == 0 and first["message"] == ""
    path = tmp_path / "results.csv"
    write_csv(path, old, schema)
    again = read_rows(path, schema)
    assert len(again) == len(old) and all(_same(a, b) for a, b in zip(old, again, strict=True))
    head, row = path.read_text().splitlines()[:2]
    assert head.startswith('"run_id","controller","mass_inertia_scale"')
    assert row.startswith(f'"{first["run_id"]}","pd",1,1,0,"completed",')  # pyarrow's numbers


def test_appended_rows_are_on_disk_at_once_and_a_torn_line_is_dropped(tmp_path: Path) -> None:
    schema = table_schema(["gain"], [{"gain": 0.5}, {"gain": 2.0}])
    path = tmp_path / "results.csv"
    write_csv(path, [], schema)
    nasty = 'FMU log: a, b | "quoted"\nnext line'
    rows = [
        {"run_id": "a1", "gain": 0.5, "status": "completed", "rms_m": 0.1, "max_m": 0.2,
         "min_m": 1e-05, "final_rules": 7, "wall_s": 1.25, "message": ""},
        {"run_id": "b2", "gain": 2.0, "status": "failed", "rms_m": math.nan,
         "max_m": math.nan, "min_m": math.nan, "final_rules": 0, "wall_s": 0.5,
         "message": nasty},
    ]
    with appender(path, schema) as append:
        append(rows[0])
        assert [r["run_id"] for r in read_rows(path, schema)] == ["a1"]  # before the close
        append(rows[1])
    back = read_rows(path, schema)
    assert all(_same(a, b) for a, b in zip(rows, back, strict=True))
    with path.open("a") as f:  # a kill in the middle of a line
        f.write('"c3",0.5,"comp')
    assert [r["run_id"] for r in read_rows(path, schema)] == ["a1", "b2"]
    write_parquet(tmp_path / "results.parquet", back, schema)
    table = pq.read_table(tmp_path / "results.parquet")
    assert table.schema.equals(schema)
    assert table.column("message").to_pylist() == ["", nasty]
