"""A results folder a user can share, keep and hand on (`auv-cosim sweep ... --out-dir DIR`).

One study's folder: a second sweep on it is refused while the first holds its lock, its
files are renamed into place, the rows found on resume are checked against their run ids
(damage, duplicates, edits and foreign rows refused naming the line, never dropped), a
changed study is refused, a failing disk is one line and exit 1, DIR/study.toml reruns from
anywhere, and the committed results/robustness resumes with nothing to do.
"""

from __future__ import annotations

import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from study_helpers import BASE, env_with_root

from cosim import cli
from cosim.study import LOCK_NAME, load_study, run_study
from cosim.study import runs as study_runs

ROOT = Path(__file__).resolve().parents[2]

MASSES = '[[axis]]\nkey = "plant.parameters.m"\nvalues = [{values}]\n'


def write_study(d: Path, values: str = "4000.0, 5000.0, 6000.0", duration: float = 3.0,
                name: str = "study.toml") -> Path:
    (d / "base.toml").write_text(BASE.format(duration=duration))
    path = d / name
    path.write_text('name = "t"\nbase = "base.toml"\n' + MASSES.format(values=values))
    return path


def cli_run(*args: str, cwd: Path | None = None, **kw) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True,
                          text=True, env=env_with_root(), timeout=600, cwd=cwd, **kw)


@pytest.fixture(scope="module")
def done_folder(tmp_path_factory: pytest.TempPathFactory, fmu_file: Path) -> Path:
    """A finished 3-run study: its folder (study.toml, results.csv, results.parquet)."""
    d = tmp_path_factory.mktemp("done")
    path = write_study(d)
    r = cli_run("sweep", str(path), "--out-dir", str(d / "out"), "--workers", "1",
                "--record", "none")
    assert r.returncode == 0, r.stderr
    return d


def copy_of(done: Path, tmp_path: Path) -> Path:
    d = tmp_path / "study"
    shutil.copytree(done, d)
    return d


def sweep_inproc(study: Path, out: Path, capsys: pytest.CaptureFixture[str],
                 *more: str) -> tuple[int, str, str]:
    rc = cli.main(["sweep", str(study), "--out-dir", str(out), "--workers", "1",
                   "--record", "none", *more])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def one_error_line(err: str) -> str:
    lines = [x for x in err.strip().splitlines() if x.startswith("auv-cosim: ")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# -- 17.8: one writer per folder; files renamed into place ---------------------------------


def test_a_second_sweep_on_a_folder_in_use_is_refused(fmu_file: Path, tmp_path: Path) -> None:
    path = write_study(tmp_path, "4000.0, 4500.0, 5000.0, 5500.0", duration=60.0)
    out = tmp_path / "out"
    args = [sys.executable, "-m", "cosim.cli", "sweep", str(path), "--out-dir", str(out),
            "--workers", "1", "--record", "none"]
    first = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=env_with_root())
    try:
        deadline = time.monotonic() + 300
        while not (out / LOCK_NAME).exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        # two more, at once, while the first runs: both refused, nothing written
        seconds = [subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    text=True, env=env_with_root()) for _ in range(2)]
        for p in seconds:
            _, err = p.communicate(timeout=300)
            assert p.returncode == 2, err
            line = one_error_line(err)
            assert f"--out-dir: {out} is in use by another auv-cosim sweep or paper" in line
            assert f"(pid {first.pid})" in line
        still_running = first.poll() is None
        out1, err1 = first.communicate(timeout=600)
    finally:
        if first.poll() is None:
            first.kill()
    assert still_running  # the refusals happened while the first held the folder
    assert first.returncode == 0, err1
    assert "4 runs: 4 completed, 0 failed" in out1
    rows = (out / "results.csv").read_text().splitlines()[1:]
    assert len(rows) == 4 and len({r.split(",")[0] for r in rows}) == 4
    assert not (out / LOCK_NAME).exists()  # released and removed
    assert not list(out.glob(".*tmp*"))  # no temporary file left behind


def test_a_reader_never_sees_a_half_written_study_file(done_folder: Path, tmp_path: Path,
                                                       capsys) -> None:
    d = copy_of(done_folder, tmp_path)
    out = d / "out"
    stop = threading.Event()
    seen: dict[str, int] = {"parquet": 0, "toml": 0, "png": 0}
    bad: list[str] = []

    def read_all() -> None:  # another process's view: open by name, read whole
        while not stop.is_set():
            try:
                pq.read_table(out / "results.parquet")
                seen["parquet"] += 1
                tomllib.loads((out / "study.toml").read_text())
                seen["toml"] += 1
                png = (out / "rms.png").read_bytes()
                assert png[:8] == b"\x89PNG\r\n\x1a\n" and png[-8:-4] == b"IEND"
                seen["png"] += 1
            except Exception as exc:  # noqa: BLE001 - any partial file is the failure
                bad.append(repr(exc))

    # the same study with another name: each pass rewrites the folder's copy (which names
    # the study), the table, the Parquet file and the figure
    renamed = d / "renamed.toml"
    renamed.write_text((d / "study.toml").read_text().replace('name = "t"', 'name = "u"'))
    reader = threading.Thread(target=read_all)
    reader.start()
    try:
        for i in range(4):
            rc, _, err = sweep_inproc(d / ("study.toml", "renamed.toml")[i % 2], out, capsys)
            assert rc == 0, err
    finally:
        stop.set()
        reader.join()
    assert not bad, bad[:3]
    assert all(n > 0 for n in seen.values()), seen


# -- 17.6: the rows found on resume --------------------------------------------------------


def _damage(csv: Path, kind: str, rng: np.random.Generator) -> int:
    """Damage one data line of ``csv`` (chosen by ``rng``); return its line number."""
    lines = csv.read_bytes().split(b"\n")
    i = int(rng.integers(1, len(lines) - 1))  # a data line (the last element is b"")
    cells = lines[i].split(b",")
    if kind == "duplicate":
        lines.insert(i + 1, lines[i])
        i += 1
    elif kind == "edited_value":  # the swept mass, changed by hand
        cells[1] = str(float(cells[1]) + 1.0).encode()
    elif kind == "not_a_number":
        cells[int(rng.integers(3, 6))] = b"abc"
    elif kind == "non_utf8":
        cells[-1] = b'"\xff\xfe"'
    elif kind == "huge_field":
        cells[-1] = b'"' + b"x" * (200 << 10) + b'"'
    elif kind == "bad_status":
        cells[2] = b'"done"'
    elif kind == "cells_missing":
        cells = cells[:4]
    elif kind == "foreign_row":  # a row of another study
        cells[0] = b'"' + bytes(rng.integers(97, 103, 16).astype(np.uint8)) + b'"'
    if kind != "duplicate":
        lines[i] = b",".join(cells)
    csv.write_bytes(b"\n".join(lines))
    return i + 1


DAMAGE = {
    "duplicate": "again (first at line",
    "edited_value": "the row says",
    "not_a_number": "is not a number",
    "non_utf8": "a byte that is not UTF-8",
    "huge_field": "field larger than field limit",
    "bad_status": "status 'done' is none of completed, failed, interrupted",
    "cells_missing": "4 cells for 9 columns",
    "foreign_row": "is not a run of this study (1 of",
}


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("kind", list(DAMAGE))
def test_a_damaged_or_edited_table_is_refused_naming_the_line(done_folder: Path,
                                                              tmp_path: Path, capsys,
                                                              kind: str, seed: int) -> None:
    d = copy_of(done_folder, tmp_path)
    csv = d / "out" / "results.csv"
    line_no = _damage(csv, kind, np.random.default_rng(seed))
    before = csv.read_bytes()
    rc, _, err = sweep_inproc(d / "study.toml", d / "out", capsys)
    assert rc == 2, err
    line = one_error_line(err)
    assert f"results.csv line {line_no}" in line and DAMAGE[kind] in line, line
    assert csv.read_bytes() == before  # nothing deleted or rewritten


def test_an_interrupted_row_is_run_again(done_folder: Path, tmp_path: Path, capsys) -> None:
    d = copy_of(done_folder, tmp_path)
    csv = d / "out" / "results.csv"
    text = csv.read_text().splitlines()
    text[2] = text[2].replace('"completed"', '"interrupted"')
    rid = text[2].split(",")[0].strip('"')
    csv.write_text("\n".join(text) + "\n")
    rc, out, err = sweep_inproc(d / "study.toml", d / "out", capsys)
    assert rc == 0, err
    assert f"results.csv line 3: run {rid} was interrupted; running it again" in err
    assert "2 of 3 runs already" in err and "3 runs: 3 completed, 0 failed" in out
    rows = csv.read_text().splitlines()
    assert len(rows) == 4 and sum(rid in r for r in rows) == 1


def test_results_or_study_toml_as_a_directory_is_refused(done_folder: Path, tmp_path: Path,
                                                         capsys) -> None:
    for name in ("results.csv", "study.toml"):
        d = copy_of(done_folder, tmp_path / name)
        (d / "out" / name).unlink()
        (d / "out" / name).mkdir()
        rc, _, err = sweep_inproc(d / "study.toml", d / "out", capsys)
        assert rc == 2, err
        assert "not a regular file" in one_error_line(err) or "directory" in err


# -- 17.7: a changed study never rewrites the folder's history -----------------------------


@pytest.mark.parametrize("change", ["more_values", "other_values", "other_base"])
def test_a_changed_study_into_the_same_folder_is_refused(done_folder: Path, tmp_path: Path,
                                                         capsys, change: str) -> None:
    d = copy_of(done_folder, tmp_path)
    out = d / "out"
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    if change == "more_values":
        changed = write_study(d, "4000.0, 5000.0, 6000.0, 7000.0", name="changed.toml")
    elif change == "other_values":
        changed = write_study(d, "4100.0, 5100.0", name="changed.toml")
    else:  # the base scenario file edited: every run differs
        changed = d / "study.toml"
        (d / "base.toml").write_text(BASE.format(duration=4.0))
    rc, _, err = sweep_inproc(changed, out, capsys)
    assert rc == 2, err
    line = one_error_line(err)
    assert "to keep both, use another --out-dir" in line
    assert ("holds the results of another study" in line
            or "is not a run of this study" in line), line
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


# -- 17.13: a disk that fails mid-study ----------------------------------------------------


def _file_limit(n_bytes: int) -> None:
    # every write past n_bytes in a file fails with EFBIG, as one on a full disk fails with
    # ENOSPC: the same OSError path (SIGXFSZ ignored, so the write returns the error)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (n_bytes, n_bytes))


def test_a_failing_disk_is_one_line_and_exit_1(done_folder: Path, tmp_path: Path) -> None:
    from distributed import LocalCluster

    d = copy_of(done_folder, tmp_path)
    out = d / "out"
    csv = out / "results.csv"
    lines = csv.read_text().splitlines(keepends=True)
    csv.write_text("".join(lines[:2]))  # header and one row: two runs to do
    limit = len("".join(lines[:3]).encode()) + 20  # room for one more row, not two
    # the runs on a cluster of this process (unlimited): only the command's own writes fail
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster:
        r = subprocess.run([sys.executable, "-m", "cosim.cli", "sweep", str(d / "study.toml"),
                            "--out-dir", str(out), "--scheduler", cluster.scheduler_address,
                            "--record", "none"], capture_output=True, text=True,
                           env=env_with_root(), timeout=600,
                           preexec_fn=lambda: _file_limit(limit))
    assert r.returncode == 1, r.stderr
    line = one_error_line(r.stderr)
    # the first write that does not fit fails: the study's own files, or unpacking the FMU to
    # ask it about the runs' parameters before the first run starts (issue 18 item 2)
    assert "File too large" in line
    assert ("cannot write the study's files" in line and "the same command resumes" in line
            or line.startswith("auv-cosim: FMU error: cannot unpack")), line
    # what fitted stays: the first row, perhaps a new one, and the torn start of the row
    # that failed (as a full disk leaves it), which the resume drops and runs again
    assert csv.read_text().startswith("".join(lines[:2]))
    again = cli_run("sweep", str(d / "study.toml"), "--out-dir", str(out), "--workers", "1",
                    "--record", "none")
    assert again.returncode == 0, again.stderr
    assert re.search(r"[12] of 3 runs already", again.stderr), again.stderr
    assert "3 runs: 3 completed, 0 failed" in again.stdout


# -- 18.4: DIR/study.toml reruns from anywhere ---------------------------------------------


def test_the_folders_study_toml_resumes_from_anywhere(done_folder: Path, tmp_path: Path) -> None:
    d = copy_of(done_folder, tmp_path)
    moved = tmp_path / "elsewhere" / "handed_on"
    moved.parent.mkdir()
    shutil.move(d / "out", moved)
    (d / "base.toml").unlink()  # the base scenario file is gone too: the copy embeds it
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    r = cli_run("sweep", str(moved / "study.toml"), "--out-dir", str(moved), "--record", "none",
                cwd=cwd)
    assert r.returncode == 0, r.stderr
    assert "3 of 3 runs already" in r.stderr and "running the other 0" in r.stderr
    assert "Dask:" not in r.stderr  # no run, no cluster
    # the copy names the same runs as the original study
    s = load_study(moved / "study.toml")
    assert sorted(x.run_id for x in s.runs) == sorted(
        x.run_id for x in load_study(done_folder / "study.toml").runs)


# -- 18.3: the committed robustness study resumes on a fresh build -------------------------


def test_the_readme_robustness_command_into_a_copy_runs_nothing(fmu_file: Path,
                                                                tmp_path: Path) -> None:
    readme = (ROOT / "results" / "README.md").read_text()
    (cmd,) = re.findall(r"^auv-cosim sweep results/robustness/study\.toml .*$", readme, re.M)
    copy = tmp_path / "robustness"
    shutil.copytree(ROOT / "results" / "robustness", copy)
    before = (copy / "results.csv").read_bytes()
    argv = cmd.split()[1:]
    argv[argv.index("--out-dir") + 1] = str(copy)
    r = cli_run(*argv, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "39 of 39 runs already" in r.stderr and "running the other 0" in r.stderr
    assert "Dask:" not in r.stderr
    assert "39 runs: 39 completed, 0 failed" in r.stdout
    assert (copy / "results.csv").read_bytes() == before


# -- 18.5: a worker that dies is retried, and the user is told -----------------------------


def test_a_dead_worker_is_retried_with_one_line_naming_the_run(fmu_file: Path, tmp_path: Path,
                                                               monkeypatch) -> None:
    path = write_study(tmp_path)
    marker = tmp_path / "killed"
    monkeypatch.setenv(study_runs._TEST_KILL_ONCE_ENV, str(marker))
    lines: list[str] = []
    rows = run_study(load_study(path), tmp_path / "out", workers=2, record="none",
                     log=lines.append)
    assert marker.exists() and all(r["status"] == "completed" for r in rows)
    # the runs the dead worker held (the one it ran, and one queued on it, if any)
    retries = [x for x in lines if "the worker process it was on died" in x]
    assert 1 <= len(retries) <= 2, lines
    for x in retries:
        assert re.fullmatch(r"run [0-9a-f]{16}: the worker process it was on died \(.+\); "
                            r"running it again on another worker \(retry 1 of 3\)", x), x
        assert x.split()[1].rstrip(":") in {r["run_id"] for r in rows}


# -- 18.6: a reader of stdout that goes away -----------------------------------------------


@pytest.mark.parametrize("both", [False, True], ids=["stdout", "stdout_and_stderr"])
def test_a_closed_pipe_does_not_lose_the_table(fmu_file: Path, tmp_path: Path,
                                               both: bool) -> None:
    path = write_study(tmp_path)
    out = tmp_path / "out"
    # `auv-cosim sweep ... | head -1` (and `2>&1 | head -1`): the reader reads one line, goes
    read, write = os.pipe()
    err_target = write if both else subprocess.PIPE
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "sweep", str(path),
                             "--out-dir", str(out), "--workers", "1", "--record", "none"],
                            stdout=write, stderr=err_target, env=env_with_root())
    os.close(write)
    with os.fdopen(read, "rb") as f:
        first = f.readline()
    assert first  # the reader got its line, then closed the pipe
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert not err or b"Traceback" not in err
    assert len((out / "results.csv").read_text().splitlines()) == 4
    assert len(pq.read_table(out / "results.parquet")) == 3


def test_fuzz_resume_files(done_folder: Path, tmp_path: Path, monkeypatch) -> None:
    """The campaign's resume surface at the suite's size (stand-alone: fuzz_campaign.py)."""
    from fuzz_campaign import _report
    from fuzz_study import resume_campaign

    monkeypatch.chdir(tmp_path)
    tally = resume_campaign(60, 1, done_folder / "out", done_folder / "study.toml", tmp_path)
    _report("resume files (60 cases, seed 1)", tally)
    assert not tally.bad, tally.bad[:3]
    refused = sum(v for k, v in tally.outcomes.items() if k.startswith("resume: refused"))
    accepted = sum(v for k, v in tally.outcomes.items() if k.startswith("resume: accepted"))
    assert refused > 20 and accepted > 5, tally.outcomes


def test_paper_piped_to_head_keeps_its_tables(fmu_file: Path, tmp_path: Path) -> None:
    """`auv-cosim paper ... 2>&1 | head -3`: the reader goes after 3 lines; the tables stay."""
    out = tmp_path / "paper"
    read, write = os.pipe()
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "paper", "--quick",
                             "--main-only", "--record", "none", "--out-dir", str(out)],
                            stdout=write, stderr=write, env=env_with_root())
    os.close(write)
    with os.fdopen(read, "rb") as f:
        head = [f.readline() for _ in range(3)]
    assert head[0].startswith(b"paper: 16 runs"), head
    assert proc.wait(timeout=900) == 0
    assert "| rectangle |" in (out / "table1.md").read_text()
    assert len((out / "table1.csv").read_text().splitlines()) >= 5
    assert (out / "regression.json").stat().st_size > 0


def test_a_paper_into_a_folder_in_use_is_refused(fmu_file: Path, tmp_path: Path,
                                                 capsys) -> None:
    from cosim.study import folder_lock

    out = tmp_path / "busy"
    out.mkdir()
    with folder_lock(out):  # as a sweep or paper running there holds it
        rc = cli.main(["paper", "--quick", "--record", "none", "--out-dir", str(out)])
    assert rc == 2
    line = one_error_line(capsys.readouterr().err)
    assert f"--out-dir: {out} is in use by another auv-cosim sweep or paper" in line
    assert not (out / "table1.md").exists()
