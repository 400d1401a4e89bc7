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

__all__ = ["METRIC_COLUMNS", "TableError", "appender", "expected_cell", "read_rows",
           "read_table", "table_schema", "write_csv", "write_parquet"]

#: Columns after the swept ones, in this order.
METRIC_COLUMNS = ("status", "rms_m", "max_m", "min_m", "final_rules", "wall_s", "message")
_TEXT = ("run_id", "status", "message")
_METRICS_FLOAT = ("rms_m", "max_m", "min_m", "wall_s")
_STATUSES = ("completed", "failed", "interrupted")
#: Longest line of a results.csv read (a row is ~200 bytes; a message at most a few KiB).
_MAX_LINE_BYTES = 1 << 20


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

    from cosim.files import write_atomic

    write_atomic(path, lambda tmp: pacsv.write_csv(_table(rows, schema), tmp,
                                                   write_options=_options(True)))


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


class TableError(ValueError):
    """A results.csv that cannot be read as this study's table (the message names the line)."""


def read_rows(path: Path, schema: pa.Schema) -> list[dict[str, Any]]:
    """Read the complete rows of a results.csv (a torn last line is dropped).

    Raises
    ------
    TableError
        See :func:`read_table`.
    """
    return [row for _, row in read_table(path, schema)]


def read_table(path: Path, schema: pa.Schema) -> list[tuple[int, dict[str, Any]]]:
    """Read a results.csv: ``(line number, row)`` of every complete row, typed by ``schema``.

    The last line is dropped if it is incomplete and the file does not end with a newline (a
    row torn by a kill mid-write). Any other line that is not a row of the schema is damage,
    refused with the line's number: a cell that is not a number where one belongs, a status
    other than completed / failed / interrupted, a wrong cell count, a byte that is not UTF-8,
    a field over the csv module's 128 KiB limit. A missing file has no rows.

    Raises
    ------
    TableError
        If ``path`` is not a regular file, its header is not the schema's columns, or a line
        is damaged (the message names the file and the line).
    """
    import pyarrow as pa

    if not path.exists():
        return []
    if not path.is_file():
        raise TableError(f"{path}: not a regular file (a results table is a CSV file); move it "
                         "away or use another --out-dir")
    with path.open("rb") as fb:
        fb.seek(0, os.SEEK_END)
        size = fb.tell()
        if size:
            fb.seek(-1, os.SEEK_END)
        ends_whole = size == 0 or fb.read(1) == b"\n"
    header = schema.names
    types = {f.name: f.type for f in schema}
    status = header.index("status")
    raw: list[tuple[int, list[str]]] = []
    line_no = [0]

    def lines(fb: Any) -> Iterator[str]:
        # decoded line by line, so that a bad byte is blamed on its own line
        while chunk := fb.readline(_MAX_LINE_BYTES + 1):
            line_no[0] += 1
            if len(chunk) > _MAX_LINE_BYTES:
                raise TableError(f"{path} line {line_no[0]}: longer than {_MAX_LINE_BYTES} "
                                 "bytes; the table is damaged (fix or delete the line)")
            try:
                yield chunk.decode("utf-8")
            except UnicodeDecodeError:
                raise TableError(f"{path} line {line_no[0]}: a byte that is not UTF-8; the "
                                 "table is damaged (fix or delete the line)") from None

    with path.open("rb") as fb:
        reader = csv.reader(lines(fb))
        try:
            for cells in reader:
                raw.append((line_no[0], cells))
        except csv.Error as exc:
            raise TableError(f"{path} line {line_no[0]}: {exc}; the table is damaged (fix "
                             "or delete the line)") from None
    if not raw:
        return []
    if raw[0][1] != header:
        raise TableError(f"{path}: its columns are not this study's "
                         f"({', '.join(raw[0][1])[:300]}); use another --out-dir")
    rows = []
    for i, (line, cells) in enumerate(raw[1:], start=1):
        try:
            if len(cells) != len(header):
                raise ValueError(f"{len(cells)} cells for {len(header)} columns")
            if cells[status] not in _STATUSES:
                raise ValueError(f"status {cells[status][:40]!r} is none of "
                                 f"{', '.join(_STATUSES)}")
            rows.append((line, _typed(header, cells, types, pa)))
        except ValueError as exc:
            if i == len(raw) - 1 and not ends_whole:
                break  # torn by a kill mid-write: the run is redone
            raise TableError(f"{path} line {line}: {exc}; the table is damaged (fix or delete "
                             "the line; a deleted row's run is redone)") from None
    return rows


def _typed(header: Sequence[str], cells: Sequence[str], types: Mapping[str, Any],
           pa: Any) -> dict[str, Any]:
    def number(k: str, v: str, conv: Any) -> Any:
        try:
            return conv(v)
        except ValueError:
            raise ValueError(f"{k} = {v[:40]!r} is not a number") from None

    typed: dict[str, Any] = {}
    for k, v in zip(header, cells, strict=True):
        if k in _TEXT:
            typed[k] = v
        elif k in _METRICS_FLOAT:
            typed[k] = number(k, v, float) if v else math.nan
        elif k == "final_rules":
            typed[k] = number(k, v, int)
        elif types[k] == pa.float64():
            typed[k] = number(k, v, float) if v else None
        elif types[k] == pa.int64():
            typed[k] = number(k, v, int) if v else None
        else:
            typed[k] = _parse_cell(v)
    return typed


def write_parquet(path: Path, rows: Sequence[Mapping[str, Any]], schema: pa.Schema) -> None:
    """Write the rows (dicts with the schema's keys) as a Parquet table of ``schema``."""
    import pyarrow.parquet as pq

    from cosim.files import write_atomic

    write_atomic(path, lambda tmp: pq.write_table(_table(rows, schema), tmp))


def expected_cell(value: Any, type_: Any) -> Any:
    """Return a swept value as :func:`read_table` gives it back from a column of ``type_``."""
    import pyarrow as pa

    if value is None:
        return None
    if type_ == pa.string():
        return _text(value)
    if type_ == pa.float64():
        return float(value)
    return value
