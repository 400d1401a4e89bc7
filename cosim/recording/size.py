"""How many bytes a recording takes: the one constant the disk-space estimates use.

:data:`ESTIMATED_BYTES_PER_SAMPLE` is measured on the paper runs (an MCAP file of a full
adaptive run divided by its samples, every channel and the zstd chunks included); update
it here when the writer's encoding changes.
"""

from __future__ import annotations

__all__ = ["ESTIMATED_BYTES_PER_SAMPLE", "estimated_bytes"]

#: Bytes of MCAP per recorded sample (one sample = one step of every channel): 637 on the
#: full triangle run, 639 on its first 200 s (`benchmarks/bench_recording.py --size`, with
#: the chunk compression of `cosim.recording.mcap_writer.CHUNK_COMPRESSION`), rounded up.
ESTIMATED_BYTES_PER_SAMPLE = 650


def estimated_bytes(n_samples: int) -> int:
    """Return the estimated size [bytes] of a recording of ``n_samples`` samples."""
    return int(n_samples) * ESTIMATED_BYTES_PER_SAMPLE
