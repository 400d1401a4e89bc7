"""Per-sample cost of the recorders (prints figures; not a test).

Measured in one run on the same pre-generated samples of the default-like channel
set (82 doubles in 6 topics, plus the ned -> auv transform): InMemoryRecorder,
McapRecorder (everything included: chunk compression, CRCs, index building,
flushes once a second), and for comparison the straightforward way with the
libraries (protobuf message objects reused, fields set one by one, serialized,
written with ``mcap.writer.Writer.add_message``) and JSON encoding of the same
signals (NaN/Inf mapped to null). Also the cost of read_run per sample.

Times are CPU times, best of ``--repeat``, so that other load on a shared machine
inflates them less than wall time would: ``time.thread_time`` of the recording thread
(what the simulation loop pays; McapRecorder compresses closed chunks on a worker
thread by default), and for McapRecorder also ``time.process_time`` (all threads).
The samples are smooth random walks, about as compressible as a real run.

``--size`` instead records a real closed-loop run (the triangle scenario with the
adaptive controller, ``--duration`` s) and prints what its bytes are made of: file
bytes per sample, message indexes, the chunks' compression ratio, each topic's share,
and the ratio and speed of zstd level 1, level 3, ``CHUNK_COMPRESSION`` and an optimal
parser on the
same chunk contents.

Usage: python benchmarks/bench_recording.py [--samples N] [--repeat R]
       python benchmarks/bench_recording.py --size [--duration S]
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from mcap.writer import Writer

from cosim.recording import InMemoryRecorder, McapRecorder, read_run
from cosim.recording.scene import euler_to_quaternion
from cosim.recording.schemas import file_descriptor_set, signal_message_classes
from cosim.recording.synthetic import synthetic_run_info


def make_samples(info, n: int, seed: int = 1) -> list[list[np.ndarray]]:
    """Smooth signals (random walks), about as compressible as a real run's."""
    rng = np.random.default_rng(seed)
    walks = [
        np.cumsum(rng.normal(scale=1e-3, size=(n, len(ch.fields))), axis=0) for ch in info.channels
    ]
    return [[np.ascontiguousarray(w[k]) for w in walks] for k in range(n)]


def time_recorder(make, info, samples) -> float:
    """CPU time of the recording thread only (a chunk writer thread is not counted)."""
    rec = make()
    t = time.thread_time()
    rec.start(info)
    for k, values in enumerate(samples):
        rec.sample(k, values)
    rec.finish("completed")
    return (time.thread_time() - t) / len(samples) * 1e6


def time_recorder_process(make, info, samples) -> float:
    """CPU time of the whole process (the chunk writer thread included)."""
    rec = make()
    t = time.process_time()
    rec.start(info)
    for k, values in enumerate(samples):
        rec.sample(k, values)
    rec.finish("completed")
    return (time.process_time() - t) / len(samples) * 1e6


def time_library_writer(info, samples, path: Path) -> float:
    """Protobuf objects + mcap.writer.Writer, one add_message per message."""
    topics = [ch.topic for ch in info.channels]
    classes, names, pb_fields = signal_message_classes(topics, [ch.fields for ch in info.channels])
    t = time.process_time()
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="")
        cids, msgs = [], []
        for topic, cls, name in zip(topics, classes, names, strict=True):
            sid = w.register_schema(name, "protobuf", file_descriptor_set(cls.DESCRIPTOR))
            cids.append(w.register_channel(topic, "protobuf", sid))
            msgs.append(cls())
        tf_sid = w.register_schema(
            "foxglove.FrameTransform", "protobuf", file_descriptor_set(FrameTransform.DESCRIPTOR)
        )
        tf_cid = w.register_channel("/tf", "protobuf", tf_sid)
        tf = FrameTransform(parent_frame_id="ned", child_frame_id="auv")
        dt_ns = round(info.dt * 1e9)
        for k, values in enumerate(samples):
            t_ns = info.epoch_ns + k * dt_ns
            s, ns = divmod(t_ns, 1_000_000_000)
            for cid, msg, fields, row in zip(cids, msgs, pb_fields, values, strict=True):
                msg.timestamp.seconds, msg.timestamp.nanos = s, ns
                for name, v in zip(fields, row.tolist(), strict=True):
                    setattr(msg, name, v)
                w.add_message(cid, t_ns, msg.SerializeToString(), t_ns)
            x, y, z, phi, theta, psi = values[0][:6].tolist()
            tf.timestamp.seconds, tf.timestamp.nanos = s, ns
            tf.translation.x, tf.translation.y, tf.translation.z = x, y, z
            q = tf.rotation
            q.x, q.y, q.z, q.w = euler_to_quaternion(phi, theta, psi)
            w.add_message(tf_cid, t_ns, tf.SerializeToString(), t_ns)
        w.finish()
    return (time.process_time() - t) / len(samples) * 1e6


def time_json(info, samples) -> float:
    """json.dumps of every topic's message (NaN/Inf -> null), no file writing."""
    fields = [ch.fields for ch in info.channels]
    t = time.process_time()
    for k, values in enumerate(samples):
        for names, row in zip(fields, values, strict=True):
            vals = [v if math.isfinite(v) else None for v in row.tolist()]
            json.dumps({"timestamp": {"sec": k, "nsec": 0}, **dict(zip(names, vals, strict=True))})
    return (time.process_time() - t) / len(samples) * 1e6


def size_report(duration: float) -> None:
    """Record a real run and print what its bytes per sample are made of."""
    import collections

    import zstandard
    from mcap.reader import make_reader
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    from cosim.master import run_scenario
    from cosim.recording.mcap_writer import CHUNK_COMPRESSION
    from cosim.scenario import load_scenario

    scenario = load_scenario(Path(__file__).parents[1] / "results/scenarios/triangle_adaptive.toml")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run.mcap"
        result = run_scenario(scenario, out=out, duration=duration)
        n = len(result.data.t)
        size = out.stat().st_size
        per_topic: collections.Counter[str] = collections.Counter()
        with out.open("rb") as f:
            reader = make_reader(f)
            for _, channel, message in reader.iter_messages():
                per_topic[channel.topic] += len(message.data) + 31
            summary = reader.get_summary()
        assert summary is not None
        chunks = summary.chunk_indexes
        compressed = sum(c.compressed_size for c in chunks)
        raw_total = sum(c.uncompressed_size for c in chunks)
        index = sum(c.message_index_length for c in chunks)
        raws = []
        with out.open("rb") as f:
            for rec in StreamReader(f, emit_chunks=True).records:
                if isinstance(rec, Chunk):
                    raws.append(
                        zstandard.ZstdDecompressor().decompress(
                            rec.data, max_output_size=rec.uncompressed_size
                        )
                    )
    print(f"triangle_adaptive, {duration:g} s, {n} samples: {size / n:.1f} bytes/sample")
    print(f"  chunks {compressed / n:.1f} B/sample (ratio {raw_total / compressed:.2f}), "
          f"message indexes {index / n:.1f} B/sample, rest {(size - compressed - index) / n:.1f}")
    print("  uncompressed bytes per sample by topic (record heads included):")
    for topic, b in per_topic.most_common():
        print(f"    {topic:24s} {b / n:7.1f}")
    print(f"  {'zstd on the same chunks':28s} {'ratio':>6s} {'MB/s':>7s}")
    for name, comp in (
        ("level 1", zstandard.ZstdCompressor(level=1)),
        ("level 3", zstandard.ZstdCompressor(level=3)),
        ("CHUNK_COMPRESSION", zstandard.ZstdCompressor(compression_params=CHUNK_COMPRESSION)),
        (
            "btopt, 3-byte matches",
            zstandard.ZstdCompressor(
                compression_params=zstandard.ZstdCompressionParameters(
                    strategy=zstandard.STRATEGY_BTOPT, window_log=22, hash_log=16,
                    chain_log=16, search_log=1, min_match=3, target_length=32,
                )
            ),
        ),
    ):
        t = time.perf_counter()
        c_bytes = sum(len(comp.compress(r)) for r in raws)
        dt = time.perf_counter() - t
        print(f"  {name:28s} {raw_total / c_bytes:6.2f} {raw_total / 1e6 / dt:7.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--size", action="store_true", help="bytes of a real run's recording")
    ap.add_argument("--duration", type=float, default=200.0, help="with --size [s]")
    args = ap.parse_args()
    if args.size:
        size_report(args.duration)
        return
    info = synthetic_run_info(args.samples - 1)
    samples = make_samples(info, args.samples)
    n_doubles = sum(len(ch.fields) for ch in info.channels)
    print(f"{args.samples} samples, {n_doubles} doubles in {len(info.channels)} topics + /tf")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.mcap"
        rows = {
            "InMemoryRecorder": lambda: time_recorder(InMemoryRecorder, info, samples),
            "McapRecorder": lambda: time_recorder(lambda: McapRecorder(out), info, samples),
            "McapRecorder, all threads": lambda: time_recorder_process(
                lambda: McapRecorder(out), info, samples
            ),
            "McapRecorder, compress inline": lambda: time_recorder(
                lambda: McapRecorder(out, compress_in_thread=False), info, samples
            ),
            "protobuf objects + mcap.Writer": lambda: time_library_writer(
                info, samples, Path(tmp) / "lib.mcap"
            ),
            "JSON encoding only (no file)": lambda: time_json(info, samples),
        }
        best = {name: min(fn() for _ in range(args.repeat)) for name, fn in rows.items()}
        size = out.stat().st_size
        t = time.process_time()
        data = read_run(out)
        read_us = (time.process_time() - t) / len(data.t) * 1e6
    ref = best["McapRecorder"]
    print(f"{'recorder':34s} {'us/sample':>10s} {'x McapRecorder':>15s}")
    for name, us in best.items():
        print(f"{name:34s} {us:10.2f} {us / ref:15.2f}")
    print(f"McapRecorder file: {size / len(data.t):.0f} bytes/sample")
    print(f"read_run: {read_us:.2f} us/sample ({len(data.t)} samples, status {data.status})")


if __name__ == "__main__":
    main()
