"""Independent MCAP readers used by several tests: the Python ``mcap`` reader and @mcap/core."""

from __future__ import annotations

import collections
import json
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

JS_DIR = Path(__file__).resolve().parents[1] / "js"


@dataclass
class PythonRead:
    """What the Python ``mcap`` reader saw in a file (CRCs validated, times checked)."""

    counts: dict[str, int]
    statistics: dict[str, int]
    schemas: dict[str, str]
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    n_chunks: int


def read_with_python_mcap(path: Path) -> PythonRead:
    """Read every message with CRC validation; assert log_time = publish_time = timestamp."""
    counts: collections.Counter[str] = collections.Counter()
    schemas: dict[str, str] = {}
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == ""
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            schemas[channel.topic] = schema.name
            stamped = decoded.entities[0] if channel.topic == "/auv/hull" else decoded
            ts = stamped.timestamp.seconds * 1_000_000_000 + stamped.timestamp.nanos
            assert message.log_time == message.publish_time == ts, channel.topic
        by_id = {c.id: c.topic for c in summary.channels.values()}
        stats = {by_id[c]: n for c, n in summary.statistics.channel_message_counts.items()}
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = {a.name: a.data for a in reader.iter_attachments()}
    return PythonRead(dict(counts), stats, schemas, meta, attachments, len(summary.chunk_indexes))


def run_node_reader(path: Path) -> subprocess.CompletedProcess[str]:
    """Run tests/js/read_mcap.mjs (the TypeScript reference reader) on a file."""
    if not (JS_DIR / "node_modules" / "@mcap" / "core").is_dir():
        pytest.fail("tests/js/node_modules is missing: run `npm ci --prefix tests/js`")
    node = shutil.which("node")
    if node is None:
        pytest.fail("node (Node.js >= 18) is not on PATH; it runs tests/js/read_mcap.mjs")
    return subprocess.run(
        [node, str(JS_DIR / "read_mcap.mjs"), str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def read_with_node(path: Path) -> dict:
    """The TypeScript reader's JSON report of a file (which it must read without error)."""
    proc = run_node_reader(path)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)
