"""What the live server tells the user on stderr: few lines, and never a blocking write.

A client can make the server want to say something thousands of times a second (invalid
frames, refused handshakes). Printed as they come, 7,756 lines in 12 s were measured, and
with stderr a pipe that nobody reads the run stalled once ~64 KB of them filled it. So:

- a notice has a *key* (what happened, and to whom); each key is printed once, later
  occurrences are only counted;
- at most :data:`BURST` lines per :data:`WINDOW_S` seconds in all, the rest counted;
- the lines are written by a thread of their own through a bounded queue: the server
  and the simulation only ever enqueue (``put_nowait``; a full queue drops the line and
  counts it), so a stderr that blocks stops that thread and nothing else;
- :meth:`Notices.close` prints what was counted and not printed, in one line, and waits
  at most a moment for the writer;
- characters that are not printable (a client chose some of the text: an origin, a
  subprotocol) are written as ``?``, so no escape sequence reaches the terminal.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Hashable
from typing import TextIO

__all__ = ["BURST", "WINDOW_S", "Notices"]

#: Most lines printed per :data:`WINDOW_S` seconds.
BURST = 20
#: Length of the rate window [s].
WINDOW_S = 10.0
#: Lines waiting for the writer thread at most; more are dropped (and counted).
_QUEUE_LINES = 64
#: Distinct keys remembered; past that every notice counts as seen (memory stays bounded).
_MAX_KEYS = 4096


class Notices:
    """Rate-limited, non-blocking one-line notices on a stream (stderr by default).

    Parameters
    ----------
    prefix : str
        Put before every line (e.g. ``"live view: "``).
    stream : callable or None
        Returns the stream to write to, looked up at each write (default: ``sys.stderr``).
    clock : callable
        Monotonic clock [s].
    """

    def __init__(
        self,
        prefix: str = "",
        stream: Callable[[], TextIO] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._prefix = prefix
        self._stream = stream or (lambda: sys.stderr)
        self._clock = clock
        self._lock = threading.Lock()
        self._seen: set[Hashable] = set()
        self._window_start = -float("inf")
        self._window_lines = 0
        self.suppressed: Counter[str] = Counter()
        self._queue: queue.Queue[str | None] = queue.Queue(_QUEUE_LINES)
        self._thread: threading.Thread | None = None
        self._closed = False

    def say(self, text: str, key: Hashable | None = None, kind: str = "notices") -> bool:
        """Print ``text`` unless ``key`` was printed before or the rate is exceeded.

        ``kind`` names what was held back in the closing count. Returns whether the line
        was queued for printing.
        """
        text = "".join(ch if ch.isprintable() else "?" for ch in text)  # a client wrote it
        with self._lock:
            if self._closed:
                return False
            if key is not None:
                if key in self._seen or len(self._seen) >= _MAX_KEYS:
                    self.suppressed[kind] += 1
                    return False
                self._seen.add(key)
            now = self._clock()
            if now - self._window_start >= WINDOW_S:
                self._window_start, self._window_lines = now, 0
            if self._window_lines >= BURST:
                self.suppressed[kind] += 1
                return False
            self._window_lines += 1
        if self._enqueue(text):
            return True
        with self._lock:
            self.suppressed[kind] += 1
        return False

    def _enqueue(self, text: str) -> bool:
        with self._lock:
            if self._thread is None:
                self._thread = threading.Thread(
                    target=self._write, name="live-notices", daemon=True
                )
                self._thread.start()
        try:
            self._queue.put_nowait(self._prefix + text)
        except queue.Full:
            return False
        return True

    def _write(self) -> None:
        while True:
            line = self._queue.get()
            if line is None:
                return
            try:
                stream = self._stream()
                stream.write(line + "\n")
                stream.flush()
            except (OSError, ValueError):  # closed or broken stderr: nothing to tell
                pass

    def close(self, wait_s: float = 0.5) -> None:
        """Print the count of what was held back (one line) and stop the writer."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            held = dict(self.suppressed)
        if held:  # past the rate limit: it is the last line
            what = ", ".join(f"{n} {kind}" for kind, n in sorted(held.items()))
            self._enqueue(f"not printed: {what}")
        with self._lock:
            thread = self._thread
        if thread is None:
            return
        try:
            self._queue.put(None, timeout=wait_s)
        except queue.Full:
            return
        thread.join(wait_s)
