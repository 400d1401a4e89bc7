"""Protobuf varints (base-128, low 7 bits first), the one place the recording codes them.

The recorder writes protobuf messages with fixed layouts by hand (see
:mod:`cosim.recording.schemas`), so it encodes the varints of their timestamps itself and
the reader decodes the tags and lengths of their fields. Three encoders exist because three
kinds of caller need one:

- :func:`encode`: one Python int to bytes (the per-sample path, the timestamp templates);
- :func:`lengths` and :func:`encode_array`: many at once with numpy (the block path's
  numpy writer);
- :func:`put_varint`: into a byte array at an index, in numba's nopython subset (the block
  path's kernel, :mod:`cosim.recording.mcap_blocks`); :func:`register_kernel` makes it a
  :mod:`controllers.jit` kernel on the first block, so that reading recordings never
  imports the controllers.

They must give the same bytes as each other and as the protobuf library:
``tests/integration/test_recording_mcap.py`` compares all three with protobuf's
serialization, the kernel both interpreted and compiled.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["decode", "encode", "encode_array", "lengths", "put_varint", "register_kernel"]

#: Where varints get one byte longer (values below 2**35 take at most 5 bytes).
_BOUNDS = np.array([1 << 7, 1 << 14, 1 << 21, 1 << 28], dtype=np.int64)
#: Continuation bits of a varint of n bytes (n = 1..5), packed little-endian.
_CONTINUATION = np.array([0, 0, 0x80, 0x8080, 0x808080, 0x80808080], dtype=np.uint64)


def encode(value: int) -> bytes:
    """Encode ``value >= 0`` as a varint."""
    out = bytearray()
    while value > 0x7F:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def decode(buf: bytes | memoryview, pos: int) -> tuple[int, int] | None:
    """Decode the varint at ``pos``: (value, next position), None if cut short or over 64 bits."""
    value, shift, n = 0, 0, len(buf)
    while True:
        if pos >= n or shift > 63:
            return None
        b = buf[pos]
        pos += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, pos


def lengths(values: np.ndarray) -> np.ndarray:
    """Bytes of the varint of each value (integers, 0 <= value < 2**35)."""
    return np.searchsorted(_BOUNDS, values, side="right") + 1


def encode_array(values: np.ndarray, n_bytes: np.ndarray) -> np.ndarray:
    """(n, 8) uint8: the varint of each value < 2**35, left-aligned.

    ``n_bytes`` are the values' :func:`lengths`.
    """
    v = values.astype(np.uint64)
    packed = (
        (v & 0x7F)
        | ((v & (0x7F << 7)) << 1)
        | ((v & (0x7F << 14)) << 2)
        | ((v & (0x7F << 21)) << 3)
        | ((v & (0x7F << 28)) << 4)
        | _CONTINUATION[n_bytes]
    )
    return packed.astype("<u8").view(np.uint8).reshape(-1, 8)


def put_varint(buf: Any, j: Any, x: Any) -> Any:
    """Write ``x >= 0`` as a varint at ``buf[j:]`` (a uint8 array); return the index after it.

    Kernel code (numba's nopython subset), called by the block path's kernel.
    """
    while x >= 0x80:
        buf[j] = (x & 0x7F) | 0x80
        x >>= 7
        j += 1
    buf[j] = x
    return j + 1


_registered = False


def register_kernel() -> None:
    """Register :func:`put_varint` with :func:`controllers.jit.kernel` (once).

    From then on ``varint.put_varint`` is the compiled kernel whenever the kernels are
    compiled; callers (kernels among them) look it up as this module's attribute.
    """
    global _registered, put_varint
    if not _registered:
        from controllers import jit

        put_varint = jit.kernel(put_varint)
        _registered = True
