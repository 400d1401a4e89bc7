"""Studies (`auv-cosim sweep`): expansion, Dask runs on 2 LocalCluster workers, resume, failures."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from study_helpers import BASE, env_with_root

from cosim import cli
from cosim.analysis import compute_metrics
from cosim.recording import read_run
from cosim.scenario import scenario_to_toml
from cosim.study import RunTask, load_study, run_id_of, run_many, run_study, run_task
from cosim.study import runs as study_runs

ROOT = Path(__file__).resolve().parents[2]



def write_study(d: Path, body: str, duration: float = 3.0) -> Path:
    (d / "base.toml").write_text(BASE.format(duration=duration))
    path = d / "study.toml"
    path.write_text('name = "t"\nbase = "base.toml"\n' + body)
    return path


def cli_run(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True,
                          text=True, env=env_with_root(), timeout=600, **kw)


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


# -- expansion ------------------------------------------------------------------------------


def test_grid_vary_and_draws_expand_to_every_run(fmu_file: Path, tmp_path: Path) -> None:
    path = write_study(tmp_path, """
[[axis]]
key = "controller.kind"
values = ["pd", "adaptive"]
[[vary]]
name = "damping"
keys = ["plant.parameters.D_0[*]", "plant.parameters.D_Q[*]"]
scale = true
values = [0.5, 1.0, 2.0]
[[vary]]
key = "plant.parameters.r_g.x"
values = [0.05]
[random]
n = 3
seed = 7
[random.keys]
"current.speed_kn" = { uniform = [0.2, 0.8] }
""")
    s = load_study(path)
    assert s.columns == ("controller.kind", "damping", "plant.parameters.r_g.x",
                         "current.speed_kn", "draw")
    # 2 grid points x (base + 3 + 1 vary points) x 3 draws, the scale-1 point equal to the base
    assert len(s.runs) == 2 * 4 * 3
    assert len({r.run_id for r in s.runs}) == len(s.runs)
    by = {(r.values["controller.kind"], r.values["damping"], r.values["plant.parameters.r_g.x"],
           r.values["draw"]): r for r in s.runs}
    r = by[("adaptive", 2.0, 0.0, 1)].scenario
    assert r.controller.kind == "adaptive" and r.duration == 3.0
    assert r.plant.parameters["D_0[2]"] == 2 * 288.0 and r.plant.parameters["D_Q[1]"] == 2 * 55.4
    assert "r_g.x" not in r.plant.parameters and len(r.plant.parameters) == 12
    assert by[("pd", 1.0, 0.05, 0)].scenario.plant.parameters == {"r_g.x": 0.05}
    # common random numbers: draw i is the same current at every point
    speeds = {d: {x.scenario.current.params["speed_kn"] for x in s.runs if x.values["draw"] == d}
              for d in range(3)}
    assert all(len(v) == 1 for v in speeds.values())
    assert len({next(iter(v)) for v in speeds.values()}) == 3
    assert all(0.2 <= next(iter(v)) <= 0.8 for v in speeds.values())
    # the same file gives the same ids and draws
    assert [x.run_id for x in load_study(path).runs] == [x.run_id for x in s.runs]


def _repacked(fmu: Path, out: Path, edit_md=None) -> Path:
    """Rebuild ``fmu`` as another archive: other bytes (compression, order), same content."""
    import zipfile

    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_STORED) as dst:
        for info in reversed(src.infolist()):
            data = src.read(info.filename)
            if info.filename == "modelDescription.xml" and edit_md is not None:
                data = edit_md(data)
            dst.writestr(info.filename, data)
    return out


def test_run_id_names_the_model_not_the_fmu_file(fmu_file: Path, tmp_path: Path) -> None:
    import re

    s = load_study(write_study(tmp_path, '[[axis]]\nkey = "plant.parameters.m"\n'
                                         'values = [5000.0]\n'))
    scen = s.runs[0].scenario

    def on(fmu: Path):
        return scen.replace(plant=type(scen.plant)(fmu=str(fmu), parameters={"m": 5000.0}))

    # moved, or rebuilt into other bytes with the same GUID and model version: the same id
    rebuilt = _repacked(fmu_file, tmp_path / "rebuilt.fmu")
    assert rebuilt.read_bytes() != fmu_file.read_bytes()
    assert run_id_of(on(rebuilt)) == run_id_of(scen)
    # a new model version (the model's numbers changed): new ids
    bumped = _repacked(fmu_file, tmp_path / "bumped.fmu", lambda b: re.sub(
        rb'(<fmiModelDescription[^>]*\sversion=")([^"]*)"', rb'\g<1>\g<2>.1"', b, count=1))
    assert run_id_of(on(bumped)) != run_id_of(scen)
    # an FMU that declares no model version: its file's bytes name it
    unversioned = _repacked(fmu_file, tmp_path / "unversioned.fmu", lambda b: re.sub(
        rb'(<fmiModelDescription[^>]*)\sversion="[^"]*"', rb"\g<1>", b, count=1))
    again = _repacked(unversioned, tmp_path / "unversioned2.fmu")
    assert run_id_of(on(unversioned)) != run_id_of(on(again))
    assert run_id_of(scen.replace(duration=4.0)) != run_id_of(scen)


@pytest.mark.parametrize(("body", "message"), [
    ('[[axis]]\nkey = "controller.kindd"\nvalues = ["pd"]\n', "controller.kindd: unknown key"),
    ('[[axis]]\nkey = "plant.parameters.mas"\nvalues = [7000.0]\n',
     "plant.parameters.mas: no parameter 'mas' in AUV6DOF.fmu (did you mean 'm'?)"),
    ('[[axis]]\nkey = "trajectory.radius"\nvalues = []\n', "axis[0].values: empty axis"),
    ('[[axis]]\nkey = "trajectory.radius"\nvalues = [-5.0]\n', "trajectory.radius: must be > 0"),
    ('[random]\nn = 2\n[random.keys]\n"current.speed_kn" = { gauss = [0.5, 0.1] }\n',
     "random.keys.current.speed_kn: unknown distribution 'gauss'"),
    ('[random]\nn = 2\n[random.keys]\n"current.speed_kn" = { uniform = [0.5, 0.1] }\n',
     "random.keys.current.speed_kn.uniform: needs low < high"),
    ('[[axis]]\nname = "d"\nkeys = ["plant.parameters.X_*"]\nscale = true\nvalues = [2.0]\n',
     "plant.parameters.X_*: matches no parameter"),
    ('axes = 1\n', "axes: unknown key"),
])
def test_bad_study_files_exit_2_naming_the_key(fmu_file: Path, tmp_path: Path, capsys,
                                               body: str, message: str) -> None:
    path = write_study(tmp_path, body)
    rc = cli.main(["sweep", str(path), "--out-dir", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert not (tmp_path / "out").exists()  # nothing ran


# -- runs -----------------------------------------------------------------------------------


def test_study_on_two_workers_equals_the_runs_done_one_by_one(fmu_file: Path,
                                                              tmp_path: Path) -> None:
    path = write_study(tmp_path, """
[[axis]]
key = "controller.kind"
values = ["pd", "adaptive"]
[[axis]]
key = "plant.parameters.m"
values = [4000.0, 7000.0]
""", duration=4.0)
    out = tmp_path / "out"
    r = cli_run("sweep", str(path), "--out-dir", str(out), "--workers", "2", "--record", "all")
    assert r.returncode == 0, r.stderr
    assert "4 runs: 4 completed, 0 failed" in r.stdout
    assert "Dask: 2 workers" in r.stderr
    rows = read_csv(out / "results.csv")
    assert list(rows[0]) == ["run_id", "controller.kind", "plant.parameters.m", "status",
                             "rms_m", "max_m", "min_m", "final_rules", "wall_s", "message"]
    s = load_study(path)
    assert sorted(x["run_id"] for x in rows) == sorted(x.run_id for x in s.runs)
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert [x["run_id"] for x in table] == [x.run_id for x in s.runs]
    # the folder's copy embeds the base scenario and names the same runs
    assert "[base.trajectory]" in (out / "study.toml").read_text()
    assert [x.run_id for x in load_study(out / "study.toml").runs] == [x.run_id for x in s.runs]
    assert (out / "rms.png").read_bytes()[:4] == b"\x89PNG"
    for run in s.runs:
        row = next(x for x in rows if x["run_id"] == run.run_id)
        assert row["status"] == "completed"
        assert float(row["plant.parameters.m"]) == run.scenario.plant.parameters["m"]
        single = tmp_path / f"{run.run_id}.toml"
        single.write_text(scenario_to_toml(run.scenario))
        rec = tmp_path / f"{run.run_id}.mcap"
        one = cli_run("run", str(single), "--out", str(rec))
        assert one.returncode == 0, one.stderr
        alone = read_run(rec)
        in_study = read_run(out / "runs" / f"{run.run_id}.mcap")
        for topic in alone.signals:
            assert np.array_equal(alone.signals[topic], in_study.signals[topic]), topic
        m = compute_metrics(alone)
        assert (float(row["rms_m"]), float(row["max_m"]), float(row["min_m"])) == (
            m.rms_m, m.max_m, m.min_m)
        assert int(row["final_rules"]) == m.final_rules
        assert next(x for x in table if x["run_id"] == run.run_id)["rms_m"] == m.rms_m
    # the plant parameter reached the FMU: the two masses give different runs
    rms = {(x["controller.kind"], float(x["plant.parameters.m"])): x["rms_m"] for x in rows}
    assert rms[("pd", 4000.0)] != rms[("pd", 7000.0)]


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# "ignored": started as a background job of a non-interactive shell is (SIGINT inherited as
# SIG_IGN); Ctrl-C must still stop the study
@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_sigint_then_the_same_command_resumes(fmu_file: Path, tmp_path: Path,
                                              inherited: str) -> None:
    path = write_study(tmp_path, """
[[axis]]
key = "plant.parameters.m"
values = [4000.0, 4500.0, 5000.0, 5500.0, 6000.0, 6500.0, 7000.0, 7500.0]
""", duration=200.0)
    out = tmp_path / "out"
    args = [sys.executable, "-m", "cosim.cli", "sweep", str(path), "--out-dir", str(out),
            "--workers", "2", "--record", "none"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env_with_root(),
                            preexec_fn=_ignore_sigint if inherited == "ignored" else None)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            if (out / "results.csv").is_file() and len(read_csv(out / "results.csv")) >= 1:
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "the same command resumes" in err
    first = read_csv(out / "results.csv")
    assert 1 <= len(first) < 8
    assert len(pq.read_table(out / "results.parquet")) == len(first)
    r = cli_run(*args[3:])
    assert r.returncode == 0, r.stderr
    assert f"{len(first)} of 8 runs already" in r.stderr
    rows = read_csv(out / "results.csv")
    assert len(rows) == 8 and len({x["run_id"] for x in rows}) == 8
    assert rows[:len(first)] == first  # the rows of the first pass are kept as they were
    assert all(x["status"] == "completed" for x in rows)
    assert len(pq.read_table(out / "results.parquet")) == 8


def test_a_killed_worker_has_its_run_redone_elsewhere(fmu_file: Path, tmp_path: Path,
                                                      monkeypatch) -> None:
    path = write_study(tmp_path, """
[[axis]]
key = "plant.parameters.m"
values = [4000.0, 5000.0, 6000.0]
""")
    marker = tmp_path / "killed"
    monkeypatch.setenv(study_runs._TEST_KILL_ONCE_ENV, str(marker))
    s = load_study(path)
    rows = run_study(s, tmp_path / "out", workers=2, record="none", log=lambda m: None)
    assert marker.exists()  # a worker process did die mid-task
    assert len(rows) == 3 and all(r["status"] == "completed" for r in rows), rows
    monkeypatch.delenv(study_runs._TEST_KILL_ONCE_ENV)
    serial = {r["run_id"]: r for r in run_many([RunTask(x.run_id, x.scenario) for x in s.runs])}
    for r in rows:
        assert r["rms_m"] == serial[r["run_id"]]["rms_m"]


def test_a_failing_run_is_a_row_not_the_end_of_the_study(fmu_file: Path, tmp_path: Path,
                                                         capsys) -> None:
    # lambda = 3.8e240 passes the scenario checks, then the controller's first tau is not finite
    # and the FMU refuses the step (a parameter the FMU refuses is asked before the study
    # starts instead: test_plant_parameters_checked.py)
    path = write_study(tmp_path, """
[[axis]]
name = "controller"
key = "controller"
values = [{ kind = "pd" }, { kind = "adaptive", options = { lam = 3.8e240 } }]
labels = ["pd", "diverging"]
""")
    rc = cli.main(["sweep", str(path), "--out-dir", str(tmp_path / "out"), "--workers", "1"])
    assert rc == 0
    assert "2 runs: 1 completed, 1 failed" in capsys.readouterr().out
    rows = {x["controller"]: x for x in read_csv(tmp_path / "out" / "results.csv")}
    assert rows["pd"]["status"] == "completed"
    bad = rows["diverging"]
    assert bad["status"] == "failed" and "DoStep" in bad["message"]
    # --record failed (the default) keeps the failed run's recording only
    kept = list((tmp_path / "out" / "runs").iterdir())
    assert [p.name for p in kept] == [f"{bad['run_id']}.mcap"]
    assert read_run(kept[0]).status == "failed"


def test_dask_runs_the_longest_tasks_first(fmu_file: Path, tmp_path: Path) -> None:
    """On one worker the rows come back longest first, whatever the order given: the runs
    still going when the queue runs dry are then the short ones."""
    from cosim.study import dask_client

    path = write_study(tmp_path, """
[[axis]]
key = "duration"
values = [1.0, 3.0, 2.0]
""", duration=1.0)
    runs = load_study(path).runs
    tasks = [RunTask(r.run_id, r.scenario) for r in runs]
    with dask_client(1) as client:
        rows = list(run_many(tasks, client))
    by_id = {r.run_id: r.scenario.duration for r in runs}
    assert [by_id[r["run_id"]] for r in rows] == [3.0, 2.0, 1.0]
    assert all(r["status"] == "completed" for r in rows)


def test_sweep_submits_to_a_running_scheduler(fmu_file: Path, tmp_path: Path, capsys) -> None:
    from distributed import LocalCluster

    path = write_study(tmp_path, """
[[axis]]
key = "controller.kind"
values = ["pd", "adaptive"]
""")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster:
        rc = cli.main(["sweep", str(path), "--out-dir", str(tmp_path / "out"), "--scheduler",
                       cluster.scheduler_address, "--record", "none"])
    assert rc == 0
    assert "2 runs: 2 completed, 0 failed" in capsys.readouterr().out
    assert len(read_csv(tmp_path / "out" / "results.csv")) == 2


def test_runs_in_threads_of_one_process_do_not_disturb_each_other(fmu_file: Path,
                                                                  tmp_path: Path) -> None:
    s = load_study(write_study(tmp_path, """
[[axis]]
key = "controller.kind"
values = ["pd", "adaptive"]
[[axis]]
key = "plant.parameters.m"
values = [4000.0, 7000.0]
""", duration=20.0))
    tasks = [RunTask(x.run_id, x.scenario, keep_every=1) for x in s.runs]
    alone = [run_task(t) for t in tasks]
    with ThreadPoolExecutor(max_workers=4) as pool:
        together = list(pool.map(run_task, tasks + tasks))
    for a, b in zip(alone + alone, together, strict=True):
        assert b["status"] == "completed", b["message"]
        for topic in a["data"].signals:
            assert np.array_equal(a["data"].signals[topic], b["data"].signals[topic]), topic


# -- the README's [plant] and study examples -------------------------------------------------


def _readme_toml_blocks() -> list[str]:
    import re

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"```toml\n(.*?)```", text, flags=re.S)


def test_readme_plant_table_is_valid(fmu_file: Path) -> None:
    import tomllib

    from cosim.scenario import scenario_from_dict

    (block,) = [b for b in _readme_toml_blocks() if b.startswith("[plant]")]
    plant = tomllib.loads(block)["plant"]
    assert plant.pop("fmu") and plant.pop("variables") == {"tau.X": "Fx"}  # a foreign FMU's
    s = scenario_from_dict({"trajectory": {"kind": "triangle"}, "plant": plant})
    assert s.plant.parameters == {"m": 7000.0, "I_o[3,3]": 14000.0, "r_g.x": 0.05}


def test_readme_study_is_valid(fmu_file: Path, tmp_path: Path) -> None:
    (block,) = [b for b in _readme_toml_blocks() if b.startswith('name = "robustness"')]
    base = (ROOT / "results/scenarios/rectangle_adaptive.toml").as_posix()
    path = tmp_path / "study.toml"
    path.write_text(block.replace('"../scenarios/rectangle_adaptive.toml"', f'"{base}"'))
    s = load_study(path)
    # 2 x 3 grid points x (1 + 2 vary values) x 20 draws; m = 5443.4 kg is the FMU's default
    assert len(s.runs) == 2 * 3 * 3 * 20
    assert all(r.scenario.duration == 300.0 for r in s.runs)


def test_committed_robustness_study_matches_its_table() -> None:
    s = load_study(ROOT / "results/robustness/study.toml")
    rows = read_csv(ROOT / "results/robustness/results.csv")
    # the run ids name the model (GUID and model version), not the FMU build
    assert sorted(r["run_id"] for r in rows) == sorted(r.run_id for r in s.runs)

    def point(values: dict) -> tuple:
        return tuple(float(values[c]) if c != "controller" else values[c] for c in s.columns)

    by_id = {r.run_id: r for r in s.runs}
    assert all(point(r) == point(by_id[r["run_id"]].values) for r in rows)
    assert all(r["status"] == "completed" for r in rows)
    assert len(pq.read_table(ROOT / "results/robustness/results.parquet")) == len(rows)


def test_the_folder_copy_names_the_same_runs(fmu_file: Path, tmp_path: Path) -> None:
    """The copy a results folder keeps (base embedded) loads to the same runs and columns."""
    from cosim.study import study_copy_text

    (block,) = [b for b in _readme_toml_blocks() if b.startswith('name = "robustness"')]
    readme_study = tmp_path / "readme_study.toml"
    readme_study.write_text(block.replace('"../scenarios/rectangle_adaptive.toml"', '"' + (
        ROOT / "results/scenarios/rectangle_adaptive.toml").as_posix() + '"'))
    for path in (ROOT / "results/robustness/study.toml", readme_study):
        s = load_study(path)
        copy = tmp_path / "copy" / path.name
        copy.parent.mkdir(exist_ok=True)
        copy.write_text(study_copy_text(s))
        c = load_study(copy)
        assert c.columns == s.columns
        assert [(r.run_id, r.values) for r in c.runs] == [(r.run_id, r.values) for r in s.runs]
