"""The block sample path of the MCAP recorder: ``sample_block``'s layout and writing.

:meth:`cosim.recording.McapRecorder.sample_block` writes many samples at once (a
C-contiguous (m, 82) float64 block from the master's compiled loop) and gives the same
file as per-sample calls; the recorder checks the block and picks the samples written,
a :class:`BlockWriter` (one per run, holding the block path's templates and scratch)
writes them into the open chunk (:class:`~cosim.recording.mcap_format.OpenChunk`). It
computes where every message goes with numpy (sizes, chunk closes, the republished
messages of :class:`~cosim.recording.display.DisplaySchedule`, the vehicle's transforms
every few samples), then a kernel (:func:`_write_samples`, numba through
:mod:`controllers.jit` once the kernels are compiled) writes the frames into the chunk's
buffer; without compiled kernels numpy builds them from templates in arrays of units
(:class:`_BlockTemplate`). The frames are the per-sample path's
(:class:`~cosim.recording.frames.FrameTemplate`); the transforms' doubles come from
:func:`cosim.recording.scene.transform_table`, the per-sample path's definition over arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from cosim.errors import RecordingError
from cosim.observer import STATE_TOPIC
from cosim.recording import scene, varint
from cosim.recording.display import DisplaySchedule
from cosim.recording.frames import FrameTemplate, FrameTemplates
from cosim.recording.mcap_format import OpenChunk
from cosim.recording.mcap_records import (
    MESSAGE,
    MESSAGE_RECORD_CHANNEL,
    MESSAGE_RECORD_HEAD,
    MESSAGE_SEQ_TIMES,
    OP_MESSAGE,
)
from cosim.recording.schemas import FixedLayout

__all__ = ["MAX_BLOCK_NS", "BlockWriter"]

#: Written samples per pass of :meth:`McapRecorder.sample_block` (bounds its scratch memory).
_BLOCK_ROWS = 4096
#: Longest encoded timestamp: 2 + 1 + 5 (seconds) + 1 + 5 (nanos) bytes.
_MAX_TS_LEN = 14
#: Largest log time the block path encodes (int64 arithmetic); later ones go per sample.
MAX_BLOCK_NS = (1 << 63) - 1
#: Bytes of a message record before its encoded timestamp and body.
_MSG_HEAD = MESSAGE_RECORD_HEAD.size
#: Offset in a message record of its var bytes (sequence, log and publish time, timestamp)
_VAR_AT = MESSAGE_RECORD_CHANNEL.size
#: Bytes of the var bytes before the timestamp
_VAR = MESSAGE_SEQ_TIMES.size


def _strided_runs(positions: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Split byte positions into runs of constant stride: (first index, count, start, stride)."""
    pos = positions.tolist()
    runs, i = [], 0
    while i < len(pos):
        j = i + 1
        stride = pos[j] - pos[i] if j < len(pos) else 8
        while j < len(pos) and pos[j] - pos[j - 1] == stride:
            j += 1
        runs.append((i, j - i, pos[i], stride))
        i = j
    return runs


class _BlockTemplate:
    """The block path's unit for one timestamp length ``ts_len``: P samples' bytes.

    A unit is ``T(g) F(g+1) ... F(g+P)``: the vehicle's two ``/tf`` messages of a sample
    g that has them (every P-th written sample has), then the frames of the next P
    samples, the last of which has the next transforms. Consecutive units are
    consecutive bytes of the chunk, so a run of samples of one timestamp length with no
    republished message inside is one contiguous byte range of an array of units.
    Every unit is a copy of :attr:`bytes` with the varying parts written in place: the
    var bytes (sequence, log and publish time, timestamp) of each message and the doubles.
    """

    def __init__(self, tpl: FrameTemplate, layouts: list[FixedLayout[Any]], tf_cid: int,
                 period: int, ts_len: int) -> None:  # fmt: skip
        L = ts_len
        var_len = _VAR + L
        frame = bytes(var_len).join(tpl.items)
        self.frame = len(frame)
        assert self.frame == tpl.size
        #: offset in a frame of each message's var bytes
        self.var_offsets = (tpl.rel + _VAR_AT).tolist()
        positions = np.concatenate(
            [rel + _MSG_HEAD + L + lay.offsets for rel, lay in zip(tpl.rel, layouts, strict=True)]
        )
        #: offset in a frame of each double, channels in order
        self.positions = positions.astype(np.int64)
        #: the doubles of a frame as strided runs: (first column, count, offset, stride)
        self.runs = _strided_runs(positions)
        self.frame_bytes = frame
        body, level = scene.transform_layouts()
        tf_msgs = [
            MESSAGE_RECORD_HEAD.pack(OP_MESSAGE, MESSAGE.size + L + len(lay.body), tf_cid, 0, 0, 0)
            + bytes(L) + lay.body
            for lay in (body, level)
        ]
        self.tf_size = len(tf_msgs[0]) + len(tf_msgs[1])
        #: offset in a unit of the two transforms' times and timestamp (their sequence is 0)
        self.tf_var_offsets = [_VAR_AT + 4, len(tf_msgs[0]) + _VAR_AT + 4]
        #: offset in a unit of the transforms' doubles (ned -> auv, then world -> auv_level)
        self.tf_positions = np.concatenate(
            [_MSG_HEAD + L + body.offsets, len(tf_msgs[0]) + _MSG_HEAD + L + level.offsets]
        ).astype(np.intp)
        self.unit = self.tf_size + period * self.frame
        self.tf_bytes = b"".join(tf_msgs)
        self.bytes = np.frombuffer(self.tf_bytes + frame * period, dtype=np.uint8)


def _var_bytes(
    J: np.ndarray, L: int, ls: int, lns: int, seq: np.ndarray, t: np.ndarray,
    svb: np.ndarray, nsvb: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """(J.shape, 20 + L) uint8: sequence, log time, publish time, timestamp of samples J.

    Indices J outside the samples are clipped to the first or last.

    ``ls``, ``lns``: the varint lengths of the timestamp's seconds and nanos (the same for
    every J); ``svb``, ``nsvb``: those varints (:func:`cosim.recording.varint.encode_array`).
    """
    out = np.empty((*J.shape, _VAR + L), dtype=np.uint8)
    np.take(seq, J, out=out[..., 0:4].view("<u4")[..., 0], mode="clip")
    tt = out[..., 4:12].view("<u8")[..., 0]
    np.take(t, J, out=tt, mode="clip")
    out[..., 12:20].view("<u8")[..., 0] = tt
    out[..., 20:23] = (0x0A, L - 2, 0x08)  # field 1, its length, seconds
    out[..., 23 : 23 + ls] = np.take(svb[:, :ls], J, axis=0, mode="clip")
    out[..., 23 + ls] = 0x10  # nanos
    out[..., 24 + ls :] = np.take(nsvb[:, :lns], J, axis=0, mode="clip")
    return out


def _put_template(out, out64, p, words, tpl, size):
    """Copy a template of ``size`` bytes to ``out[p:]``: its 8-byte words, then the tail."""
    for w in range(size >> 3):
        out64[p + 8 * w] = words[w]
    for b in range(size & ~7, size):
        out[p + b] = tpl[b]


def _put_timestamp(out, out64, o, L, ts, ts64):
    """Copy the ``L``-byte encoded timestamp ``ts`` to ``out[o:]`` (two overlapping words)."""
    if L >= 8:
        out64[o] = ts64[0]
        out64[o + L - 8] = ts64[L - 8]
    else:
        for b in range(L):
            out[o + b] = ts[b]


def _write_samples(
    out, out64, ts, ts64, fpos, ts_len, has_tf, vals, tf_vals, seq, t, sec, nsec,
    frame_tpl, frame_words, frame_size, var_off, dbl_pos,
    tf_tpl, tf_words, tf_size, tf_var_off, tf_pos,
):  # fmt: skip
    """Write the frames of samples i (and their transforms) at ``out[fpos[i]:]``.

    The block path's kernel (numba once :func:`controllers.jit.compile_kernels` ran,
    see :func:`_samples_kernel`): the frame template of the sample's timestamp length
    ``L = ts_len[i]`` (``frame_tpl[L]``, also as 8-byte words ``frame_words[L]``), the
    var bytes (sequence ``seq``, log and publish time ``t``, the timestamp encoded from
    ``sec`` and ``nsec``) at ``var_off[L]``, the doubles ``vals[i]`` (their bits) at
    ``dbl_pos[L]``; then for a sample with ``has_tf`` the two transforms (``tf_tpl[L]``),
    their times and timestamp at ``tf_var_off[L]`` and doubles (the next row of
    ``tf_vals``) at ``tf_pos[L]``. ``out64`` is ``out`` as uint64 with a stride of one
    byte: ``out64[o] = w`` writes the 8-byte word w at byte o; ``ts``, ``ts64`` are a
    16-byte scratch buffer seen the same two ways. The same bytes as the numpy path
    (:meth:`BlockWriter._fill_units`).
    """
    k = 0
    for i in range(fpos.shape[0]):
        p = fpos[i]
        L = ts_len[i]
        F = frame_size[L]
        _put_template(out, out64, p, frame_words[L], frame_tpl[L], F)
        # the encoded timestamp: field 1, its length, seconds and nanos as varints
        ts[0] = 0x0A
        ts[1] = L - 2
        ts[2] = 0x08
        j = varint.put_varint(ts, 3, sec[i])
        ts[j] = 0x10
        varint.put_varint(ts, j + 1, nsec[i])
        tt = t[i]
        head = seq[i] | (tt << np.uint64(32))  # sequence and the log time's low half
        for c in range(var_off.shape[1]):
            o = p + var_off[L, c]
            out64[o] = head
            out64[o + 4] = tt
            out64[o + 12] = tt
            _put_timestamp(out, out64, o + 20, L, ts, ts64)
        for d in range(dbl_pos.shape[1]):
            o = p + dbl_pos[L, d]
            out64[o] = vals[i, d]
        if has_tf[i]:
            p += F
            _put_template(out, out64, p, tf_words[L], tf_tpl[L], tf_size[L])
            for c in range(tf_var_off.shape[1]):  # times and timestamp (sequence 0)
                o = p + tf_var_off[L, c]
                out64[o] = tt
                out64[o + 8] = tt
                _put_timestamp(out, out64, o + 16, L, ts, ts64)
            for d in range(tf_pos.shape[1]):
                o = p + tf_pos[L, d]
                out64[o] = tf_vals[k, d]
            k += 1


_kernel_registered = False


def _samples_kernel() -> tuple[Any, bool]:
    """Return the block kernel and whether it is compiled (registering it on first use).

    It is registered with :func:`controllers.jit.kernel` here rather than at import, so
    that reading recordings does not import the controllers: a later
    ``compile_kernels()`` replaces :func:`_write_samples` in this module, an earlier
    one makes ``kernel`` return the compiled dispatcher at once.
    """
    global _kernel_registered, _write_samples, _put_template, _put_timestamp
    from controllers import jit

    if not _kernel_registered:  # the helpers first: a compiled kernel resolves them
        varint.register_kernel()
        _put_template = jit.kernel(_put_template)
        _put_timestamp = jit.kernel(_put_timestamp)
        _write_samples = jit.kernel(_write_samples)
        _kernel_registered = True
    return _write_samples, jit.is_compiled()


class BlockWriter:
    """The block path of one run of a :class:`~cosim.recording.McapRecorder`.

    It holds what only the block path needs (the transforms' period in written samples,
    the block templates by timestamp length, the kernel's tables and the numpy path's
    scratch arrays) and writes through the objects the per-sample path uses too: the open
    chunk, the frame templates and the display schedule, whose next transforms and
    republications it advances as per-sample calls would.

    Parameters
    ----------
    chunk : OpenChunk
        The recorder's open chunk.
    frames : FrameTemplates
        The recorder's frame templates.
    display : DisplaySchedule
        The recorder's display schedule.
    close_chunk : callable
        Closes the open chunk (the recorder hands it to the file); called after the
        sample that brings the chunk to ``chunk_size``.
    chunk_size : int
        Bytes after which the chunk closes [B].
    every : int
        Every how many samples one is written.
    base_ns, dt_ns : int
        Log time of sample 0 and the sample period [ns].
    where : str
        The recording, for error messages.
    """

    def __init__(
        self, *, chunk: OpenChunk, frames: FrameTemplates, display: DisplaySchedule,
        close_chunk: Callable[[], None], chunk_size: int, every: int, base_ns: int,
        dt_ns: int, where: str,
    ) -> None:  # fmt: skip
        self._chunk, self._frames, self._display = chunk, frames, display
        self._close_chunk = close_chunk
        self._chunk_size, self._every = chunk_size, every
        self._base_ns, self._dt_ns = base_ns, dt_ns
        self._where = where
        #: the vehicle's transforms go with every P-th written sample
        self._tf_period = -(-display.tf_every // every)
        self._block_tpls: dict[int, _BlockTemplate] = {}
        self._unit_store: dict[int, np.ndarray] = {}  # by timestamp encoding (_fill_units)
        self._vals_store = np.empty(0)
        self._ktables: tuple[np.ndarray, ...] = ()
        self._ktables_for = 0  # block templates the kernel tables were built from
        # bytes of a frame without its timestamps (one per message)
        self._frame_base = sum(_MSG_HEAD + len(lay.body) for lay in frames.layouts)

    def write(self, k_first: int, rows: np.ndarray, use_kernel: bool | None = None) -> int:
        """Write the samples ``k_first + i * every`` of ``rows``, ``_BLOCK_ROWS`` at a time.

        ``rows`` are the samples written (k % every == 0), their log times at most
        :data:`MAX_BLOCK_NS`. ``use_kernel``: None = the kernel when compiled, else
        numpy; True/False force one. Returns the last sample index written.
        """
        every = self._every
        for a in range(0, len(rows), _BLOCK_ROWS):
            self._write_rows(k_first + a * every, rows[a : a + _BLOCK_ROWS], use_kernel)
        return k_first + every * (len(rows) - 1)

    def release(self) -> None:
        """Drop the numpy path's scratch arrays (the run is finished)."""
        self._unit_store, self._vals_store = {}, np.empty(0)

    def _write_rows(self, k_first: int, rows: np.ndarray, use_kernel: bool | None) -> None:
        """Write the samples ``k_first + i * every`` of ``rows`` (the block path).

        Computes where every message of the samples goes (republished messages before
        their sample's frame, the vehicle's transforms after it, chunk closes after the
        sample that fills the chunk), then writes the bytes: with the kernels compiled
        (:mod:`controllers.jit`) :func:`_write_samples` writes them into the open chunk,
        else numpy builds them in arrays of units, one per timestamp encoding (see
        :class:`_BlockTemplate`), copied to the chunks slice by slice. Then the index
        entries and time ranges of each chunk's part.
        """
        chunk, display = self._chunk, self._display
        tf_cid = display.tf_cid
        n, every, P = len(rows), self._every, self._tf_period
        ks = k_first + every * np.arange(n, dtype=np.int64)
        t = self._base_ns + ks * self._dt_ns
        sec, nsec = np.divmod(t, 1_000_000_000)
        len_s, len_ns = varint.lengths(sec), varint.lengths(nsec)
        ts_len = 4 + len_s + len_ns
        encoding = len_s * 8 + len_ns  # the timestamp's byte layout
        # runs of one encoding (a run is cut again where messages are republished)
        cuts = (np.flatnonzero(encoding[1:] != encoding[:-1]) + 1).tolist()
        encodings = set(encoding[[0, *cuts]].tolist())
        # the vehicle's transforms: every P-th sample from the first at or after next_tf
        j_tf = max(0, -(-(display.next_tf - k_first) // every))
        assert j_tf < P  # the previous transforms are at most P - 1 written samples back
        tf_js = np.arange(j_tf, n, P)
        tf_values = self._tf_values(rows, tf_js, k_first)  # may refuse: nothing written yet
        for L in sorted({4 + e // 8 + e % 8 for e in encodings}):
            if L not in self._block_tpls:
                self._block_tpls[L] = _BlockTemplate(
                    self._frames.get(L), self._frames.layouts, tf_cid, P, L
                )
        # republished display messages, before the frame of their sample
        reps: dict[int, list[tuple[int, bytes]]] = {}
        rep_size = np.zeros(n, dtype=np.int64)
        while (j := max(0, -(-(display.next_republish - k_first) // every))) < n:
            k = k_first + every * j
            t_j = self._base_ns + k * self._dt_ns
            reps[j] = [
                (cid, MESSAGE_RECORD_HEAD.pack(OP_MESSAGE, MESSAGE.size + len(d), cid, 0, t_j, t_j)
                 + d)
                for cid, d in display.republished(k, t_j)
            ]  # fmt: skip
            rep_size[j] = sum(len(r) for _, r in reps[j])
        # bytes of every sample, where each begins, where its frame begins
        has_tf = np.zeros(n, dtype=bool)
        has_tf[tf_js] = True
        tf_len = sum(_MSG_HEAD + len(lay.body) for lay in scene.transform_layouts())
        frame_size = self._frame_base + len(self._frames.layouts) * ts_len
        size = frame_size + has_tf * (tf_len + 2 * ts_len) + rep_size
        end = np.cumsum(size)
        start = end - size
        fstart = start + rep_size
        # chunk closes: after the sample that brings the open chunk to chunk_size
        closes, limit = [], self._chunk_size - chunk.length
        while (j := int(np.searchsorted(end, limit))) < n:
            closes.append(j)
            limit = int(end[j]) + self._chunk_size
        write, compiled = _samples_kernel()
        use_kernel = compiled if use_kernel is None else use_kernel
        pieces: list[tuple[int, int, Any, int]] = []
        if not use_kernel:  # numpy: arrays of units, copied to the chunks slice by slice
            ra = np.array(sorted({0, *cuts, *reps}), dtype=np.int64)
            pieces = self._block_pieces(
                rows, ra, encoding, reps, j_tf, has_tf, tf_values,
                ks, t, sec, nsec, len_s, len_ns, start, fstart, end,
            )  # fmt: skip
        else:  # the kernel writes each segment's samples in place
            tables = self._kernel_tables()
            vals64, tf64 = rows.view("<u8"), tf_values.view("<u8")
            seq, t64 = (ks & 0xFFFFFFFF).view("<u8"), t.view("<u8")
            ts8 = np.zeros(16, dtype=np.uint8)
            ts64 = np.ndarray((9,), "<u8", buffer=ts8, strides=(1,))
        body_len = len(scene.transform_layouts()[0].body)
        segments, a = [], 0  # (first, last, close the chunk after it)
        for c in closes:
            segments.append((a, c, True))
            a = c + 1
        if a < n:
            segments.append((a, n - 1, False))
        pi = 0
        for a, b, close in segments:
            S, E = int(start[a]), int(end[b])
            shift = S - chunk.length  # stream position -> offset in the open chunk
            lo_tf, hi_tf = np.searchsorted(tf_js, [a, b + 1]).tolist()
            # the bytes (a chunk may close inside a run, never inside a republished record)
            while pi < len(pieces) and pieces[pi][0] < E:
                lo, hi, buf, src = pieces[pi]
                if src < 0:
                    chunk.put(buf)
                else:
                    chunk.put(buf[src + max(lo, S) - lo : src + min(hi, E) - lo])
                if hi > E:
                    break
                pi += 1
            if use_kernel:
                cbuf = chunk.reserve(E - S)
                seg = slice(a, b + 1)
                buf = np.frombuffer(cbuf, dtype=np.uint8)
                buf64 = np.ndarray((len(buf) - 7,), "<u8", buffer=cbuf, strides=(1,))
                write(
                    buf, buf64, ts8, ts64, fstart[seg] - shift, ts_len[seg], has_tf[seg],
                    vals64[seg], tf64[lo_tf:hi_tf], seq[seg], t64[seg], sec[seg], nsec[seg],
                    *tables,
                )  # fmt: skip
                del buf, buf64  # the chunk's buffer may move at its next reserve
                for j in (j for j in reps if a <= j <= b):
                    pos = int(start[j]) - shift
                    for _, record in reps[j]:
                        chunk.write_at(pos, record)
                        pos += len(record)
                chunk.commit(E - S)
            # the frame index
            chunk.index_frames(t[a : b + 1], fstart[a : b + 1] - shift, ts_len[a : b + 1])
            # the loose index: the vehicle's transforms, the republished messages
            jj = tf_js[lo_tf:hi_tf]
            tf_entries = np.empty((2 * len(jj), 2), dtype=np.int64)
            if len(jj):
                tf_entries[0::2, 0] = tf_entries[1::2, 0] = t[jj]
                off1 = tf_entries[0::2, 1]
                np.add(fstart[jj] - shift, frame_size[jj], out=off1)
                np.add(off1, ts_len[jj] + (_MSG_HEAD + body_len), out=tf_entries[1::2, 1])
            tf_items: list[Any] = []
            done = 0  # vehicle transforms placed in tf_items
            for j in (j for j in reps if a <= j <= b):
                # a republished world -> ned goes before its sample's frame and transforms
                cut = 2 * int(np.searchsorted(jj, j))
                if cut > done:
                    tf_items.append(tf_entries[done:cut])
                    done = cut
                pos, t_j = int(start[j]) - shift, int(t[j])
                for cid, record in reps[j]:
                    if cid == tf_cid:
                        tf_items.append((t_j, pos))
                    else:
                        chunk.index_messages(cid, [(t_j, pos)])
                    pos += len(record)
            if done < len(tf_entries):
                tf_items.append(tf_entries[done:])
            chunk.index_messages(tf_cid, tf_items)
            # every message of samples a .. b is at a time of t[a] .. t[b]
            chunk.widen(int(t[a]), int(t[b]))
            if close:
                self._close_chunk()
        if len(tf_js):
            display.next_tf = int(ks[tf_js[-1]]) + display.tf_every

    def _kernel_tables(self) -> tuple[np.ndarray, ...]:
        """Return the block kernel's layout tables by timestamp length (:func:`_write_samples`)."""
        if self._ktables_for != len(self._block_tpls):
            tpls = self._block_tpls
            rows = _MAX_TS_LEN + 1
            any_bt = next(iter(tpls.values()))
            frame_tpl = np.zeros((rows, max(bt.frame for bt in tpls.values())), np.uint8)
            tf_tpl = np.zeros((rows, max(bt.tf_size for bt in tpls.values())), np.uint8)
            frame_size = np.zeros(rows, np.int64)
            tf_size = np.zeros(rows, np.int64)
            var_off = np.zeros((rows, len(any_bt.var_offsets)), np.int64)
            dbl_pos = np.zeros((rows, len(any_bt.positions)), np.int64)
            tf_var_off = np.zeros((rows, 2), np.int64)
            tf_pos = np.zeros((rows, len(any_bt.tf_positions)), np.int64)
            for L, bt in tpls.items():
                frame_tpl[L, : bt.frame] = np.frombuffer(bt.frame_bytes, np.uint8)
                tf_tpl[L, : bt.tf_size] = np.frombuffer(bt.tf_bytes, np.uint8)
                frame_size[L], tf_size[L] = bt.frame, bt.tf_size
                var_off[L], dbl_pos[L] = bt.var_offsets, bt.positions
                tf_var_off[L], tf_pos[L] = bt.tf_var_offsets, bt.tf_positions
            # the templates as 8-byte words too (their tails are copied byte by byte)
            frame_words = frame_tpl[:, : frame_tpl.shape[1] // 8 * 8].copy().view("<u8")
            tf_words = tf_tpl[:, : tf_tpl.shape[1] // 8 * 8].copy().view("<u8")
            self._ktables = (frame_tpl, frame_words, frame_size, var_off, dbl_pos,
                             tf_tpl, tf_words, tf_size, tf_var_off, tf_pos)  # fmt: skip
            self._ktables_for = len(tpls)
        return self._ktables

    def _block_pieces(
        self, rows: np.ndarray, ra: np.ndarray, encoding: np.ndarray,
        reps: dict[int, list[tuple[int, bytes]]], j_tf: int, has_tf: np.ndarray,
        tf_values: np.ndarray, ks: np.ndarray, t: np.ndarray, sec: np.ndarray,
        nsec: np.ndarray, len_s: np.ndarray, len_ns: np.ndarray, start: np.ndarray,
        fstart: np.ndarray, end: np.ndarray,
    ) -> list[tuple[int, int, Any, int]]:  # fmt: skip
        """Return the samples' bytes as pieces in stream order: (lo, hi, buffer, source).

        Run r covers samples ``ra[r]`` up to the next run's first sample.

        ``buffer[source : source + hi - lo]`` holds stream bytes ``lo .. hi``; a
        republished record is a whole ``bytes`` with source -1.
        """
        n, P = len(rows), self._tf_period
        # runs (first samples ra): one timestamp encoding, no republished message inside
        rb = np.append(ra[1:], n) - 1
        g_a, g_b = ra - j_tf, rb - j_tf  # position in the transforms' period
        u_lo = (g_a - 1) // P  # unit of the first frame
        tf_b = has_tf[rb]
        n_units = (g_b - 1) // P + tf_b - u_lo + 1
        q_a, q_b = (g_a - 1) % P, (g_b - 1) % P  # frame slot in its unit
        run_enc = encoding[ra]
        src_lo = np.zeros(len(ra), dtype=np.int64)
        src_hi = np.zeros(len(ra), dtype=np.int64)
        bufs: list[Any] = [None] * len(ra)
        seq = (ks & 0xFFFFFFFF).astype(np.uint32)
        tu = t.astype(np.uint64)
        svb, nsvb = varint.encode_array(sec, len_s), varint.encode_array(nsec, len_ns)
        for enc in sorted(set(run_enc.tolist())):
            sel = np.flatnonzero(run_enc == enc)
            ls, lns = divmod(enc, 8)
            bt = self._block_tpls[4 + ls + lns]
            nr = n_units[sel]
            row0 = np.cumsum(nr) - nr
            unit_u = np.repeat(u_lo[sel] - row0, nr) + np.arange(int(nr.sum()))
            G = self._fill_units(bt, enc, unit_u, j_tf, rows, tf_values, seq, tu, svb, nsvb)
            U, T, F = bt.unit, bt.tf_size, bt.frame
            src_lo[sel] = row0 * U + T + q_a[sel] * F
            last = (row0 + nr - 1) * U + T
            src_hi[sel] = np.where(tf_b[sel], last, last + (q_b[sel] + 1) * F)
            mv = G.reshape(-1).data
            for r in sel.tolist():
                bufs[r] = mv
        lo_s, hi_s = fstart[ra], end[rb]
        assert np.array_equal(src_hi - src_lo, hi_s - lo_s)
        pieces: list[tuple[int, int, Any, int]] = []
        for a, lo, hi, buf, src in zip(
            ra.tolist(), lo_s.tolist(), hi_s.tolist(), bufs, src_lo.tolist(), strict=True
        ):
            if a in reps:
                pos = int(start[a])
                for _, rec in reps[a]:
                    pieces.append((pos, pos + len(rec), rec, -1))
                    pos += len(rec)
            pieces.append((lo, hi, buf, src))
        return pieces

    def _fill_units(
        self, bt: _BlockTemplate, enc: int, unit_u: np.ndarray, j_tf: int, rows: np.ndarray,
        tf_values: np.ndarray, seq: np.ndarray, t: np.ndarray, svb: np.ndarray,
        nsvb: np.ndarray,
    ) -> np.ndarray:  # fmt: skip
        """(R, unit) uint8: units ``unit_u`` (see :class:`_BlockTemplate`) filled in.

        Unit u holds the transforms of written sample ``u * P + j_tf`` and the frames
        of the P samples after it; slots outside the block hold clipped copies (they
        are never handed on). The units live in an array kept per timestamp encoding
        ``enc`` (its constant bytes are written once; everything else is overwritten),
        valid until the next call for the same encoding.
        """
        R, P = len(unit_u), self._tf_period
        ls, lns = divmod(enc, 8)
        U, T, F, L = bt.unit, bt.tf_size, bt.frame, 4 + ls + lns
        store = self._unit_store.get(enc)
        if store is None or len(store) < R:
            store = np.empty((max(R, 2 * len(store) if store is not None else R), U), np.uint8)
            store[:] = bt.bytes
            self._unit_store[enc] = store
        G = store[:R]
        g0 = unit_u * P + j_tf  # the sample of each unit's transforms
        J = g0[:, None] + np.arange(1, P + 1)  # the samples of its frames (clipped below)
        var = _var_bytes(J, L, ls, lns, seq, t, svb, nsvb)
        frames = G[:, T:].reshape(R, P, F)
        for off in bt.var_offsets:
            frames[:, :, off : off + _VAR + L] = var
        n_vals = R * P * rows.shape[1]
        if len(self._vals_store) < n_vals:
            self._vals_store = np.empty(max(n_vals, 2 * len(self._vals_store)))
        vals = self._vals_store[:n_vals].reshape(R, P, rows.shape[1])
        np.take(rows, J, axis=0, out=vals, mode="clip")
        for col, count, off, stride in bt.runs:
            dst = np.ndarray(
                (R, P, count), dtype="<f8", buffer=G, offset=T + off, strides=(U, F, stride)
            )
            dst[...] = vals[:, :, col : col + count]
        if len(tf_values):
            tf_var = _var_bytes(g0, L, ls, lns, seq, t, svb, nsvb)[:, 4:]
            for off in bt.tf_var_offsets:
                G[:, off : off + _VAR - 4 + L] = tf_var
            bytewise = np.ndarray((R, U - 7), dtype="<f8", buffer=G, strides=(U, 1))
            bytewise[:, bt.tf_positions] = np.take(tf_values, unit_u, axis=0, mode="clip")
        return G

    def _tf_values(self, rows: np.ndarray, tf_js: np.ndarray, k_first: int) -> np.ndarray:
        """(n_tf, 14): the doubles of the two transforms of each sample ``tf_js``."""
        try:
            return scene.transform_table(rows[tf_js, :6])
        except ValueError:
            bad = int(tf_js[np.flatnonzero(np.isinf(rows[tf_js, 3:6]).any(axis=1))[0]])
            raise RecordingError(
                f"{self._where}: sample k={k_first + bad * self._every}: an angle of "
                f"{STATE_TOPIC} is infinite, /tf cannot be written"
            ) from None
