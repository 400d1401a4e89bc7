"""Who may connect to the live server, and the addresses to tell the user.

- **Origin.** A browser sends the page's origin with every WebSocket handshake; any page
  the user has open could otherwise watch the run (cross-site WebSocket hijacking). The
  server takes clients that send no ``Origin`` (native clients, the Python and Node
  libraries), pages of this machine (``http(s)://localhost``, ``127.x.x.x``, ``[::1]``,
  any port) and ``file://`` (a page opened from disk; the desktop viewers, Foxglove's and
  Lichtblick's Electron apps, load their own pages that way). Anything else needs
  ``--allow-origin`` (e.g. ``https://app.foxglove.dev`` for Foxglove's web app, or ``*``).
  ``null`` (a sandboxed frame of any site sends it) is refused unless named.
- **Subprotocol.** The Foxglove WebSocket protocol is spoken under two names:
  ``foxglove.sdk.v1`` (Foxglove SDK servers, current viewers) and ``foxglove.websocket.v1``
  (the same protocol, its earlier name, which older Lichtblick releases, PlotJuggler and
  ``@foxglove/ws-protocol``'s default client offer). Foxglove states that the two are the
  same protocol today; the server accepts both and prefers the first.
- **Addresses.** ``--host 0`` (``0.0.0.0``, ``::``, ``""``) binds every interface, but
  ``ws://0.0.0.0:8765`` is no address a viewer can open: :func:`connect_urls` gives
  ``localhost`` for this machine and the host name for the others.
"""

from __future__ import annotations

import re
import socket
from collections.abc import Iterable, Sequence

from cosim.errors import LiveViewError

__all__ = [
    "SUBPROTOCOLS",
    "OriginPolicy",
    "bind_address",
    "choose_subprotocol",
    "connect_urls",
    "is_wildcard",
]

#: The protocol's names, in order of preference.
SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")

_LOCAL = re.compile(
    r"^https?://(localhost|127(\.\d{1,3}){3}|\[::1\])(:\d{1,5})?$", re.IGNORECASE
)
_ORIGIN = re.compile(r"^[a-z][a-z0-9+.-]*://[^\s/]*$", re.IGNORECASE)
_WILDCARDS = ("0", "0.0.0.0", "", "::", "[::]")


class OriginPolicy:
    """Decide from a handshake's ``Origin`` header whether the client may connect.

    Parameters
    ----------
    allow : iterable of str
        Origins allowed besides this machine's (``scheme://host[:port]``, ``file://``,
        ``null``), or ``*`` for any.
    """

    def __init__(self, allow: Iterable[str] = ()) -> None:
        self.allow = tuple(allow)
        for origin in self.allow:
            if origin not in ("*", "null") and not _ORIGIN.match(origin):
                raise LiveViewError(
                    f"--allow-origin: {origin!r} is not an origin "
                    "(scheme://host[:port], e.g. https://app.foxglove.dev, or *)"
                )
        self._any = "*" in self.allow
        self._extra = {o.lower().rstrip("/") for o in self.allow}

    def allows(self, origin: str | None) -> bool:
        """Return whether a client whose handshake carries ``origin`` may connect."""
        if origin is None or self._any:
            return True
        o = origin.strip().lower().rstrip("/")
        return bool(_LOCAL.match(o)) or o in ("file:", "file:/") or o in self._extra


def choose_subprotocol(offered: Sequence[str]) -> str | None:
    """Return the subprotocol to answer a client offering ``offered`` (None: none shared)."""
    for name in SUBPROTOCOLS:
        if name in offered:
            return name
    return None


def is_wildcard(host: str) -> bool:
    """Whether ``host`` means every interface (``0``, ``0.0.0.0``, ``::``, ``""``)."""
    return host.strip() in _WILDCARDS


def bind_address(host: str) -> str | None:
    """Return the host to bind: None (every interface, IPv6 and IPv4) for a wildcard.

    ``0.0.0.0`` stays IPv4 only, as the user wrote it.
    """
    h = host.strip()
    if h == "0.0.0.0":
        return h
    if h in ("0", "", "::", "[::]"):
        return None
    return h[1:-1] if h.startswith("[") and h.endswith("]") else h


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def connect_urls(host: str, port: int) -> list[tuple[str, str]]:
    """Return the URLs a viewer can open, each with where it works from.

    ``127.0.0.1`` (and ``localhost``) give ``ws://localhost:PORT``; a wildcard host gives
    that plus ``ws://HOSTNAME:PORT`` for other machines; any other host is given as is.
    """
    h = host.strip()
    if h in ("127.0.0.1", "localhost", "::1", "[::1]"):
        return [(f"ws://localhost:{port}", "this machine")]
    if is_wildcard(h):
        urls = [(f"ws://localhost:{port}", "this machine")]
        name = socket.gethostname()
        if name and name != "localhost":
            urls.append((f"ws://{_url_host(name)}:{port}", "other machines"))
        return urls
    return [(f"ws://{_url_host(bind_address(h) or h)}:{port}", "")]
