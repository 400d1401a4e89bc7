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

Usage: python benchmarks/bench_recording.py [--samples N] [--repeat R]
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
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
