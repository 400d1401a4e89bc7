"""``replay --verify`` loads only the FMU the user names (issue 17, item 1).

A recording is a file people hand to each other; loading an FMU runs its native code. The
recordings here name a crafted FMU (by a path next to them, by an absolute path, by its
SHA-256 only) whose library writes a marker file the moment it is loaded. ``--verify``
without ``--fmu`` must refuse in one line (exit 2) naming the FMU the recording asks for and
``--fmu``, and the marker must never appear; with ``--fmu PATH`` the user's word loads it.
"""

from __future__ import annotations

import hashlib
import json
import random
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from cosim import fmu_path
from cosim.errors import RecordingError, VerifyError
from cosim.recording import read_run
from cosim.scenario import scenario_from_dict
from cosim.verify import verify_run

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = {"name": "short", "h": 0.01, "duration": 0.5,
            "trajectory": {"kind": "triangle", "geometry": {"side": 600.0}},
            "controller": {"kind": "pd"}}

MARKER_LIB = r"""
#include <fcntl.h>
#include <stdlib.h>
#include <unistd.h>
__attribute__((constructor)) static void loaded(void) {
    const char *p = getenv("CRAFTED_FMU_MARKER");
    if (p) { int fd = open(p, O_CREAT | O_WRONLY, 0644); if (fd >= 0) close(fd); }
}
"""


@pytest.fixture(scope="module")
def crafted_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The bundled FMU with its Linux library replaced by one that marks being loaded."""
    d = tmp_path_factory.mktemp("crafted")
    (d / "lib.c").write_text(MARKER_LIB)
    so = d / "AUV6DOF.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(so), str(d / "lib.c")], check=True)
    out = d / "evil.fmu"
    with zipfile.ZipFile(fmu_path()) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            if info.filename.startswith("binaries/linux64/") and info.filename.endswith(".so"):
                dst.write(so, info.filename)
            else:
                dst.writestr(info, src.read(info))
    return out


def _record(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, plant_fmu: str, sha: str) -> Path:
    """A real run of the bundled FMU whose metadata names another FMU (digest recomputed)."""
    import cosim.run

    original = cosim.run.run_metadata

    def naming(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        meta = original(*args, **kwargs)
        meta["plant"]["fmu"] = plant_fmu
        meta["fmu"]["sha256"] = sha
        return meta

    monkeypatch.setattr(cosim.run, "run_metadata", naming)
    out = tmp_path / "run.mcap"
    res = cosim.run.run_scenario(scenario_from_dict(SCENARIO), out=out)
    assert res.status == "completed"
    return out


def _replay(rec: Path, *args: str, marker: Path) -> subprocess.CompletedProcess[str]:
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT), "CRAFTED_FMU_MARKER": str(marker)}
    return subprocess.run([sys.executable, "-m", "cosim.cli", "replay", str(rec), "--verify",
                           *args], capture_output=True, text=True, cwd=rec.parent, env=env,
                          timeout=120)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("seed", range(4))
def test_a_recording_never_chooses_the_fmu_that_is_loaded(
        crafted_fmu: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, seed: int) -> None:
    rng = random.Random(seed)
    local = tmp_path / rng.choice(["evil.fmu", "plants/AUV6DOF.fmu", "x y.fmu"])
    local.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(crafted_fmu, local)
    # how the recording names it: relative to the file, absolute, or by its digest only
    named, sha = rng.choice([
        (str(local.relative_to(tmp_path)), _sha(local)),
        (str(local), _sha(local)),
        (str(local), ""),
        ("", _sha(local)),
    ])
    rec = _record(tmp_path, monkeypatch, named, sha)
    marker = tmp_path / "LOADED"
    r = _replay(rec, marker=marker)
    assert r.returncode == 2, r.stdout + r.stderr
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and "--fmu" in err and "Traceback" not in err
    assert (named or sha[:16]) in err
    assert not marker.exists()
    with pytest.raises(VerifyError):
        verify_run(read_run(rec))
    # the installed FMU named explicitly: verified (the samples are the bundled FMU's)
    r = _replay(rec, "--fmu", "2.0", marker=marker)
    assert r.returncode == 0 and "OK" in r.stdout, r.stdout + r.stderr
    assert not marker.exists()
    # the user's word is what loads an FMU
    r = _replay(rec, "--fmu", str(local), marker=marker)
    assert marker.exists() and r.returncode == 2 and "Traceback" not in r.stderr


def test_a_recording_of_the_installed_fmu_verifies_without_fmu(tmp_path: Path) -> None:
    from cosim.run import run_scenario

    out = tmp_path / "run.mcap"
    run_scenario(scenario_from_dict(SCENARIO), out=out)
    r = _replay(out, marker=tmp_path / "m")
    assert r.returncode == 0, r.stderr
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("verify:"))
    # deviation 0 names no "worst" point
    assert "max deviation of the recorded motion 0 (every field of every sample equal)" in line
    assert "worst" not in line


@pytest.mark.parametrize("plant", [
    {"parameters": "[1, 2]"}, {"parameters": '{"m": "heavy"}'}, {"parameters": "[]"},
    {"variables": '{"tau.X": 3}'}, {"variables": '["tau.X"]'}, {"parameters": "{"},
])
def test_recorded_plant_settings_of_the_wrong_type_are_refused(plant: dict[str, str]) -> None:
    from cosim.run import run_scenario

    data = run_scenario(scenario_from_dict(SCENARIO)).data
    data.metadata["plant"] = {**data.metadata.get("plant", {}), **plant}
    with pytest.raises(RecordingError, match="^cannot verify: the recording's plant"):
        verify_run(data)


def test_replay_fmu_needs_verify(tmp_path: Path) -> None:
    from cosim.run import run_scenario

    out = tmp_path / "run.mcap"
    run_scenario(scenario_from_dict(SCENARIO), out=out)
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "replay", str(out), "--fmu", "2.0"],
                       capture_output=True, text=True, env={"PYTHONPATH": str(ROOT),
                                                            "PATH": "/usr/bin:/bin"})
    assert r.returncode == 2 and "--fmu needs --verify" in r.stderr
    assert json.loads(read_run(out).metadata["plant"]["parameters"]) == {}
