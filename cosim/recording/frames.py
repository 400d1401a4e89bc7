"""The frame of one sample: the message records of all signal channels, as a template.

Every signal message has a fixed wire layout (:class:`~cosim.recording.schemas.FixedLayout`)
once the length of its encoded timestamp is known, so the records of one sample (one
message per signal channel, in channel order) form a *frame* whose bytes are constant but
for the doubles and the per-message var bytes: sequence, log time, publish time and the
encoded timestamp. :class:`FrameTemplate` is that frame for one timestamp length;
:class:`FrameTemplates` keeps them by length and gives the table the message indexes are
derived from. The per-sample path (:meth:`cosim.recording.McapRecorder.sample`) and the
block path (:mod:`cosim.recording.mcap_blocks`) both build their frames from these.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from cosim.recording.mcap_records import (
    MESSAGE,
    MESSAGE_RECORD_CHANNEL,
    MESSAGE_RECORD_HEAD,
    OP_MESSAGE,
)
from cosim.recording.schemas import FixedLayout

__all__ = ["FrameTemplate", "FrameTemplates"]


class FrameTemplate:
    """The frame of one sample for one timestamp length ``ts_len``.

    A frame is ``var.join(items)``: ``var`` (sequence, log and publish time,
    :data:`~cosim.recording.mcap_records.MESSAGE_SEQ_TIMES`, and the encoded timestamp)
    holds what changes with every message of a sample; ``items`` are slices of one buffer
    holding the constant record heads and the message bodies. The doubles of all signal
    channels are written into that buffer with one indexed assignment through a float64
    view of stride 1 byte (their byte offsets are arbitrary, hence the unusual stride).

    Attributes
    ----------
    size : int
        Bytes of the frame [B].
    rel : (n_channels,) ndarray of int64
        Offset of each message record within the frame.
    items : list of memoryview
        The constant parts, to be joined by a sample's var bytes.
    bytewise : ndarray of float64
        The buffer as doubles at every byte offset.
    positions : ndarray of intp
        Byte offsets in the buffer of every signal channel's doubles, channels in order.
    """

    def __init__(
        self, layouts: Sequence[FixedLayout[Any]], channel_ids: Sequence[int], ts_len: int
    ) -> None:
        parts: list[bytes] = []
        rel, body_at, cuts = [], [], [0]
        pos_frame = pos_buf = 0
        for layout, cid in zip(layouts, channel_ids, strict=True):
            data_len = ts_len + len(layout.body)
            head = MESSAGE_RECORD_CHANNEL.pack(OP_MESSAGE, MESSAGE.size + data_len, cid)
            rel.append(pos_frame)
            pos_frame += MESSAGE_RECORD_HEAD.size + data_len
            parts += [head, layout.body]
            pos_buf += len(head)
            cuts.append(pos_buf)  # var goes here, between the head and the body
            body_at.append(pos_buf)
            pos_buf += len(layout.body)
        cuts.append(pos_buf)
        self.size = pos_frame
        self.rel = np.asarray(rel, dtype=np.int64)
        self.buf = bytearray(b"".join(parts))
        mv = memoryview(self.buf)
        self.items = [mv[a:b] for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
        self.bytewise = np.ndarray(
            (len(self.buf) - 7,), dtype="<f8", buffer=self.buf, offset=0, strides=(1,)
        )
        self.positions = np.concatenate(
            [at + lay.offsets for at, lay in zip(body_at, layouts, strict=True)]
        ).astype(np.intp)


class FrameTemplates:
    """The frame templates of one run by timestamp length, built on first use.

    Parameters
    ----------
    layouts : sequence of FixedLayout
        The signal channels' message layouts, in channel order.
    channel_ids : sequence of int
        Their MCAP channel ids.
    """

    def __init__(self, layouts: Sequence[FixedLayout[Any]], channel_ids: Sequence[int]) -> None:
        self.layouts = list(layouts)
        self.channel_ids = list(channel_ids)
        self._by_len: dict[int, FrameTemplate] = {}
        self._rel: np.ndarray | None = None

    def get(self, ts_len: int) -> FrameTemplate:
        """Return the template for timestamps of ``ts_len`` bytes."""
        tpl = self._by_len.get(ts_len)
        if tpl is None:
            tpl = self._by_len[ts_len] = FrameTemplate(self.layouts, self.channel_ids, ts_len)
            self._rel = None
        return tpl

    def rel_by_len(self) -> np.ndarray:
        """(max ts_len + 1, n_channels) uint64: each message's offset in a frame by ts_len.

        What a closed chunk derives its frames' message index entries from.
        """
        if self._rel is None:
            table = np.zeros(
                (max(self._by_len, default=0) + 1, len(self.channel_ids)), np.uint64
            )
            for ts_len, tpl in self._by_len.items():
                table[ts_len] = tpl.rel
            self._rel = table
        return self._rel
