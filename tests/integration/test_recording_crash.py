"""A writer killed with SIGKILL leaves complete chunks that read_run recovers.

The recorder writes ``NAME.partial-<pid>-<n>.mcap`` and renames it to ``NAME.mcap`` when it
closes, so a killed writer leaves the partial file (and no ``NAME.mcap``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from cosim.recording import InMemoryRecorder, read_run
from cosim.recording.synthetic import drive, synthetic_run_info

CHILD = """
import sys
from cosim.recording import McapRecorder
from cosim.recording.synthetic import drive, synthetic_run_info

def progress(k):
    if k % 2000 == 0:
        print(k, flush=True)

rec = McapRecorder(sys.argv[1], flush_interval_s=0.02, chunk_size=1 << 24)
drive([rec], synthetic_run_info(10_000_000), on_sample=progress)
"""


def test_sigkill_mid_run_leaves_recoverable_chunks(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    root = Path(__file__).resolve().parents[2]
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True, env=env
    )
    try:
        # wait until the child has written several thousand samples and flushed some
        # chunks (chunk_size is large, so only the flush interval closes chunks)
        assert proc.stdout is not None
        for line in proc.stdout:
            if int(line) >= 6000:
                break
        else:
            raise AssertionError(f"writer ended early with status {proc.wait()}")
        (partial,) = tmp_path.glob(f"killed.partial-{proc.pid}-*.mcap")
        deadline = time.monotonic() + 60.0  # a safety net, not a speed assertion
        while partial.stat().st_size < 300_000 and time.monotonic() < deadline:
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    assert not path.exists()  # only a closed recording is renamed into place

    back = read_run(partial)
    assert back.status == "truncated"
    assert partial.name in back.message
    n = len(back.t)
    assert n >= 2000
    assert np.all(np.diff(back.t) > 0)
    # the recovered prefix is exactly what the writer was given
    info = synthetic_run_info(n - 1)
    mem = InMemoryRecorder()
    drive([mem], info)
    live = mem.data()
    np.testing.assert_array_equal(back.t, live.t)
    for topic, arr in live.signals.items():
        assert back.signals[topic].tobytes() == arr.tobytes(), topic
    assert back.metadata == live.metadata
    assert back.events == live.events[: len(back.events)] and back.events
