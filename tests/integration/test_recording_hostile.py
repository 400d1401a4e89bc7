"""Hostile recordings and paths (issue 17, items 8, 9, 11, 12, 13).

- Decompression bombs: a chunk that claims a terabyte, chunks of zstd-packed messages that
  unpack thousands of times their size, a huge file without the MCAP magic: refused in one
  line (exit 2) under a 2 GiB address-space limit.
- Splices: a metadata record added or repeated anywhere, a record after the run summary, a
  channel redefined inside a chunk with x and y swapped, a summary-section copy altered, an
  attachment replaced with a valid CRC: never read as ``completed``; ``--verify`` refuses
  the file as damaged instead of blaming the recording's motion.
- Non-regular inputs (``/dev/zero``, a FIFO, a folder) for ``run`` and ``replay``: refused
  at once, never read without end.
- Two ``auv-cosim run`` with one ``--out`` at the same time: both exit 0 and the file is one
  whole recording of one of them.
"""

from __future__ import annotations

import os
import random
import resource
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
import zstandard

from cosim.errors import RecordingError
from cosim.recording import mcap_records as R
from cosim.recording import read_run
from cosim.recording.mcap_records import MAX_CHUNK_BYTES
from cosim.recording.reader import MAX_RATIO
from cosim.run import run_scenario
from cosim.scenario import scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
TRIANGLE = (ROOT / "results" / "scenarios" / "triangle_pd.toml").read_text()
SCENARIO = {"name": "short", "h": 0.01, "duration": 3.0,
            "trajectory": {"kind": "triangle", "geometry": {"side": 600.0}},
            "controller": {"kind": "pd"}}


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))


def cli(*args: str, cwd: Path | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True,
                          text=True, cwd=cwd, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                          timeout=timeout, preexec_fn=_limit_memory)


def one_line_exit_2(r: subprocess.CompletedProcess, *words: str) -> None:
    err = r.stderr.strip()
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real 3 s run recorded in small chunks (so a file has several)."""
    from cosim.recording import McapRecorder

    d = tmp_path_factory.mktemp("rec")
    out = d / "run.mcap"
    res = run_scenario(scenario_from_dict(SCENARIO), recorders=[McapRecorder(out,
                                                                             chunk_size=1 << 14)])
    assert res.status == "completed"
    return out


def top_records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, start, end) of every record up to and including the footer."""
    out, pos = [], len(R.MAGIC)
    while pos + 9 <= len(data):
        op, length = R.RECORD_HEAD.unpack_from(data, pos)
        out.append((op, pos, pos + 9 + length))
        if op == R.OP_FOOTER:
            break
        pos += 9 + length
    return out


def no_summary_crc(data: bytes) -> bytes:
    """Zero the footer's summary CRC ("not computed"), so later checks are what decide."""
    return data[:-12] + b"\0\0\0\0" + data[-8:]


def insert(data: bytes, at: int, record: bytes) -> bytes:
    return no_summary_crc(data[:at] + record + data[at:])


def chunk(raw: bytes, compression: str = "", claimed: int | None = None) -> bytes:
    body = raw if compression == "" else zstandard.ZstdCompressor(level=19).compress(raw)
    size = len(raw) if claimed is None else claimed
    return R.chunk_head(0, 0, size, zlib.crc32(raw), compression, len(body)) + body


def _swapped_channel(data: bytes) -> bytes:
    """The /auv/state channel record with x and y swapped in its field names."""
    for op, s, e in top_records(data):
        if op == R.OP_CHANNEL:
            cid, sid, topic, enc, meta = R.parse_channel(memoryview(data)[s + 9 : e])
            if topic == "/auv/state":
                fields = meta["auv_cosim.fields"]
                meta["auv_cosim.fields"] = fields.replace('"x"', '"@"').replace(
                    '"y"', '"x"').replace('"@"', '"y"')
                assert meta["auv_cosim.fields"] != fields
                return R.channel(cid, sid, topic, enc, meta)
    raise AssertionError("no /auv/state channel")


def _positions(data: bytes) -> dict[str, int]:
    recs = top_records(data)
    chunks = [s for op, s, _ in recs if op == R.OP_CHUNK]
    summary_meta = [s for op, s, e in recs if op == R.OP_METADATA
                    and b"auv_cosim.summary" in data[s : s + 40]]
    data_end = next(s for op, s, _ in recs if op == R.OP_DATA_END)
    return {"between_chunks": chunks[len(chunks) // 2], "after_summary": data_end,
            "before_summary": summary_meta[0]}


SPLICES = ["scenario_again", "new_metadata", "after_summary", "channel_in_chunk",
           "channel_rewritten", "summary_copy", "attachment_replaced", "schema_in_chunk"]


def splice(kind: str, data: bytes, rng: random.Random) -> tuple[bytes, str]:
    """Return the spliced file and the words its refusal must contain."""
    where = _positions(data)
    other = R.metadata("scenario", {"name": "another_run", "toml": 'name = "another_run"\n'})
    if kind == "scenario_again":
        at = where[rng.choice(["between_chunks", "before_summary"])]
        return insert(data, at, other), "a second metadata record 'scenario'"
    if kind == "new_metadata":
        at = where[rng.choice(["between_chunks", "before_summary"])]
        return insert(data, at, R.metadata("notes", {"by": "someone"})), "do not match"
    if kind == "after_summary":
        rec = rng.choice([other, R.metadata("notes", {"a": "b"}), _swapped_channel(data)])
        return insert(data, where["after_summary"], rec), "after the 'auv_cosim.summary'"
    if kind == "channel_in_chunk":
        return (insert(data, where["between_chunks"], chunk(_swapped_channel(data))),
                "defined twice, differently")
    if kind == "schema_in_chunk":
        rec = R.schema(1, "auv_cosim.Other", "protobuf", b"\x0a\x00")
        return insert(data, where["between_chunks"], chunk(rec)), "defined twice, differently"
    if kind == "channel_rewritten":  # in place, lengths kept, the digest not recomputed
        new = _swapped_channel(data)
        for op, s, e in top_records(data):
            if op == R.OP_CHANNEL and b"/auv/state" in data[s:e]:
                assert e - s == len(new)
                # the summary section's copy, checked during the walk, disagrees first
                return (no_summary_crc(data[:s] + new + data[e:]),
                        "summary section's channel 1")
    if kind == "summary_copy":
        new = _swapped_channel(data)
        recs = top_records(data)
        end_at = next(s for op, s, _ in recs if op == R.OP_DATA_END)
        for op, s, e in recs:
            if op == R.OP_CHANNEL and s > end_at and b"/auv/state" in data[s:e]:
                return no_summary_crc(data[:s] + new + data[e:]), "summary section's channel"
    if kind == "attachment_replaced":  # a valid CRC, the same length
        for op, s, e in top_records(data):
            if op == R.OP_ATTACHMENT and b"modelDescription.xml" in data[s : s + 80]:
                body = bytearray(data[s + 9 : e - 4])
                i = body.index(b"description=") if b"description=" in body else len(body) // 2
                body[i] ^= 0x20
                rec = R.record(R.OP_ATTACHMENT, bytes(body) + struct.pack("<I", zlib.crc32(body)))
                return no_summary_crc(data[:s] + rec + data[e:]), "do not match"
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", SPLICES)
@pytest.mark.parametrize("seed", range(2))
def test_a_spliced_record_is_never_read_as_completed(
        recording: Path, tmp_path: Path, kind: str, seed: int) -> None:
    data = recording.read_bytes()
    assert read_run(recording).status == "completed"
    bad, words = splice(kind, data, random.Random(seed))
    path = tmp_path / "spliced.mcap"
    path.write_bytes(bad)
    with pytest.raises(RecordingError, match="damaged recording") as info:
        read_run(path)
    assert words in str(info.value), str(info.value)
    r = cli("replay", str(path), "--verify")
    one_line_exit_2(r, "damaged recording")
    assert "verify:" not in r.stdout  # the tampering is blamed, not the motion


def test_a_chunk_claiming_a_terabyte_is_refused_before_decompression(
        recording: Path, tmp_path: Path) -> None:
    data = recording.read_bytes()
    at = _positions(data)["between_chunks"]
    for claimed, words in ((1 << 40, "MAX_CHUNK_BYTES"), (MAX_CHUNK_BYTES - 1, "MAX_RATIO")):
        raw = b"\0" * 1000
        bomb = chunk(raw, "zstd", claimed=claimed)
        path = tmp_path / "tb.mcap"
        # a small file: one chunk of MAX_CHUNK_BYTES is over its budget only if the rest is tiny
        small = data if claimed == 1 << 40 else data[: _positions(data)["between_chunks"]]
        path.write_bytes(insert(data, at, bomb) if claimed == 1 << 40 else small + bomb)
        with pytest.raises(RecordingError, match=words):
            read_run(path)
        one_line_exit_2(cli("replay", str(path)), words)


def test_a_zstd_bomb_of_valid_messages_stays_within_its_budget(
        recording: Path, tmp_path: Path) -> None:
    """Chunks of one message repeated: each unpacks about 4000 : 1 (a 190 KB file held 5.8 GB)."""
    data = recording.read_bytes()
    message = R.record(R.OP_MESSAGE, R.MESSAGE.pack(1, 0, 0, 0) + b"\x09" + b"\0" * 8)
    raw = message * ((MAX_CHUNK_BYTES // 2) // len(message))
    one = chunk(raw, "zstd")
    assert len(raw) / len(one) > 20 * MAX_RATIO
    n = 40
    at = _positions(data)["between_chunks"]
    path = tmp_path / "bomb.mcap"
    path.write_bytes(no_summary_crc(data[:at] + one * n + data[at:]))
    assert path.stat().st_size < len(data) + 200_000  # ~40 x 16 MiB claimed
    with pytest.raises(RecordingError, match="MAX_RATIO"):
        read_run(path)
    one_line_exit_2(cli("replay", str(path)), "decompression bomb")


def test_the_magic_is_checked_before_a_file_is_read(tmp_path: Path) -> None:
    big = tmp_path / "big.mcap"
    with big.open("wb") as f:  # 4 GiB, sparse: reading it whole would exceed the 2 GiB limit
        f.write(b"not mcap")
        f.truncate(4 << 30)
    one_line_exit_2(cli("replay", str(big)), "not an MCAP file")


@pytest.mark.parametrize("kind", ["dev_zero", "fifo", "folder"])
def test_non_regular_inputs_are_refused_at_once(tmp_path: Path, kind: str) -> None:
    if kind == "dev_zero":
        target, what = Path("/dev/zero"), "character device"
    elif kind == "fifo":
        target, what = tmp_path / "pipe", "FIFO"
        os.mkfifo(target)
    else:
        target, what = tmp_path / "dir.toml", "directory"
        target.mkdir()
    scenario = tmp_path / "s.toml"
    scenario.write_text(TRIANGLE)
    one_line_exit_2(cli("run", str(target), timeout=30), "not a regular file")
    one_line_exit_2(cli("replay", str(target), timeout=30), what, "not a regular file")


def test_output_paths_through_a_file_and_bad_plot_names(recording: Path, tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    scenario = tmp_path / "s.toml"
    scenario.write_text(TRIANGLE)
    one_line_exit_2(cli("run", str(scenario), "--duration", "0.1", "--out",
                        str(afile / "x.mcap")), "x.mcap")
    one_line_exit_2(cli("replay", str(recording), "--plot", str(afile / "x.png")),
                    "is a file, not a folder")
    one_line_exit_2(cli("replay", str(recording), "--plot", str(tmp_path / "x.txt")),
                    "not a figure file")
    assert not (tmp_path / "x.txt").exists()


CONCURRENT = 3


def test_concurrent_runs_with_one_out_leave_one_whole_recording(tmp_path: Path) -> None:
    """Real processes at once; different scenarios so a mix would show."""
    out = tmp_path / "same.mcap"
    procs = []
    for i in range(CONCURRENT):
        s = tmp_path / f"s{i}.toml"
        s.write_text(TRIANGLE.replace('name = "triangle_pd"', f'name = "writer{i}"'))
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "cosim.cli", "run", str(s), "--out", str(out), "--duration",
             str(20 + 5 * i)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env=dict(os.environ, PYTHONPATH=str(ROOT))))
    for p in procs:
        stdout, stderr = p.communicate(timeout=300)
        assert p.returncode == 0, stderr
    back = read_run(out, recover=False)
    assert back.status == "completed"
    name = back.metadata["scenario"]["name"]
    i = int(name.removeprefix("writer"))
    assert back.t.size == (20 + 5 * i) * 100 + 1
    assert np.all(np.diff(back.t) > 0)
    assert not list(tmp_path.glob("same.partial-*"))
