"""``auv-cosim export-fmu`` as a user meets it: what it writes, what it says, how it fails.

The all-platform run itself is the ``exported_dir`` fixture (``.ci/run`` runs it); the
platform tests check what it wrote. Here: a machine without some toolchains (simulated by naming
a compiler that does not run, ``-D AUV_ZIG=/bin/false`` or ``-D AUV_MINGW_CXX_<triple>=/bin/false``:
the build treats a toolchain that does not run as missing, like one that is not installed) gets
what it can build and the list of what is missing with the package that adds each; with
``--all-platforms`` it gets exit status 2 and one line naming the packages, and no archive. Bad
arguments exit 2 in one line; a failing build exits 1 and keeps its log.
"""

from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

NO_ZIG = ("-D", "AUV_ZIG=/bin/false")
NO_I686 = ("-D", "AUV_MINGW_CXX_i686_w64_mingw32=/bin/false")
ZIG_PLATFORMS = ("x86_64-linux", "aarch64-linux", "x86_64-darwin", "aarch64-darwin")


def export(*args: str, timeout: float = 1800) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cosim.cli", "export-fmu", *args],
                          capture_output=True, text=True, timeout=timeout)


def _one_error_line(proc: subprocess.CompletedProcess[str]) -> str:
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("auv-cosim: error: ") and "Traceback" not in proc.stderr
    return lines[0]


def test_all_platforms_with_a_missing_toolchain_is_one_line_and_exit_2(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = export("--all-platforms", "--out", str(out), *NO_I686, *NO_ZIG)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    line = _one_error_line(proc)
    print(line)
    assert "x86-windows" in line and "apt-get install g++-mingw-w64-i686-posix" in line
    for platform in ZIG_PLATFORMS:
        assert platform in line
    assert "pip install ziglang" in line
    assert "x86_64-windows" not in line  # it is there
    assert not out.exists() or not list(out.iterdir()), "no archive may be written"


def test_without_all_platforms_it_writes_what_this_machine_builds(tmp_path: Path) -> None:
    from cosim import fmu_path

    out = tmp_path / "out"
    proc = export("--out", str(out), *NO_I686, *NO_ZIG)
    print(proc.stdout, proc.stderr)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for platform in ZIG_PLATFORMS:
        assert re.search(rf"without {platform}: no zig \(pip install ziglang", proc.stdout), \
            platform
    assert ("without x86-windows: no i686-w64-mingw32-g++ "
            "(apt-get install g++-mingw-w64-i686-posix)") in proc.stdout
    assert "x86_64-linux is this machine's own build" in proc.stdout
    # every FMU of the project: the plant's, the controller's and the mission's, both versions
    installed = {fmu_path(version, model=model).name: fmu_path(version, model=model)
                 for model in ("plant", "controller", "mission") for version in ("2.0", "3.0")}
    assert sorted(p.name for p in out.iterdir()) == sorted(installed)
    for name, path in installed.items():
        folders = ["x86_64-linux", "x86_64-windows"] if "-fmi3" in name else ["linux64", "win64"]
        with zipfile.ZipFile(out / name) as z:
            found = sorted({n.split("/")[1] for n in z.namelist() if n.startswith("binaries/")})
        assert found == folders, name
        assert f"wrote {out / name}" in proc.stdout
        # this machine's platforms only: the archives pip install . made, byte for byte
        assert (out / name).read_bytes() == path.read_bytes(), name


@pytest.mark.parametrize(("args", "message"), [
    (("-D", "AUV_WERROR"), "-D AUV_WERROR: expected NAME=VALUE"),
    (("--jobs", "0"), "--jobs 0: must be >= 1"),
    (("--source", "/nonexistent/fmu_src"), "no CMakeLists.txt there"),
])
def test_bad_arguments_are_one_line_and_exit_2(tmp_path: Path, args: tuple[str, ...],
                                               message: str) -> None:
    proc = export("--out", str(tmp_path / "out"), *args)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert message in _one_error_line(proc)


def test_out_naming_a_file_is_exit_2(tmp_path: Path) -> None:
    target = tmp_path / "taken"
    target.write_text("not a folder")
    proc = export("--out", str(target))
    assert proc.returncode == 2
    assert "exists and is not a folder" in _one_error_line(proc)
    assert target.read_text() == "not a folder"


def test_a_failing_build_exits_1_and_keeps_its_log(tmp_path: Path) -> None:
    build = tmp_path / "build"
    proc = export("--out", str(tmp_path / "out"), "--build-dir", str(build),
                  "-D", "CMAKE_CXX_FLAGS=--no-such-compiler-flag", *NO_ZIG, *NO_I686)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    first = proc.stderr.splitlines()[0]
    assert first.startswith("auv-cosim: error: ") and "failed" in first, proc.stderr
    assert str(build / "export.log") in first
    assert (build / "export.log").stat().st_size > 0
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()
