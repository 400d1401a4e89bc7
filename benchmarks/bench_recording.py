"""Per-sample cost of the recorders (prints figures; not a test).

Measured in one run on the same pre-generated samples of the default-like channel
set (82 doubles in 6 topics, plus the ned -> auv transform): InMemoryRecorder,
McapRecorder (everything included: chunk compression, CRCs, index building,
flushes once a second), and for comparison the straightforward way with the
libraries (protobuf message objects reused, fields set one by one, serialized,
written with ``mcap.writer.Writer.add_message``) and JSON encoding of the same
signals (NaN/Inf mapped to null). Also the cost of read_run per sample.

``McapRecorder.sample_block`` (blocks of ``--block-rows`` samples, the (m, 82) arrays the
master's compiled loop hands over) is compared with ``sample`` on the same samples, in
turns in the same run: its numpy path and its kernel (compiled by
``controllers.jit.compile_kernels()``), each with the chunks compressed inline and on the
worker thread. For the inline runs the time spent in zstd is timed where it runs and
subtracted: what the recorder costs beyond the compression.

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

Usage: python benchmarks/bench_recording.py [--samples N] [--repeat R] [--block-rows M]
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


def time_recorder(make, info, samples, clock=time.thread_time) -> float:  # noqa: ANN001
    """CPU time per sample [us]: of the recording thread only (a chunk writer thread is not
    counted) with ``time.thread_time``, of the whole process with ``time.process_time``."""
    rec = make()
    t = clock()
    rec.start(info)
    for k, values in enumerate(samples):
        rec.sample(k, values)
    rec.finish("completed")
    return (clock() - t) / len(samples) * 1e6


class TimedZstd:
    """Wraps a recorder's zstd compressor and adds up the thread time spent in it."""

    def __init__(self, zstd) -> None:  # noqa: ANN001
        self.zstd, self.seconds = zstd, 0.0

    def compress(self, data) -> bytes:  # noqa: ANN001
        t = time.thread_time()
        out = self.zstd.compress(data)
        self.seconds += time.thread_time() - t
        return out


def time_mcap(path: Path, info, feed, *, in_thread: bool, use_kernel: bool | None):  # noqa: ANN001
    """One recording: (recording thread, all threads, zstd on the recording thread) [s].

    zstd is timed where it runs (with the chunks compressed inline it is on the recording
    thread, its cache misses included), so the difference is what the recorder costs
    beyond the compression. ``use_kernel`` picks sample_block's path (the recorder's
    switch; None: the kernel if compiled).
    """
    rec = McapRecorder(path, compress_in_thread=in_thread)
    t, p = time.thread_time(), time.process_time()
    rec.start(info)
    rec._use_kernel = use_kernel
    rec._out._zstd = timed = TimedZstd(rec._out._zstd)  # the file's compressor
    feed(rec)
    rec.finish("completed")
    return time.thread_time() - t, time.process_time() - p, timed.seconds


def compare_block_path(info, samples, block, m: int, repeat: int, path: Path):  # noqa: ANN001
    """sample vs sample_block (numpy path, kernel path), chunks inline and on the thread.

    The configurations are timed in turn, ``repeat`` rounds, best of each (the load of a
    shared machine drifts: timing them one after the other would compare its phases).
    Returns {(name, where): (recording thread, all threads, zstd)} [us/sample].
    """
    from controllers import jit

    def per_sample(rec) -> None:  # noqa: ANN001
        for k, values in enumerate(samples):
            rec.sample(k, values)

    def per_block(rec) -> None:  # noqa: ANN001
        for k0 in range(0, len(block), m):
            rec.sample_block(k0, block[k0 : k0 + m])

    jit.compile_kernels()
    time_mcap(path, info, per_block, in_thread=False, use_kernel=True)  # compile/load the kernel
    configs = {
        ("McapRecorder.sample", where): (per_sample, None) for where in ("inline", "thread")
    }
    for where in ("inline", "thread"):
        configs["sample_block, numpy", where] = (per_block, False)
        configs["sample_block, kernel", where] = (per_block, True)
    best: dict[tuple[str, str], tuple[float, float, float]] = {}
    for _ in range(repeat):
        for (name, where), (feed, use_kernel) in configs.items():
            r = time_mcap(path, info, feed, in_thread=where == "thread", use_kernel=use_kernel)
            us = (r[0] / len(samples) * 1e6, r[1] / len(samples) * 1e6, r[2] / len(samples) * 1e6)
            old = best.get((name, where))
            if old is None or us[0] - us[2] < old[0] - old[2]:  # least beyond zstd
                best[name, where] = us
    return best


def print_block_path(best, m: int) -> None:  # noqa: ANN001
    """The table of :func:`compare_block_path`."""
    print(f"sample vs sample_block (blocks of {m} rows; numpy path, and the kernel compiled "
          "by controllers.jit) [us/sample]:")
    print(f"  {'':22s} {'chunks inline: total = zstd + the rest':>40s}   "
          f"{'chunk thread: recording thread, all threads':>44s}")
    ref = best["McapRecorder.sample", "inline"]
    for name in ("McapRecorder.sample", "sample_block, numpy", "sample_block, kernel"):
        total, _, zstd_us = best[name, "inline"]
        rec_thread, all_threads, _ = best[name, "thread"]
        rest = total - zstd_us
        print(f"  {name:22s} {total:9.2f} = {zstd_us:5.2f} + {rest:5.2f} "
              f"(x sample {rest / (ref[0] - ref[2]):.2f})   {rec_thread:30.2f}, {all_threads:6.2f}")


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

    from cosim.recording.mcap_writer import CHUNK_COMPRESSION
    from cosim.run import run_scenario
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
    ap.add_argument("--block-rows", type=int, default=1000, help="rows per sample_block call")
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
            "McapRecorder, all threads": lambda: time_recorder(
                lambda: McapRecorder(out), info, samples, time.process_time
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
        block = np.ascontiguousarray([np.concatenate(v) for v in samples])
        blocks = compare_block_path(info, samples, block, args.block_rows, args.repeat, out)
    ref = best["McapRecorder"]
    print(f"{'recorder':34s} {'us/sample':>10s} {'x McapRecorder':>15s}")
    for name, us in best.items():
        print(f"{name:34s} {us:10.2f} {us / ref:15.2f}")
    print(f"McapRecorder file: {size / len(data.t):.0f} bytes/sample")
    print(f"read_run: {read_us:.2f} us/sample ({len(data.t)} samples, status {data.status})")
    print_block_path(blocks, args.block_rows)


if __name__ == "__main__":
    main()
