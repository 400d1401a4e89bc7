"""`pymcap-cli doctor` (an independent MCAP spec checker) finds nothing wrong in our files."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

from cosim.recording import McapRecorder
from cosim.recording.synthetic import drive, synthetic_run_info


def _doctor(path: Path, *, clean: bool = True) -> tuple[dict, list[dict]]:
    exe = shutil.which("pymcap-cli")
    if exe is None:
        pytest.fail("pymcap-cli is not installed: run `pip install pymcap-cli`")
    proc = subprocess.run(
        [exe, "doctor", str(path), "--strict-message-order", "--format", "jsonl"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    if clean:
        assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = [json.loads(line) for line in proc.stdout.splitlines() if line.strip()]
    summary = [x for x in lines if x.get("type") == "summary"]
    assert len(summary) == 1, proc.stdout
    return summary[0], [x for x in lines if x.get("type") == "finding"]


@pytest.mark.parametrize("chunk_size", [1 << 20, 256 * 1024])
def test_doctor_reports_no_error_or_warning(tmp_path: Path, chunk_size: int) -> None:
    path = tmp_path / "run.mcap"
    drive([McapRecorder(path, chunk_size=chunk_size)], synthetic_run_info(1500))
    summary, findings = _doctor(path)
    assert summary["complete"] is True
    assert summary["chunks"] >= 1 and summary["messages"] > 6 * 1500
    bad = [f for f in findings if f["severity"] in ("error", "warning")]
    assert bad == [], bad
    assert summary["errors"] == 0 and summary["warnings"] == 0


def test_doctor_sees_complete_chunks_of_a_truncated_file(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    drive([McapRecorder(path, chunk_size=64 * 1024)], synthetic_run_info(1500))
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    data = path.read_bytes()
    cut_at = len(data) // 2
    last_chunk = max(
        c.chunk_start_offset for c in summary.chunk_indexes if c.chunk_start_offset < cut_at
    )
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:cut_at])
    result, findings = _doctor(cut, clean=False)
    errors = [f for f in findings if f["severity"] == "error"]
    # only the missing end of the file is an error (the last chunk may have lost its
    # message indexes); every chunk before it is sound
    end_of_file = {"BAD_TRAILING_MAGIC", "MISSING_FOOTER", "MISSING_DATA_END"}
    for f in errors:
        ok = (
            f["code"] in end_of_file
            or f["code"].startswith("TRUNCATED_RECORD")
            or (f["code"] == "MISSING_MESSAGE_INDEX" and f["offset"] == last_chunk)
        )
        assert ok, f
    assert "MISSING_FOOTER" in {f["code"] for f in errors}
    assert result["chunks"] >= 2
