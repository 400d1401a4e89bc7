"""Hostile input: every case of the fuzzing report, then a seeded fuzz campaign of our own.

Scenario files that would cost too much, or whose values numpy cannot take, are refused in
one line naming the key with exit 2, within seconds and without a large allocation (the CLI
runs under a 2 GiB address-space limit, so a big allocation would be a MemoryError
traceback). Damaged recordings are reported as damaged (exit 2 from ``replay``), never read
back as a completed run with wrong times or altered metadata.
"""

from __future__ import annotations

import os
import resource
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fuzz_campaign import (
    _cli,
    fmu_campaign,
    make_recordings,
    recording_campaign,
    records,
    scenario_campaign,
)

from cosim.analysis import compute_metrics
from cosim.errors import RecordingError, ScenarioError
from cosim.limits import MAX_STEPS, check_run_size
from cosim.observer import RunData
from cosim.recording import InMemoryRecorder, read_run
from cosim.recording.mcap_format import McapFile
from cosim.recording.mcap_writer import DIGEST_KEY, SUMMARY_RECORD
from cosim.scenario import Scenario, TrajectorySpec, load_scenario

ROOT = Path(__file__).resolve().parents[2]
TRIANGLE = (ROOT / "results" / "scenarios" / "triangle_adaptive.toml").read_text()
COMB = (ROOT / "results" / "scenarios" / "comb_adaptive.toml").read_text()
ADDRESS_SPACE_LIMIT = 2 << 30


def _options(text: str) -> str:
    return TRIANGLE + "\n[controller.options]\n" + text + "\n"


# (case id, scenario text, extra CLI args, the start of the one-line message)
ISSUE_CASES = [
    ("nested_500_deep", TRIANGLE + "x = " + "[" * 500 + "]" * 500 + "\n", [],
     "scenario file"),
    ("ragged_option", _options("F_max = [1.0, [2.0, 3.0]]"), [], "controller.options.F_max"),
    ("string_list_option", _options('F_max = ["a", "b"]'), [], "controller.options.F_max[0]"),
    ("option_nested_65_deep", _options("F_max = " + "[" * 65 + "1.0" + "]" * 65), [],
     "controller.options.F_max[0][0]"),
    ("h_1e-9", TRIANGLE.replace("h = 0.01", "h = 1e-9"), [], "h: "),
    ("h_1e-300", TRIANGLE.replace("h = 0.01", "h = 1e-300"), [], "h: "),
    ("h_5e-324", TRIANGLE.replace("h = 0.01", "h = 5e-324"), [], "h: "),
    ("initial_capacity_1e9", _options("initial_capacity = 1000000000"), [],
     "controller.options.initial_capacity"),
    ("side_3.8e240", TRIANGLE.replace("side = 600.0", "side = 3.8e240"), [],
     "trajectory.geometry.side"),
    ("comb_legs_1e6", COMB.replace("legs = 5", "legs = 1000000"), [], "trajectory.geometry.legs"),
    ("comb_legs_1e9", COMB.replace("legs = 5", "legs = 1000000000"), [],
     "trajectory.geometry.legs"),
    ("laps_1e30", TRIANGLE.replace('corners = "rounded"', 'corners = "rounded"\nlaps = 1e30'), [],
     "trajectory.laps"),
    ("laps_1e18", TRIANGLE.replace('corners = "rounded"',
                                   'corners = "rounded"\nlaps = 1000000000000000000'), [],
     "trajectory.laps"),
    ("duration_override_1e6_s", TRIANGLE, ["--duration", "1e6"], "duration: "),
    ("speed_5e-324_shortened", TRIANGLE.replace("speed = 2.057777777777778", "speed = 5e-324"),
     ["--duration", "0.02"], "trajectory.speed"),
    ("current_1.8e308_kn", TRIANGLE.replace('model = "paper"',
                                            'model = "paper"\nspeed_kn = 1.7976931348623157e308'),
     [], "current.speed_kn"),
]


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE_LIMIT, ADDRESS_SPACE_LIMIT))


def _run_cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-m", "cosim.cli", *args], capture_output=True, text=True, cwd=cwd,
        env=env, timeout=120, preexec_fn=_limit_memory,
    )


@pytest.mark.parametrize(("text", "extra", "key"), [c[1:] for c in ISSUE_CASES],
                         ids=[c[0] for c in ISSUE_CASES])
def test_reported_scenarios_exit_2_in_one_line(
    tmp_path: Path, text: str, extra: list[str], key: str
) -> None:
    path = tmp_path / "s.toml"
    path.write_text(text)
    proc = _run_cli(["run", str(path), *extra], tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"auv-cosim: error: {key}"), proc.stderr
    assert not list(tmp_path.glob("*.mcap"))


def test_cost_refusals_give_the_estimate_and_the_limit() -> None:
    with pytest.raises(ScenarioError, match=r"^h: .* is 1\.55e\+11 steps \(in memory 9[0-9.]+ "
                                            r"TiB\); the limit is 1e\+07 steps"):
        load_scenario_text(TRIANGLE.replace("h = 0.01", "h = 1e-8"))
    with pytest.raises(ScenarioError, match=r"need 350 GiB; the limit is 1 GiB"):
        load_scenario_text(_options("initial_capacity = 1000000000"))
    with pytest.raises(ScenarioError, match=r"^trajectory.laps: 3 waypoints x 10{30} lap"):
        TrajectorySpec(kind="triangle", laps=10**30)  # Python ints are unbounded


def load_scenario_text(text: str) -> Scenario:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "s.toml"
        p.write_text(text)
        return load_scenario(p)


def test_runs_users_want_still_pass(tmp_path: Path) -> None:
    # the paper's longest run and a 24 h mission, both at h = 0.01 s
    assert check_run_size("h", 2251.0, 0.01) == 225_100
    assert check_run_size("duration", 86_400.0, 0.01) == 8_640_000
    day = load_scenario_text(TRIANGLE.replace("h = 0.01", "h = 0.01\nduration = 86400.0"))
    assert day.duration == 86_400.0
    # a 1000-leg survey is 75 h long at 4 kn: more steps than a run may take, unless shortened
    survey = COMB.replace("legs = 5", "legs = 1000")
    with pytest.raises(ScenarioError, match=r"^h: 270691 s at h = 0.01 s is 2.71e\+07 steps"):
        load_scenario_text(survey)
    path = tmp_path / "survey.toml"
    path.write_text(survey)
    assert load_scenario(path, duration=3600.0).duration == 3600.0
    rc, out, err = _cli(["run", str(path), "--duration", "0.05"])
    assert rc == 0 and "status: completed" in out, err
    with pytest.raises(ScenarioError, match="MAX_STEPS"):
        check_run_size("duration", (MAX_STEPS + 1) * 0.01, 0.01)


def test_recorder_and_fnn_refuse_huge_allocations_themselves() -> None:
    from controllers import FNN
    from controllers.errors import ConfigError
    from cosim.channels import CHANNELS
    from cosim.observer import RunInfo

    info = RunInfo(name="x", t0=0.0, dt=1e-9, n_steps=10**12, epoch_ns=0, channels=CHANNELS,
                   metadata={}, attachments={}, path_ned=np.zeros((0, 3)))
    with pytest.raises(RecordingError, match="MAX_MEMORY_BYTES"):
        InMemoryRecorder().start(info)
    with pytest.raises(ConfigError, match="option 'max_rules'"):
        FNN(4, 1, 1.0, max_rules=10**9)
    with pytest.raises(ConfigError, match="option 'window'"):
        FNN(4, 1, 1.0, window=10**9)


class _Diverging:
    """A controller whose tau becomes infinite at its second step."""

    def __init__(self) -> None:
        self.k = 0

    def reset(self) -> None:
        self.k = 0

    def step(self, t, eta, nu, eta_d, eta_d_dot, eta_d_ddot):  # noqa: ANN001, ANN201
        self.k += 1
        return np.full(6, np.inf if self.k > 1 else 0.0)

    def diagnostics(self) -> dict:
        return {}


def test_non_finite_tau_message_is_one_line() -> None:
    from cosim.run import run_scenario

    scenario = load_scenario_text(TRIANGLE)
    result = run_scenario(scenario, duration=0.05, controller=_Diverging())
    assert result.status == "failed"
    assert "\n" not in result.message and "[inf, inf, inf, inf, inf, inf]" in result.message


def test_overflowing_metrics_print_short() -> None:
    from cosim.cli import _summary

    n = 5
    err = np.zeros((n, 8))
    err[:, 6] = [1e200, 1e300, 1e250, 1e308, 1.0]
    data = RunData(t=np.arange(n) * 0.01, signals={"/auv/error": err},
                   fields={"/auv/error": tuple(f"f{i}" for i in range(6)) +
                           ("position_error", "s_norm")},
                   events=[], metadata={}, status="failed", message="diverged\nbadly")
    m = compute_metrics(data)
    assert np.isfinite(m.rms_m) and m.rms_m == pytest.approx(1e308 / np.sqrt(5), rel=1e-3)
    text = _summary("diverging", data.status, data.message, m, data.metadata)
    assert max(len(line) for line in text.splitlines()) < 120 and "diverged badly" in text


# -- recordings --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return make_recordings(tmp_path_factory.mktemp("recordings"))


def _replay(path: Path, *extra: str) -> tuple[int, str]:
    rc, _out, err = _cli(["replay", str(path), *extra])
    return rc, err


def _chunks(data: bytes) -> list[tuple[int, int, int]]:
    return [r for r in records(data) if r[0] == 6]


def test_swapped_chunks_are_damage_not_time_running_backwards(
    recordings: list[Path], tmp_path: Path
) -> None:
    data = recordings[0].read_bytes()
    (_, a0, a1), (_, b0, b1) = _chunks(data)[1:3]
    bad = tmp_path / "swapped.mcap"
    bad.write_bytes(data[:a0] + data[b0:b1] + data[a1:b0] + data[a0:a1] + data[b1:])
    with pytest.raises(RecordingError, match="damaged recording: sample [0-9]+ is logged at .*"
                                             "consecutive"):
        read_run(bad)
    for extra in ((), ("--verify",)):
        rc, err = _replay(bad, *extra)
        assert rc == 2 and len(err.splitlines()) == 1 and "damaged recording" in err
        assert "FMU" not in err


def test_dropped_chunk_disagrees_with_the_summary_counts(
    recordings: list[Path], tmp_path: Path
) -> None:
    data = recordings[1].read_bytes()
    _, a0, a1 = _chunks(data)[-1]  # the last one: the samples before it stay consecutive
    bad = tmp_path / "dropped.mcap"
    bad.write_bytes(data[:a0] + data[a1:])
    with pytest.raises(RecordingError, match="damaged recording: the summary section"):
        read_run(bad)  # the summary section's offsets no longer match
    # with the footer's summary CRC zeroed ("not computed"), the counts still catch it
    cut = data[:a0] + data[a1:]
    bad.write_bytes(cut[:-12] + b"\0\0\0\0" + cut[-8:])
    with pytest.raises(RecordingError, match="'samples' but its summary record says"):
        read_run(bad)


def _metadata_record(data: bytes, name: str) -> tuple[int, int]:
    for op, start, end in records(data):
        (n,) = struct.unpack_from("<I", data, start + 9) if op == 12 else (0,)
        if op == 12 and data[start + 13 : start + 13 + n] == name.encode():
            return start, end
    raise AssertionError(name)


@pytest.mark.parametrize(("record", "needle"), [
    ("scenario", b'kind = "triangle"'),  # a byte of the recorded scenario text
    ("auv_cosim.run", b"dt"),  # a key of the run record
    ("run", b"n_steps"),
    (SUMMARY_RECORD, b"completed"),
])
def test_altered_metadata_is_refused(
    recordings: list[Path], tmp_path: Path, record: str, needle: bytes
) -> None:
    data = bytearray(recordings[0].read_bytes())
    start, end = _metadata_record(bytes(data), record)
    at = data.index(needle, start, end)
    data[at] ^= 0x01
    bad = tmp_path / "meta.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="damaged recording"):
        read_run(bad)
    rc, err = _replay(bad, "--verify")
    assert rc == 2 and len(err.splitlines()) == 1


def test_a_file_without_the_digest_is_still_read_and_its_scenario_checked(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from cosim.run import run_scenario

    add = McapFile.add_metadata

    def without_digest(self: McapFile, name: str, items: dict[str, str]) -> None:
        add(self, name, {k: v for k, v in items.items() if k != DIGEST_KEY})

    monkeypatch.setattr(McapFile, "add_metadata", without_digest)
    path = tmp_path / "old.mcap"
    run_scenario(load_scenario_text(TRIANGLE), out=path, duration=1.0)
    assert read_run(path, recover=False).status == "completed"
    data = bytearray(path.read_bytes())
    start, end = _metadata_record(bytes(data), "scenario")
    data[data.index(b"side = 600.0", start, end)] ^= 0x01
    path.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="scenario.toml attachment"):
        read_run(path)


# -- the seeded fuzz campaign --------------------------------------------------------------


def test_fuzz_scenarios(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    tally = scenario_campaign(150, seed=12, workdir=tmp_path)
    print(dict(tally.outcomes))
    assert not tally.bad, "\n".join(tally.bad[:5])
    assert tally.outcomes["load: ok"] > 0 and tally.outcomes["load: refused"] > 0
    assert sum(tally.outcomes.values()) == 300


def test_fuzz_recordings(recordings: list[Path], tmp_path: Path) -> None:
    tally = recording_campaign(80, seed=12, originals=recordings, workdir=tmp_path)
    print(dict(tally.outcomes))
    assert not tally.bad, "\n".join(tally.bad[:5])
    refused = sum(v for k, v in tally.outcomes.items() if "refused" in k)
    assert refused > 20 and tally.outcomes["replay: exit 2"] > 0
    assert any("splice" in k for k in tally.outcomes) and any("bomb" in k for k in tally.outcomes)


def test_fuzz_fmu_archives(tmp_path: Path) -> None:
    tally = fmu_campaign(30, seed=12, workdir=tmp_path)
    print(dict(tally.outcomes))
    assert not tally.bad, "\n".join(tally.bad[:5])
    assert sum(tally.outcomes.values()) == 60
    assert tally.outcomes["run --fmu: exit 2"] > 10


def test_readme_states_the_bounds_the_code_uses() -> None:
    from controllers._validate import MAX_RULE_STORAGE_BYTES
    from cosim import fmu_archive
    from cosim.current import MAX_SPEED_KN
    from cosim.recording.mcap_records import MAX_CHUNK_BYTES
    from cosim.recording.memory import MAX_MEMORY_BYTES
    from cosim.recording.reader import MAX_RATIO
    from cosim.scenario import MAX_SCENARIO_BYTES
    from cosim.trajectories import MAX_EXTENT_M, MAX_WAYPOINTS

    readme = (ROOT / "README.md").read_text()
    rows = {
        "cosim.limits.MAX_STEPS": f"{MAX_STEPS:,}",
        "cosim.recording.memory.MAX_MEMORY_BYTES": f"{MAX_MEMORY_BYTES // 2**30} GiB",
        "controllers._validate.MAX_RULE_STORAGE_BYTES": f"{MAX_RULE_STORAGE_BYTES // 2**30} GiB",
        "cosim.trajectories.MAX_EXTENT_M": f"{MAX_EXTENT_M / 1000:,.0f} km",
        "cosim.trajectories.MAX_WAYPOINTS": f"{MAX_WAYPOINTS:,}",
        "cosim.scenario.MAX_SCENARIO_BYTES": f"{MAX_SCENARIO_BYTES // 2**20} MiB",
        "cosim.current.MAX_SPEED_KN": f"{MAX_SPEED_KN:g} kn",
        "cosim.fmu_archive.MAX_ENTRIES": f"{fmu_archive.MAX_ENTRIES:,}",
        "cosim.fmu_archive.MAX_UNCOMPRESSED_BYTES":
            f"{fmu_archive.MAX_UNCOMPRESSED_BYTES // 2**30} GiB",
        "cosim.fmu_archive.MAX_MODEL_DESCRIPTION_BYTES":
            f"{fmu_archive.MAX_MODEL_DESCRIPTION_BYTES // 2**20} MiB",
        "cosim.recording.mcap_records.MAX_CHUNK_BYTES": f"{MAX_CHUNK_BYTES // 2**20} MiB",
        "cosim.recording.reader.MAX_RATIO": f"{MAX_RATIO} × its size",
    }
    for name, value in rows.items():
        assert f"| {value} | `{name}` |" in readme, name
    h = load_scenario_text(TRIANGLE)
    with pytest.raises(ScenarioError) as exc:
        h.replace(h=1e-9)
    assert f"`{str(exc.value).removesuffix(' (cosim.limits.MAX_STEPS)')}`" in readme
