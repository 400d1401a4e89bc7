"""The study surfaces of the seeded fuzz campaign (``fuzz_campaign.py --studies N --resumes N``).

Study cases: a valid study with 1-3 random mutations (tables of the wrong type, keys from a
pool with reserved column names, empty parts, NULs and overlapping keys, wildcards, scales
over tables, extreme values and run counts, deep nesting, a base that is missing, a folder,
``/dev/zero``, the study itself or a table), then ``load_study``. It must load or raise a
one-line :class:`~cosim.study.StudyError`.

Resume cases: a finished study's folder with one damage to ``results.csv`` or
``study.toml`` (byte flips, truncation, lines duplicated, dropped, swapped or edited, a huge
field, a byte that is not UTF-8, a row of another study, a folder in the file's place),
then the resume checks (:func:`cosim.study.check_copy`, :func:`cosim.study.resumable_rows`)
and, when nothing would run, ``auv-cosim sweep`` itself. A refusal is one line (exit 2); an
accepted table has each run once, with the swept values of the run its id names.
"""

from __future__ import annotations

import copy
import io
import os
import shutil
import tempfile
import time
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from fuzz_campaign import Deep, Tally, _cli, _guard, _one_line_error, to_toml
from study_helpers import BASE as STUDY_BASE


def _without_header(stderr: str) -> str:
    """stderr without sweep's first line ("study NAME: N runs -> DIR"), said before checks."""
    lines = stderr.splitlines(keepends=True)
    return "".join(lines[1:]) if lines and lines[0].startswith("study ") else stderr

KEYS = (
    "controller.kind", "controller.options.gamma_w", "controller", "current.speed_kn",
    "current", "plant.parameters.m", "plant.parameters.r_g.x", "plant.parameters.D_0[*]",
    "plant.parameters.*", "plant.parameters", "plant.parameters.", "trajectory.radius",
    "trajectory.geometry.length", "h", "duration", "seed", "status", "rms_m", "run_id",
    "message", "draw", "controller.kind.", "current..speed_kn", ".h", "", "x\x00y",
    "plant.parameters.nosuch", "start.eta0",
)
VALUES: tuple[Any, ...] = (
    0.5, 2.0, -1.0, 0.0, 1e308, float("inf"), float("nan"), "pd", "adaptive", True, 3,
    {"kind": "pd"}, [1.0, 2.0], [], 2**63 - 1,
)


def _value(rng: np.random.Generator) -> Any:
    if rng.integers(0, 8) == 0:
        return Deep(int(rng.choice([3, 65, 1000])))
    return copy.deepcopy(VALUES[int(rng.integers(0, len(VALUES)))])


def _table(rng: np.random.Generator) -> dict[str, Any]:
    t: dict[str, Any] = {}
    if rng.integers(0, 3):
        t["key"] = str(rng.choice(KEYS))
    else:
        t["keys"] = [str(rng.choice(KEYS)) for _ in range(int(rng.integers(0, 3)))]
    if rng.integers(0, 2):
        t["name"] = str(rng.choice(KEYS))
    t["values"] = [_value(rng) for _ in range(int(rng.integers(0, 3)))]
    if rng.integers(0, 3) == 0:
        t["scale"] = bool(rng.integers(0, 2)) if rng.integers(0, 4) else "yes"
    if rng.integers(0, 5) == 0:
        t["labels"] = ["a"] * int(rng.integers(0, 3))
    return t


def mutate_study(rng: np.random.Generator, base_choices: list[Any]) -> tuple[dict[str, Any], str]:
    """Return a study's data after 1-3 mutations and their kinds."""
    d: dict[str, Any] = {"name": "fuzz", "base": "base.toml",
                         "axis": [{"key": "plant.parameters.m", "values": [4000.0, 5000.0]}]}
    kinds = []
    for _ in range(int(rng.integers(1, 4))):
        op = int(rng.integers(0, 7))
        if op in (0, 1):
            name = ("axis", "vary")[op]
            if not isinstance(d.get(name), list):
                d[name] = []
            d[name].append(_table(rng))
            kinds.append(name)
        elif op == 2:
            n = rng.choice([1, 2, 0, -1, 10**5, 10**8, 10**11, 2**63 - 1])
            d["random"] = {"n": int(n), "seed": int(rng.integers(-1, 3)), "keys": {
                str(rng.choice(KEYS)): {str(rng.choice(["uniform", "normal", "gauss"])):
                                        [float(rng.uniform(0, 1)), float(rng.uniform(1, 2))]}}}
            kinds.append("random")
        elif op == 3:
            d["base"] = base_choices[int(rng.integers(0, len(base_choices)))]
            kinds.append("base")
        elif op == 4:
            d[str(rng.choice(["axis", "vary", "random", "duration", "name"]))] = _value(rng)
            kinds.append("type_swap")
        elif op == 5:
            d["duration"] = _value(rng)
            kinds.append("duration")
        else:
            d[str(rng.choice(["bogus", "axes", "base."]))] = 1
            kinds.append("unknown_key")
    return d, "+".join(kinds)


def study_campaign(n: int, seed: int, workdir: Path, base_text: str) -> Tally:
    """Mutate a study ``n`` times; check that ``load_study`` loads it or refuses in one line."""
    from cosim.study import StudyError, load_study

    rng = np.random.default_rng(seed)
    (workdir / "base.toml").write_text(base_text)
    (workdir / "adir").mkdir(exist_ok=True)
    base_table = tomllib.loads(base_text)
    choices: list[Any] = ["base.toml", "missing.toml", "adir", "/dev/zero", "case.toml",
                          "base\x00.toml", base_table, {"trajectory": "x"}, 5, ""]
    tally = Tally()
    for i in range(n):
        data, kinds = mutate_study(rng, choices)
        path = workdir / "case.toml"
        try:
            path.write_text(to_toml(data).replace("\x00", "\\u0000"))
        except (TypeError, ValueError):
            continue
        label = f"study case {i} ({kinds}): {path.read_text()[:300]!r}"

        def load(path: Path = path, label: str = label) -> str:
            try:
                # numpy's overflow warning for a huge parameter in the stability bound's mass
                # matrix is not the outcome; the refusal that follows it is
                with np.errstate(over="ignore", invalid="ignore"):
                    s = load_study(path)
            except StudyError as exc:
                if "\n" in str(exc) or not str(exc):
                    tally.bad.append(f"{label}: not a one-line message: {exc!r}")
                return "load_study: refused"
            cols = set(s.columns)
            if cols & {"run_id", "status", "rms_m", "max_m", "min_m", "final_rules", "wall_s",
                       "message"}:
                tally.bad.append(f"{label}: a swept column takes a results column's name")
            return "load_study: ok"

        _guard(tally, label, load)
    return tally


# -- resume files ----------------------------------------------------------------------------


def damage_folder(folder: Path, rng: np.random.Generator) -> str:
    """Apply one damage to the results.csv or study.toml of ``folder``; return its kind."""
    csv, toml = folder / "results.csv", folder / "study.toml"
    kind = str(rng.choice(["flip", "flip", "truncate", "dup_line", "drop_line", "swap_lines",
                           "edit_cell", "huge_field", "non_utf8", "foreign_id", "status",
                           "csv_dir", "toml_flip", "toml_dir", "toml_other"]))
    data = csv.read_bytes()
    lines = data.split(b"\n")
    body = list(range(1, len(lines) - 1))
    if kind == "flip":
        b = bytearray(data)
        for _ in range(int(rng.integers(1, 4))):
            b[int(rng.integers(0, len(b)))] ^= int(rng.integers(1, 256))
        csv.write_bytes(bytes(b))
    elif kind == "truncate":
        csv.write_bytes(data[: int(rng.integers(0, len(data)))])
    elif kind in ("dup_line", "drop_line", "swap_lines", "edit_cell", "huge_field", "non_utf8",
                  "foreign_id", "status"):
        i = int(rng.choice(body))
        cells = lines[i].split(b",")
        if kind == "dup_line":
            lines.insert(i, lines[i])
        elif kind == "drop_line":
            del lines[i]
        elif kind == "swap_lines" and len(body) > 1:
            j = int(rng.choice([x for x in body if x != i]))
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == "edit_cell":
            c = int(rng.integers(0, len(cells)))
            cells[c] = rng.choice([b"1.5", b"abc", b"", b'"x"', b"nan", b"-0", b"1e999"])
        elif kind == "huge_field":
            cells[-1] = b'"' + b"y" * int(rng.choice([100_000, 200_000, 2_000_000])) + b'"'
        elif kind == "non_utf8":
            cells[-1] = b'"\xc3\x28"'
        elif kind == "foreign_id":
            cells[0] = b'"0123456789abcdef"'
        else:
            cells[2 if len(cells) > 2 else 0] = b'"interrupted"' if rng.integers(0, 2) \
                else b'"maybe"'
        if kind in ("edit_cell", "huge_field", "non_utf8", "foreign_id", "status"):
            lines[i] = b",".join(cells)
        csv.write_bytes(b"\n".join(lines))
    elif kind == "csv_dir":
        csv.unlink()
        csv.mkdir()
    elif kind == "toml_flip":
        b = bytearray(toml.read_bytes())
        b[int(rng.integers(0, len(b)))] ^= int(rng.integers(1, 256))
        toml.write_bytes(bytes(b))
    elif kind == "toml_dir":
        toml.unlink()
        toml.mkdir()
    else:  # another study's copy
        toml.write_text(toml.read_text().replace("5000.0", "5100.0"))
    return kind


def resume_campaign(n: int, seed: int, folder: Path, study_path: Path, workdir: Path) -> Tally:
    """Damage a finished study's folder ``n`` times; check the resume and ``sweep``."""
    from cosim.study import (
        StudyError,
        check_copy,
        expected_cell,
        load_study,
        resumable_rows,
        table_schema,
    )

    rng = np.random.default_rng(seed)
    study = load_study(study_path)
    schema = table_schema(study.columns, [r.values for r in study.runs])
    runs = {r.run_id: r for r in study.runs}
    types = {f.name: f.type for f in schema}
    tally = Tally()
    for i in range(n):
        case = workdir / f"resume{i}"
        refused: list[bool] = []
        shutil.copytree(folder, case)
        kind = damage_folder(case, rng)
        label = f"resume case {i} ({kind})"

        def check(case: Path = case, label: str = label, kind: str = kind,
                  refused: list[bool] = refused) -> str:
            log = io.StringIO()
            try:
                check_copy(study, case)
                rows = resumable_rows(study, case / "results.csv", schema,
                                      lambda m: log.write(m + "\n"))
            except StudyError as exc:
                if "\n" in str(exc):
                    tally.bad.append(f"{label}: message of several lines: {exc}")
                refused.append(True)
                return f"resume: refused ({kind})"
            ids = [r["run_id"] for r in rows]
            if len(ids) != len(set(ids)) or not set(ids) <= set(runs):
                tally.bad.append(f"{label}: accepted a duplicate or foreign run: {ids}")
            for r in rows:
                if any(r[c] != expected_cell(runs[r["run_id"]].values[c], types[c])
                       for c in study.columns):
                    tally.bad.append(f"{label}: accepted a row with another run's values")
            todo = len(runs) - len(rows)
            if todo == 0:  # nothing to run: the command itself, in this process
                rc, _out, err = _cli(["sweep", str(study_path), "--out-dir", str(case),
                                      "--record", "none"])
                if rc != 0:
                    tally.bad.append(f"{label}: accepted, then sweep exit {rc}: {err!r}")
            elif not log.getvalue() and kind in ("dup_line", "foreign_id", "non_utf8",
                                                 "huge_field"):
                tally.bad.append(f"{label}: {todo} runs to redo without a word")
            return f"resume: accepted, {todo} to run ({kind})"

        _guard(tally, label, check)

        def cli(case: Path = case, label: str = label) -> str:
            rc, _out, err = _cli(["sweep", str(study_path), "--out-dir", str(case),
                                  "--record", "none"])
            if rc != 2 or not _one_line_error(_without_header(err)):
                tally.bad.append(f"{label}: sweep exit {rc}, stderr {err!r}")
            return f"sweep: exit {rc}"

        if refused and i % 3 == 0:  # the command refuses it the same way, in one line
            _guard(tally, label, cli)
        shutil.rmtree(case, ignore_errors=True)
    return tally


BASE = STUDY_BASE.format(duration=2.0)
STUDY = 'name = "f"\nbase = "base.toml"\n[[axis]]\nkey = "plant.parameters.m"\n' \
        'values = [4000.0, 5000.0, 6000.0]\n'


def finished_folder(workdir: Path) -> tuple[Path, Path]:
    """Run a 3-run study of 2 s runs on one Dask worker; return (its folder, the study)."""
    from cosim.study import load_study, run_study

    (workdir / "base.toml").write_text(BASE)
    study_path = workdir / "study.toml"
    study_path.write_text(STUDY)
    folder = workdir / "finished"
    rows = run_study(load_study(study_path), folder, workers=1, record="none",
                     log=lambda m: None)
    assert all(r["status"] == "completed" for r in rows), rows
    (folder / "rms.png").unlink()  # not a resume file; keeps the case copies small
    return folder, study_path


def run_study_campaigns(n_studies: int, n_resumes: int, seed: int,
                        report: Callable[[str, Tally], None]) -> list[Tally]:
    """Run both study surfaces in a scratch folder and report their counts."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        cwd = os.getcwd()
        os.chdir(work)
        try:
            t0 = time.perf_counter()
            (work / "studies").mkdir()
            st = study_campaign(n_studies, seed, work / "studies", BASE)
            t1 = time.perf_counter()
            (work / "resumes").mkdir()
            folder, study_path = finished_folder(work / "resumes")
            rs = resume_campaign(n_resumes, seed, folder, study_path, work / "resumes")
            t2 = time.perf_counter()
        finally:
            os.chdir(cwd)
    report(f"studies ({n_studies} cases, seed {seed}, {t1 - t0:.1f} s)", st)
    report(f"resume files ({n_resumes} cases, seed {seed}, {t2 - t1:.1f} s)", rs)
    return [st, rs]
