"""FMU archives are bounded before anything is unpacked or parsed (issue 17, items 3 and 14).

Zip bombs of every kind the bounds name (too many entries, too much unpacked in all, a huge
modelDescription.xml), an entry whose data lies about its size, files that are no FMU and a
FIFO: ``run --fmu BAD`` and a scenario's ``[plant] fmu = BAD`` both exit 2 in one line
naming the file, under a 2 GiB address-space limit and without filling the disk.
"""

from __future__ import annotations

import os
import random
import resource
import struct
import subprocess
import sys
import zipfile
import zlib
from pathlib import Path

import pytest

from cosim.errors import BadFMUError
from cosim.fmu_archive import (
    MAX_ENTRIES,
    MAX_MODEL_DESCRIPTION_BYTES,
    MAX_UNCOMPRESSED_BYTES,
    check_fmu_archive,
)

ROOT = Path(__file__).resolve().parents[2]
TRIANGLE = (ROOT / "results" / "scenarios" / "triangle_pd.toml").read_text()
ZEROS = MAX_MODEL_DESCRIPTION_BYTES + (1 << 20)  # one entry of this many zero bytes


@pytest.fixture(scope="module")
def zero_stream() -> tuple[bytes, int]:
    """Raw deflate of ZEROS zero bytes (about 65 KB) and its CRC-32."""
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = bytes(1 << 20)
    data = b"".join(c.compress(block) for _ in range(ZEROS >> 20)) + c.flush()
    crc = 0
    for _ in range(ZEROS >> 20):
        crc = zlib.crc32(block, crc)
    return data, crc


def write_zip(path: Path, entries: list[tuple[str, bytes, int, int]]) -> None:
    """Write a ZIP of (name, raw deflate data, CRC-32, unpacked size) entries, by hand.

    The sizes are whatever the entries say (zipfile would compress the data itself).
    """
    out, central = bytearray(), bytearray()
    for name, data, crc, size in entries:
        n = name.encode()
        at = len(out)
        out += struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 0x21, crc, len(data),
                           size, len(n), 0) + n + data
        central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, 8, 0, 0x21, crc,
                               len(data), size, len(n), 0, 0, 0, 0, 0, at) + n
    end = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(entries), len(entries), len(central),
                      len(out), 0)
    path.write_bytes(bytes(out + central + end))


def _deflate(data: bytes) -> bytes:
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    return c.compress(data) + c.flush()


def _md() -> bytes:
    from cosim import fmu_path

    with zipfile.ZipFile(fmu_path()) as zf:
        return zf.read("modelDescription.xml")


def make_bad_fmu(kind: str, d: Path, zero_stream: tuple[bytes, int], rng: random.Random) -> Path:
    path = d / f"{kind}.fmu"
    md = _md()
    md_entry = ("modelDescription.xml", _deflate(md), zlib.crc32(md), len(md))
    zeros, crc = zero_stream
    if kind == "too_many_entries":
        with zipfile.ZipFile(path, "w") as zf:
            zf.writestr("modelDescription.xml", md)
            for i in range(MAX_ENTRIES + rng.randint(0, 50)):
                zf.writestr(f"resources/{i}", b"")
    elif kind == "unpacks_too_far":  # about 1.1 MB on disk
        n = MAX_UNCOMPRESSED_BYTES // ZEROS + 1 + rng.randint(0, 3)
        write_zip(path, [md_entry] + [(f"resources/{i}.bin", zeros, crc, ZEROS)
                                      for i in range(n)])
    elif kind == "huge_model_description":
        write_zip(path, [("modelDescription.xml", zeros, crc, ZEROS)])
    elif kind == "lying_sizes":  # a 64 MiB stream declared as 1000 bytes
        write_zip(path, [md_entry, ("binaries/linux64/AUV6DOF.so", zeros, crc, 1000)])
    elif kind == "not_a_zip":
        path.write_bytes(bytes(rng.randrange(256) for _ in range(rng.randint(0, 5000))))
    elif kind == "no_model_description":
        with zipfile.ZipFile(path, "w") as zf:
            zf.writestr("binaries/linux64/AUV6DOF.so", b"\0" * 100)
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        raise AssertionError(kind)
    return path


KINDS = ["too_many_entries", "unpacks_too_far", "huge_model_description", "lying_sizes",
         "not_a_zip", "no_model_description", "fifo"]


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True,
                          text=True, cwd=cwd, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                          timeout=120, preexec_fn=_limit_memory)


@pytest.mark.parametrize("kind", KINDS)
def test_a_bad_fmu_archive_is_bad_input_both_ways(
        kind: str, tmp_path: Path, zero_stream: tuple[bytes, int]) -> None:
    bad = make_bad_fmu(kind, tmp_path, zero_stream, random.Random(kind))
    scenario = tmp_path / "s.toml"
    scenario.write_text(TRIANGLE + f'\n[plant]\nfmu = "{bad.name}"\n')
    plain = tmp_path / "plain.toml"
    plain.write_text(TRIANGLE)
    for args in (["run", str(plain), "--fmu", str(bad), "--duration", "0.1"],
                 ["run", str(scenario), "--duration", "0.1"]):
        r = _cli(args, tmp_path)
        err = r.stderr.strip()
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    # nothing was unpacked next to it or left in the temporary folder
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([bad.name, "s.toml",
                                                                "plain.toml"])


@pytest.mark.parametrize("kind", [k for k in KINDS if k not in ("lying_sizes",)])
def test_check_fmu_archive_names_the_bound(
        kind: str, tmp_path: Path, zero_stream: tuple[bytes, int]) -> None:
    bad = make_bad_fmu(kind, tmp_path, zero_stream, random.Random(1))
    with pytest.raises(BadFMUError) as info:
        check_fmu_archive(bad)
    text = str(info.value)
    want = {"too_many_entries": "MAX_ENTRIES", "unpacks_too_far": "MAX_UNCOMPRESSED_BYTES",
            "huge_model_description": "MAX_MODEL_DESCRIPTION_BYTES", "not_a_zip": "not an FMU",
            "no_model_description": "no modelDescription.xml", "fifo": "a FIFO"}[kind]
    assert want in text and str(bad) in text


def test_an_entry_is_never_unpacked_past_its_declared_size(
        tmp_path: Path, zero_stream: tuple[bytes, int]) -> None:
    """What the bounds rely on: zipfile stops an entry at its declared size (and fails its CRC)."""
    bad = make_bad_fmu("lying_sizes", tmp_path, zero_stream, random.Random(0))
    check_fmu_archive(bad)  # within the bounds as declared
    got = 0
    with zipfile.ZipFile(bad) as zf, zf.open("binaries/linux64/AUV6DOF.so") as f:
        with pytest.raises(zipfile.BadZipFile, match="CRC"):
            while piece := f.read(100):
                got += len(piece)
    assert got <= 1000  # of the 65 MiB the stream holds


def test_the_bundled_fmus_are_well_within_the_bounds() -> None:
    from cosim import fmu_path

    for version in ("2.0", "3.0"):
        with zipfile.ZipFile(fmu_path(version)) as zf:
            infos = zf.infolist()
        assert len(infos) * 10 < MAX_ENTRIES
        assert sum(i.file_size for i in infos) * 10 < MAX_UNCOMPRESSED_BYTES
        check_fmu_archive(fmu_path(version))
