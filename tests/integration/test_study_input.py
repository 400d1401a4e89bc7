"""Hostile study files: refused on load in one line naming the key (exit 2), nothing run.

Each test is a class of failure: a column name an axis may not take, a key swept twice, a
run count over the limit, input that is not a regular file, and the loader's former
tracebacks (nesting depth, a NUL byte, a trailing dot, a scale over a table, a base that is
a study, an output folder through a file).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from study_helpers import BASE as STUDY_BASE
from study_helpers import env_with_root

from cosim import cli
from cosim.study import RESERVED_COLUMNS, StudyError, load_study
from cosim.study import spec as study_spec

ROOT = Path(__file__).resolve().parents[2]

BASE = STUDY_BASE.format(duration=3.0)


def write_study(d: Path, body: str, base: str = "base.toml") -> Path:
    (d / "base.toml").write_text(BASE)
    path = d / "study.toml"
    path.write_text(f'name = "t"\nbase = "{base}"\n' + body)
    return path


def refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run the CLI in this process; return its one error line (exit 2, nothing written)."""
    rc = cli.main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("auv-cosim: error: "), err
    return lines[0]


def sweep_refused(path: Path, capsys: pytest.CaptureFixture[str], out: Path | None = None) -> str:
    out = out or path.parent / "out"
    line = refused(["sweep", str(path), "--out-dir", str(out)], capsys)
    assert not (out / "results.csv").exists()
    return line


# -- 17.5: study columns --------------------------------------------------------------------


@pytest.mark.parametrize("table", ["axis", "vary"])
@pytest.mark.parametrize("column", RESERVED_COLUMNS)
def test_an_axis_named_like_a_results_column_is_refused(fmu_file: Path, tmp_path: Path, capsys,
                                                        table: str, column: str) -> None:
    path = write_study(tmp_path, f'[[{table}]]\nname = "{column}"\nkey = "plant.parameters.m"\n'
                                 'values = [5000.0]\n')
    line = sweep_refused(path, capsys)
    assert f"{table}[0].name: '{column}' is a column of every results table" in line


def test_a_key_named_like_a_results_column_is_refused_as_the_column(fmu_file: Path,
                                                                   tmp_path: Path,
                                                                   capsys) -> None:
    # without a name the key is the column: "status" is no scenario key, but the column
    # check comes first and names it
    path = write_study(tmp_path, '[[axis]]\nkey = "status"\nvalues = [1.0]\n')
    assert "axis[0].name: 'status' is a column" in sweep_refused(path, capsys)


# every pair of the three kinds of table, on the same key or on a key and its table
SETTERS = {
    "axis": '[[axis]]\nkey = "{key}"\nvalues = [{value}]\n',
    "vary": '[[vary]]\nkey = "{key}"\nvalues = [{value}]\n',
    "random": '[random]\nn = 2\n[random.keys]\n"{key}" = {{ uniform = [0.1, 0.9] }}\n',
}


@pytest.mark.parametrize(("first", "second"), [("axis", "vary"), ("axis", "random"),
                                               ("vary", "random"), ("axis", "axis"),
                                               ("vary", "vary")])
def test_a_key_swept_by_two_tables_is_refused_naming_it(fmu_file: Path, tmp_path: Path, capsys,
                                                        first: str, second: str) -> None:
    key = "current.speed_kn"
    body = SETTERS[first].format(key=key, value="0.3") + SETTERS[second].format(
        key=key, value="0.6")
    if first == second:  # two tables of one kind need two column names
        body = body.replace(f'key = "{key}"\n', f'key = "{key}"\nname = "a"\n', 1)
    line = sweep_refused(write_study(tmp_path, body), capsys)
    assert f"{key}: also set by" in line and "(the same key)" in line


def test_a_key_inside_a_swept_table_is_refused(fmu_file: Path, tmp_path: Path, capsys) -> None:
    path = write_study(tmp_path, '[[axis]]\nkey = "controller"\nvalues = [{kind = "pd"}]\n'
                                 '[[vary]]\nkey = "controller.kind"\nvalues = ["adaptive"]\n')
    line = sweep_refused(path, capsys)
    assert "vary[0]: controller.kind: also set by axis[0] (controller and controller.kind " \
           "overlap)" in line


def test_a_wildcard_that_reaches_a_swept_key_is_refused(fmu_file: Path, tmp_path: Path,
                                                        capsys) -> None:
    path = write_study(tmp_path, '[[axis]]\nname = "d"\nkeys = ["plant.parameters.D_0[*]"]\n'
                                 'scale = true\nvalues = [2.0]\n'
                                 '[[vary]]\nkey = "plant.parameters.D_0[3]"\nvalues = [1.0]\n')
    assert "plant.parameters.D_0[3]: also set by axis[0]" in sweep_refused(path, capsys)


# -- 17.10: the run count before any draw; the file's size -------------------------------


@pytest.mark.parametrize("n", [10**8, 10**11, 2**62])
def test_random_n_over_the_run_limit_is_refused_before_drawing(fmu_file: Path, tmp_path: Path,
                                                               capsys, monkeypatch,
                                                               n: int) -> None:
    def no_draws(*a: object) -> None:
        raise AssertionError("drew numbers before checking the run count")

    monkeypatch.setattr(study_spec.np.random, "default_rng", no_draws)
    path = write_study(tmp_path, f'[random]\nn = {n}\n[random.keys]\n'
                                 '"current.speed_kn" = {{ uniform = [0.1, 0.9] }}\n'
                                 .replace("{{", "{").replace("}}", "}"))
    line = sweep_refused(path, capsys)
    assert f"random.n: 1 points x {n} draws = {n} runs; a study is limited to 100000" in line


def test_a_grid_over_the_run_limit_names_the_axes(fmu_file: Path, tmp_path: Path,
                                                  capsys) -> None:
    values = ", ".join(str(4000.0 + i) for i in range(400))
    path = write_study(tmp_path, f'[[axis]]\nkey = "plant.parameters.m"\nvalues = [{values}]\n'
                                 f'[[axis]]\nkey = "current.speed_kn"\nvalues = [{values}]\n')
    assert "axis: 160000 points x 1 draws" in sweep_refused(path, capsys)


def test_a_study_file_over_the_size_limit_is_refused_unread(tmp_path: Path, capsys) -> None:
    path = tmp_path / "big.toml"
    with path.open("wb") as f:
        f.truncate(study_spec.MAX_STUDY_BYTES + 1)  # sparse: no disk used
    line = sweep_refused(path, capsys)
    assert f"is {study_spec.MAX_STUDY_BYTES + 1} bytes; the limit is " \
           f"{study_spec.MAX_STUDY_BYTES} (MAX_STUDY_BYTES)" in line


# -- 17.12: only regular files are read ------------------------------------------------------


def _cli_subprocess(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    # a subprocess with a timeout: a FIFO that is opened would block forever
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True,
                          text=True, env=env_with_root(), timeout=120, cwd=cwd)


@pytest.mark.parametrize("kind", ["dev_zero", "fifo", "directory"])
@pytest.mark.parametrize("where", ["study", "base"])
def test_a_study_or_base_that_is_not_a_regular_file_is_refused(fmu_file: Path, tmp_path: Path,
                                                               kind: str, where: str) -> None:
    if kind == "dev_zero":
        target = Path("/dev/zero")
    elif kind == "fifo":
        target = tmp_path / "fifo"
        os.mkfifo(target)
    else:
        target = tmp_path / "adir"
        target.mkdir()
    study = target if where == "study" else write_study(tmp_path, "", base=str(target))
    r = _cli_subprocess("sweep", str(study), "--out-dir", str(tmp_path / "out"), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "not a regular file" in r.stderr, r.stderr


# -- 17.13: the loader's former tracebacks ---------------------------------------------------


@pytest.mark.parametrize(("body", "base", "message"), [
    # nesting deeper than tomllib's recursion
    ("x = " + "[" * 3000 + "]" * 3000 + "\n", "base.toml", "nested too deeply"),
    ("", "base\\u0000.toml", "base: 'base\\x00.toml' holds a NUL character"),
    ('[[axis]]\nkey = "controller.kind."\nvalues = ["pd"]\n', "base.toml",
     "axis[0]: 'controller.kind.': not a dotted scenario key"),
    ('[[vary]]\nkey = "current..speed_kn"\nvalues = [0.2]\n', "base.toml",
     "vary[0]: 'current..speed_kn': not a dotted scenario key"),
    ('[random]\nn = 2\n[random.keys]\n"current.speed_kn." = { uniform = [0.1, 0.2] }\n',
     "base.toml", "random.keys.current.speed_kn.: 'current.speed_kn.': not a dotted"),
    ('[[axis]]\nkey = "plant.parameters"\nscale = true\nvalues = [2.0]\n', "base.toml",
     "plant.parameters: a scale needs a numeric value of the key in the base scenario"),
    ('[[axis]]\nkey = "plant.parameters."\nvalues = [2.0]\n', "base.toml",
     "not a dotted scenario key"),
    ('[[axis]]\nname = "all"\nkeys = ["plant.parameters.*"]\nscale = true\nvalues = [2.0]\n',
     "base.toml", "a scale needs a numeric value of the key in the base scenario"),
    ("", "study.toml", "base: 'study.toml' is this study file; name a scenario file"),
    ("", "other.toml", "base: 'other.toml' is a study file"),
])
def test_loader_errors_are_one_line(fmu_file: Path, tmp_path: Path, capsys, body: str,
                                    base: str, message: str) -> None:
    (tmp_path / "other.toml").write_text('base = "base.toml"\n[[axis]]\nkey = "h"\n'
                                         'values = [0.01]\n')
    assert message in sweep_refused(write_study(tmp_path, body, base=base), capsys)


@pytest.mark.parametrize("command", ["sweep", "paper"])
@pytest.mark.parametrize("through", ["afile", "afile/sub"])
def test_an_out_dir_through_a_file_is_refused(fmu_file: Path, tmp_path: Path, capsys,
                                              command: str, through: str) -> None:
    (tmp_path / "afile").write_text("not a folder")
    out = tmp_path / through
    argv = ([command, str(write_study(tmp_path, '[[axis]]\nkey = "h"\nvalues = [0.01]\n'))]
            if command == "sweep" else [command, "--quick"]) + ["--out-dir", str(out)]
    line = refused(argv, capsys)
    assert f"--out-dir: {out}" in line and ("is not a folder" in line
                                            or "runs through a file" in line)
    assert (tmp_path / "afile").read_text() == "not a folder"


def test_seeded_random_study_keys_never_give_a_traceback(fmu_file: Path, tmp_path: Path) -> None:
    """Random dotted keys (empty parts, trailing dots, '*', NULs): a StudyError or a study."""
    rng = np.random.default_rng(17)
    atoms = ["controller", "kind", "options", "gamma_w", "plant", "parameters", "m", "*",
             "current", "speed_kn", "", "r_g", "x", "\x00", "h", "trajectory", "geometry"]
    outcomes = {"refused": 0, "loaded": 0}
    for _ in range(60):
        key = ".".join(str(rng.choice(atoms)) for _ in range(int(rng.integers(1, 5))))
        table = str(rng.choice(["axis", "vary"]))
        scale = "true" if rng.integers(0, 2) else "false"
        body = (f'[[{table}]]\nname = "c"\nkeys = [{key!r}]\nscale = {scale}\n'
                'values = [2.0]\n').replace("'", '"').replace("\x00", "\\u0000")
        path = write_study(tmp_path, body)
        try:
            load_study(path)
            outcomes["loaded"] += 1
        except StudyError as exc:
            assert "\n" not in str(exc) and str(exc), (key, exc)
            outcomes["refused"] += 1
    assert outcomes["refused"] > 30, outcomes


def test_fuzz_study_files(fmu_file: Path, tmp_path: Path, monkeypatch) -> None:
    """The campaign's study surface at the suite's size (stand-alone: fuzz_campaign.py)."""
    from fuzz_campaign import _report
    from fuzz_study import BASE as FUZZ_BASE
    from fuzz_study import study_campaign

    monkeypatch.chdir(tmp_path)
    tally = study_campaign(300, 1, tmp_path, FUZZ_BASE)
    _report("studies (300 cases, seed 1)", tally)
    assert not tally.bad, tally.bad[:3]
    assert tally.outcomes["load_study: refused"] > 200 and tally.outcomes["load_study: ok"] > 0
