"""The results table of a study: ``results.csv``, appended run by run, and ``results.parquet``.

One row per run: ``run_id``, one column per swept key, then :data:`METRIC_COLUMNS`. The CSV
is the table of record: a row is appended and flushed as each run finishes, so a study
killed at any moment keeps every finished run, and the same command resumes from the rows
it finds (a torn last line is dropped). Both files are written by pyarrow with one schema
(:func:`table_schema`): text columns quoted, numbers as pyarrow writes them (the shortest
digits that read back to the same double: ``1`` for 1.0, ``0.00001`` for 1e-05, ``nan``).
A table written by the earlier hand-written CSV writer (text unquoted, Python's ``repr``
of floats) reads back the same.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pyarrow as pa

__all__ = ["METRIC_COLUMNS", "appender", "read_rows", "table_schema", "write_csv",
           "write_parquet"]

#: Columns after the swept ones, in this order.
METRIC_COLUMNS = ("status", "rms_m", "max_m", "min_m", "final_rules", "wall_s", "message")
_TEXT = ("run_id", "status", "message")
_METRICS_FLOAT = ("rms_m", "max_m", "min_m", "wall_s")
_STATUSES = ("completed", "failed", "interrupted")


def _column_type(values: Sequence[Any]) -> pa.DataType:
    """Return the type of a swept column from its values (None fits any; mixed: text)."""
    import pyarrow as pa

    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.bool_()
    numbers = [v for v in present if isinstance(v, int | float) and not isinstance(v, bool)]
    if len(numbers) == len(present) and present:
        return pa.int64() if all(isinstance(v, int) for v in numbers) else pa.float64()
    return pa.string()


def table_schema(columns: Sequence[str], runs_values: Sequence[Mapping[str, Any]]) -> pa.Schema:
    """Return the table's schema: ``run_id``, the swept columns, :data:`METRIC_COLUMNS`.

    A swept column's type comes from its values in every run (``runs_values``, one mapping
    of column -> value per run): bool, int64, float64, or text when they are mixed.
    """
    import pyarrow as pa

    fields = [pa.field("run_id", pa.string())]
    fields += [pa.field(c, _column_type([v.get(c) for v in runs_values])) for c in columns]
    fields += [pa.field("status", pa.string())]
    fields += [pa.field(c, pa.float64()) for c in ("rms_m", "max_m", "min_m")]
    fields += [pa.field("final_rules", pa.int64()), pa.field("wall_s", pa.float64()),
               pa.field("message", pa.string())]
    return pa.schema(fields)


def _text(v: Any) -> str | None:
    if v is None:
        return None
    return repr(v) if isinstance(v, float) else str(v)


def _table(rows: Sequence[Mapping[str, Any]], schema: pa.Schema) -> pa.Table:
    """Return the rows as a table of ``schema`` (a text column takes any value as text)."""
    import pyarrow as pa

    arrays = []
    for f in schema:
        values = [r.get(f.name) for r in rows]
        if f.type == pa.string():
            values = [_text(v) for v in values]
        arrays.append(pa.array(values, type=f.type))
    return pa.Table.from_arrays(arrays, schema=schema)


def _options(header: bool) -> Any:
    import pyarrow.csv as pacsv

    return pacsv.WriteOptions(include_header=header, quoting_style="needed")


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]], schema: pa.Schema) -> None:
    """Write the header and ``rows`` to ``path`` (a new file, then renamed over the old)."""
    import pyarrow.csv as pacsv

    tmp = path.with_name(path.name + ".tmp")
    pacsv.write_csv(_table(rows, schema), tmp, write_options=_options(True))
    os.replace(tmp, path)


@contextmanager
def appender(path: Path, schema: pa.Schema) -> Iterator[Any]:
    """Yield ``append(row)``, which adds one row to the CSV at ``path`` and flushes it."""
    import pyarrow.csv as pacsv

    with path.open("ab") as f, pacsv.CSVWriter(f, schema, write_options=_options(False)) as w:

        def append(row: Mapping[str, Any]) -> None:
            w.write_table(_table([row], schema))
            f.flush()

        yield append


def _parse_cell(text: str) -> Any:
    if text == "":
        return None
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return {"True": True, "False": False, "true": True, "false": False}.get(text, text)


def read_rows(path: Path, schema: pa.Schema) -> list[dict[str, Any]]:
    """Read the complete rows of a results.csv (a torn last line is dropped).

    Raises
    ------
    ValueError
        If the file's columns are not the schema's (the message names the file).
    """
    import pyarrow as pa

    if not path.is_file():
        return []
    with path.open(newline="") as f:
        lines = list(csv.reader(f))
    if not lines:
        return []
    header = schema.names
    if lines[0] != header:
        raise ValueError(f"{path}: its columns are not this study's ({', '.join(lines[0])}); "
                         "use another --out-dir")
    types = {f.name: f.type for f in schema}
    status = header.index("status")
    rows = []
    for cells in lines[1:]:
        if len(cells) != len(header) or cells[status] not in _STATUSES:
            continue
        typed: dict[str, Any] = {}
        for k, v in zip(header, cells, strict=True):
            if k in _TEXT:
                typed[k] = v
            elif k in _METRICS_FLOAT:
                typed[k] = float(v) if v else math.nan
            elif k == "final_rules":
                typed[k] = int(v)
            elif types[k] == pa.float64():
                typed[k] = float(v) if v else None
            else:
                typed[k] = _parse_cell(v)
        rows.append(typed)
    return rows


def write_parquet(path: Path, rows: Sequence[Mapping[str, Any]], schema: pa.Schema) -> None:
    """Write the rows (dicts with the schema's keys) as a Parquet table of ``schema``."""
    import pyarrow.parquet as pq

    pq.write_table(_table(rows, schema), path)
