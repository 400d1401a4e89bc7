"""The ``auv-cosim`` command line, run as a subprocess (``python -m cosim.cli``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cosim.recording import read_run

ROOT = Path(__file__).resolve().parents[2]

SCENARIO = """
name = "cli_run"
duration = {duration}
[trajectory]
kind = "rectangle"
[controller]
kind = "{controller}"
"""


def cli(*args: str, **kw) -> subprocess.CompletedProcess:
    env = dict(kw.pop("env", os.environ))
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run(
        [sys.executable, "-m", "cosim.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=kw.pop("cwd", None),
        timeout=300,
        **kw,
    )


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, fmu_file: Path) -> Path:
    d = tmp_path_factory.mktemp("cli")
    scen = d / "s.toml"
    scen.write_text(SCENARIO.format(duration=15.0, controller="adaptive"))
    out = d / "run.mcap"
    r = cli("run", str(scen), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "status: completed" in r.stdout and "samples: 1501" in r.stdout
    assert r.stderr == ""  # no progress bar when stderr is not a terminal
    return out


def test_run_writes_a_complete_recording(recorded: Path) -> None:
    data = read_run(recorded)
    assert data.status == "completed" and data.t.size == 1501
    assert data.column("/controller/fnn", "n_rules")[-1] > 0


def test_duration_override(fmu_file: Path, tmp_path: Path) -> None:
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(duration=100.0, controller="pd"))
    r = cli("run", str(scen), "--out", str(tmp_path / "r.mcap"), "--duration", "2")
    assert r.returncode == 0, r.stderr
    assert read_run(tmp_path / "r.mcap").t.size == 201


def test_replay_summary_plot_and_verify(recorded: Path, tmp_path: Path) -> None:
    png = tmp_path / "run.png"
    r = cli("replay", str(recorded), "--plot", str(png), "--verify")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "duration: 15.00 s, samples: 1501" in out
    assert "RMS" in out and "status: completed" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    line = next(ln for ln in out.splitlines() if ln.startswith("verify:"))
    dev = float(line.split("max deviation of the recorded motion ")[1].split()[0])
    assert dev < 1e-9 and "OK" in line


def test_version_and_help() -> None:
    r = cli("--version")
    assert r.returncode == 0 and r.stdout.startswith("auv-cosim ")
    r = cli("--help")
    assert r.returncode == 0 and "examples:" in r.stdout and "auv-cosim paper" in r.stdout
    assert cli("run", "--help").stdout.count("example") >= 1


BAD = [
    ('name = "x"\n[trajectory]\nkind = "triangle"\nradius = 1\nfoo = 2\n', "trajectory.foo"),
    ('[trajectory]\nkind = "triangle"\nradius = "big"\n', "trajectory.radius"),
    ('[trajectory]\nkind = "triangle"\nradius = -3.0\n', "trajectory.radius"),
    ('h = nan\n[trajectory]\nkind = "triangle"\n', "h"),
    ('h = 0.05\n[trajectory]\nkind = "triangle"\n', "h"),
    (
        '[trajectory]\nkind = "comb"\n[controller]\nkind = "pd"\n[controller.options]\nK_x = 1\n',
        "controller.options.K_x",
    ),
    ('[trajectory]\nkind = "comb"\n[trajectory.geometry]\nlegs = 0\n', "trajectory.geometry.legs"),
    ('[trajectory\nkind = "comb"\n', "not valid TOML"),
]


@pytest.mark.parametrize(("text", "key"), BAD)
def test_bad_scenarios_exit_2_with_one_line(
    fmu_file: Path, tmp_path: Path, text: str, key: str
) -> None:
    scen = tmp_path / "bad.toml"
    scen.write_text(text)
    r = cli("run", str(scen), "--out", str(tmp_path / "x.mcap"))
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0], r.stderr
    assert not (tmp_path / "x.mcap").exists()


def test_missing_files_exit_2(fmu_file: Path, tmp_path: Path) -> None:
    for args, what in (
        (("run", str(tmp_path / "nope.toml")), "nope.toml"),
        (("replay", str(tmp_path / "nope.mcap")), "nope.mcap"),
    ):
        r = cli(*args)
        assert r.returncode == 2 and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and what in r.stderr
    r = cli("run", str(tmp_path / "x.toml"), "--duration", "-1")
    assert r.returncode == 2


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_signal_leaves_a_complete_interrupted_recording(fmu_file: Path, tmp_path: Path,
                                                        signum: int) -> None:
    scen = tmp_path / "long.toml"
    scen.write_text(SCENARIO.format(duration=3000.0, controller="pd"))
    out = tmp_path / "long.mcap"
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.Popen(
        [sys.executable, "-m", "cosim.cli", "run", str(scen), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        # wait until the run is under way: the recording exists and has grown
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and (not out.exists() or out.stat().st_size < 20_000):
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + signum, stderr
    assert "Traceback" not in stderr
    assert "status: interrupted" in stdout
    data = read_run(out)
    assert data.status == "interrupted"  # the summary was written: not a recovered file
    assert 0 < data.t.size < 300_001
    assert np.all(np.diff(data.t) > 0)


def test_progress_bar_only_on_a_terminal(monkeypatch, capsys) -> None:
    from cosim import cli as cli_mod

    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    assert cli_mod._progress_bar("x") is None
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    bar = cli_mod._progress_bar("run")
    assert bar is not None
    bar(500, 1000)
    bar(1000, 1000)
    err = capsys.readouterr().err
    assert "run:" in err and "100%" in err and "1.00k/1.00k" in err  # tqdm draws <= 10 Hz
    assert err.endswith("\n") and err.count("\n") == 1


def test_progress_bar_line_is_ended_when_a_run_stops_early(monkeypatch, capsys) -> None:
    from cosim import cli as cli_mod

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    bar = cli_mod._progress_bar("run")
    assert bar is not None
    bar(500, 1000)  # interrupted here: the summary must not start on this line
    bar.close()
    bar.close()
    err = capsys.readouterr().err
    assert " 50%" in err and err.endswith("\n") and err.count("\n") == 1


def test_runs_progress_logs_above_the_bar_and_counts_this_commands_runs(monkeypatch,
                                                                        capsys) -> None:
    from cosim import cli as cli_mod

    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    plain = cli_mod._RunsProgress("study")
    plain(0, 3, 0)
    plain.log("Dask: 2 workers")
    plain(3, 3, 1)
    assert capsys.readouterr().err == "Dask: 2 workers\n"  # no bar off a terminal
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    bar = cli_mod._RunsProgress("study")
    bar(2, 5, 0)  # resumed: 2 runs were in the table
    bar.log("a line")
    bar(4, 5, 1)
    bar(5, 5, 1)
    err = capsys.readouterr().err
    assert "a line\n" in err and "5/5" in err and "1 failed" in err and err.endswith("\n")


def test_full_disk_ends_the_run_with_exit_1(fmu_file: Path, tmp_path: Path) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("needs /dev/full (Linux)")
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(duration=2.0, controller="pd"))
    r = cli("run", str(scen), "--out", "/dev/full")
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "writing the recording /dev/full failed: No space left on device" in r.stderr


def test_missing_fmu_named_by_the_environment_exits_2(tmp_path: Path) -> None:
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(duration=1.0, controller="pd"))
    r = cli("run", str(scen), env={**os.environ, "AUV6DOF_FMU": str(tmp_path / "missing.fmu")})
    assert r.returncode == 2 and "Traceback" not in r.stderr
    # the scenario's plant is checked on load, so the message names the key it stands for
    assert r.stderr.strip() == (
        f"auv-cosim: error: plant.fmu: AUV6DOF_FMU='{tmp_path / 'missing.fmu'}' does not name an "
        "existing file"
    )


def test_duration_past_the_end_of_the_path_warns(fmu_file: Path, tmp_path: Path) -> None:
    scen = tmp_path / "short.toml"
    scen.write_text(
        'name = "short"\n[trajectory]\nkind = "triangle"\nradius = 5.0\n'
        "[trajectory.geometry]\nside = 30.0\n[controller]\nkind = \"pd\"\n"
    )
    from cosim.scenario import load_scenario

    path_s = load_scenario(scen).trajectory.build().duration
    r = cli("run", str(scen), "--duration", f"{path_s + 1:.3f}")
    assert r.returncode == 0, r.stderr
    assert f"warning: --duration {path_s + 1:.3f} s is past the end of the path" in r.stderr
    r = cli("run", str(scen), "--duration", f"{path_s - 1:.3f}")
    assert r.returncode == 0 and "warning" not in r.stderr


def test_every_kth_sample_file_replays_but_does_not_verify(fmu_file: Path, tmp_path: Path) -> None:
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(duration=2.0, controller="pd"))
    out = tmp_path / "every5.mcap"
    r = cli("run", str(scen), "--out", str(out), "--every", "5")
    assert r.returncode == 0, r.stderr
    assert read_run(out).t.size == 41  # samples 0, 5, ..., 200
    r = cli("replay", str(out), "--verify")
    assert r.returncode == 2 and "not consecutive" in r.stderr and "Traceback" not in r.stderr
    assert cli("run", str(scen), "--every", "0").returncode == 2
