"""Same-origin access to the 3-D view, behind the login: viser's page and a websocket relay.

The viewer process (:mod:`backend.viewer3d.server`) listens on loopback and has
no login of its own.  A colleague following a session from another machine
reaches it through the web process instead:

* ``GET /api/viewer3d/page/`` serves viser's client (one self-contained
  ``index.html``), read from the installed viser package: the same files the
  viewer process serves, without a second hop, and without importing viser
  (and its scene-graph stack) into the web process.
* ``WebSocket /api/viewer3d/ws/<session_id>`` relays frames both ways between
  the browser and ``ws://127.0.0.1:<port>/sessions/<session_id>``, once the
  cookie's user is known and may see that session's patient.

Back-pressure (a slow browser)
------------------------------
The relay never queues frames of its own: it sends each frame from viser to the
browser before it reads the next one.  What the web process holds for a slow
browser is therefore bounded: at most :data:`UPSTREAM_MAX_QUEUE` frames in the
websockets client's buffer, the frame being sent, and uvicorn's write buffer
(64 KiB before it stops taking more); below that, the kernel's socket buffer
(bounded by ``net.ipv4.tcp_wmem``, 4 MiB by default).  Once those are full, the
relay stops reading viser's socket, and viser's per-client buffer keeps only the
newest of each scene update (its messages have redundancy keys: a node's new
points replace its old ones): **old scene updates are dropped, by viser**.  A
browser that takes no frame for :data:`SEND_STALL_S` is **closed** (1013, "try
again later"; viser's client reconnects by itself and gets the whole scene
afresh).  The proxy cannot drop frames itself: they are deltas of a scene (a
node is created once, then only its changes travel), and a dropped creation
would break the view.

A redraw is one frame of some 0.7 kB, 25-30 a second: a browser that falls
behind sees its view lag by up to what the kernel buffers hold (minutes at
4 MiB) before the stall closes it.  Bounding that lag would take the browser
socket's ``SO_SNDBUF``, which ASGI does not expose.

Read-only viewers
-----------------
The viser page has a session dropdown (the viewer process lists every cable
session of the site).  A relay is pinned to the session its path names: the
browser's GUI changes (``GuiUpdateMessage``, the dropdown being the only input
of the view's GUI) are not passed on, so nobody switches through the relay to
a session of a patient not theirs.  Camera moves and the rest pass unchanged.

Pure parts (URL building, the frame filter, the relay loop over two small
endpoint interfaces) are separate from the route glue in
:mod:`backend.viewer3d.views`.
"""

from __future__ import annotations

import asyncio
import gzip
import importlib.util
import logging
import mimetypes
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Protocol
from urllib.parse import quote

from hardware.protocol import keys

__all__ = [
    "PAGE_CSP",
    "websocket_param_allowed",
    "PAGE_PATH",
    "WS_PATH",
    "SEND_STALL_S",
    "UPSTREAM_MAX_QUEUE",
    "UPSTREAM_MAX_SIZE",
    "MAX_RELAYS",
    "RECHECK_S",
    "POLICY_VIOLATION",
    "GOING_AWAY",
    "INTERNAL_ERROR",
    "TRY_AGAIN_LATER",
    "ViewerFileNotFound",
    "ClientFile",
    "RelayStats",
    "RelayEnd",
    "proxied_url",
    "upstream_url",
    "viser_subprotocols",
    "client_file",
    "passes_to_viewer",
    "relay",
]

log = logging.getLogger(__name__)

#: Where the SPA finds viser's page (under the viewer3d router's prefix, so the SPA's
#: catch-all route does not take it).
PAGE_PATH = "/api/viewer3d/page/"
#: The relay's path, followed by the session id.
WS_PATH = "/api/viewer3d/ws/"
#: A browser that has not taken a frame for this long is closed (1013): it would only
#: hold the viewer's updates for nobody.  Long enough for a tab in the background.
SEND_STALL_S = 10.0
#: Frames from viser the relay's websockets client buffers at most while the browser is
#: slow (high-water mark; reading resumes at 1): with the frame in flight, what the relay
#: holds per slow browser.  A redraw is one frame of some 0.7 kB.
UPSTREAM_MAX_QUEUE = 4
#: Largest frame from viser the relay takes (viser's own limit is 50 MB, for renders the
#: 3-D view never asks for; its first frames, the whole scene, are a few kB).
UPSTREAM_MAX_SIZE = 8 * 1024 * 1024
#: Relays open at once at most: each costs the web process two tasks and a socket.
MAX_RELAYS = 32
#: How often an open relay checks again that its user is still signed in and may still see
#: the session (a logout, an expired login or a withdrawn share ends the view within this).
RECHECK_S = 15.0

# Close codes (RFC 6455): policy violation, going away, internal error, try again later.
POLICY_VIOLATION = 1008
GOING_AWAY = 1001
INTERNAL_ERROR = 1011
TRY_AGAIN_LATER = 1013
# What may be sent on to the other side: 1005, 1006 and 1015 only describe a close.
_SENDABLE = set(range(1000, 1004)) | set(range(1007, 1015)) | set(range(3000, 5000))


class ViewerFileNotFound(ValueError):
    """A page path that is not a file of viser's client (or tries to leave its folder)."""


def websocket_param_allowed(value: str | None, *, netloc: str) -> bool:
    """Is ``value`` (the page's ``?websocket=``) this origin's relay of one session?

    viser's client connects to whatever that parameter names, and its protocol
    can run script in the page: served on the app's origin, it must only ever
    talk to our own relay.

    Examples
    --------
    >>> websocket_param_allowed("ws://clinic:8000/api/viewer3d/ws/ab-12", netloc="clinic:8000")
    True
    >>> websocket_param_allowed("wss://evil.example/x", netloc="clinic:8000")
    False
    >>> websocket_param_allowed(None, netloc="clinic:8000")
    True
    """
    if value is None:
        return True
    for ws_scheme in ("ws", "wss"):  # a TLS proxy in front may hide the browser's scheme
        prefix = f"{ws_scheme}://{netloc}{WS_PATH}"
        if value.startswith(prefix):
            session_id = value[len(prefix):]
            try:
                keys.validate_name(session_id)
            except ValueError:
                return False
            return True
    return False


#: Sent with viser's page: it may connect only to this origin (its relay) and be
#: framed only by this origin's pages.
PAGE_CSP = "connect-src 'self' blob: data:; frame-ancestors 'self'"


def proxied_url(*, scheme: str, netloc: str, session_id: str | None = None) -> str:
    """The same-origin URL of the 3-D view of ``session_id``, as the live page's iframe opens it.

    Parameters
    ----------
    scheme : str
        The scheme the page came with (``https`` gives a ``wss`` websocket).
    netloc : str
        ``host[:port]`` the page came from (the request's Host).
    session_id : str, optional
        The session to watch; without one the page has no websocket to connect to.

    Returns
    -------
    str
        ``/api/viewer3d/page/?websocket=<ws|wss>://<netloc>/api/viewer3d/ws/<session_id>``.

    Raises
    ------
    ValueError
        If ``netloc`` is empty or the scheme is not http(s).

    Examples
    --------
    >>> proxied_url(scheme="http", netloc="127.0.0.1:8000", session_id="ab-12")
    '/api/viewer3d/page/?websocket=ws://127.0.0.1:8000/api/viewer3d/ws/ab-12'
    >>> proxied_url(scheme="https", netloc="clinic.example", session_id="ab-12")
    '/api/viewer3d/page/?websocket=wss://clinic.example/api/viewer3d/ws/ab-12'
    >>> proxied_url(scheme="http", netloc="[::1]:8000", session_id="x")
    '/api/viewer3d/page/?websocket=ws://%5B::1%5D:8000/api/viewer3d/ws/x'
    >>> proxied_url(scheme="http", netloc="clinic.example")
    '/api/viewer3d/page/'
    """
    if scheme not in ("http", "https"):
        raise ValueError(f"the page's scheme must be http or https, got {scheme!r}")
    if not netloc:
        raise ValueError("the page's host is empty")
    if session_id is None:
        return PAGE_PATH
    ws_scheme = "wss" if scheme == "https" else "ws"
    # Percent-encoded where a query value needs it (an IPv6 literal's brackets);
    # viser's client reads the parameter with URLSearchParams, which decodes it.
    target = quote(f"{ws_scheme}://{netloc}{WS_PATH}{session_id}", safe=":/")
    return f"{PAGE_PATH}?websocket={target}"


def upstream_url(port: int, session_id: str) -> str:
    """The viewer process's websocket for ``session_id`` (loopback).

    Examples
    --------
    >>> upstream_url(8081, "ab-12")
    'ws://127.0.0.1:8081/sessions/ab-12'
    """
    return f"ws://127.0.0.1:{int(port)}/sessions/{session_id}"


def viser_subprotocols(offered) -> list[str]:
    """The subprotocols a browser offered that viser takes (``viser-v<version>``).

    viser rejects a client of another version; the relay passes the offer on
    and answers the browser with what viser chose.

    Examples
    --------
    >>> viser_subprotocols(["viser-v1.1.1", "chat"])
    ['viser-v1.1.1']
    >>> viser_subprotocols(None)
    []
    """
    return [p for p in (offered or ()) if isinstance(p, str) and p.startswith("viser-v")]


# -- viser's page ----------------------------------------------------------------------


@dataclass(frozen=True)
class ClientFile:
    """One file of viser's client, ready to serve (plain and gzip-compressed)."""

    body: bytes
    gzipped: bytes
    media_type: str


def _client_dir() -> Path:
    spec = importlib.util.find_spec("viser")  # locates the package without importing it
    if spec is None or not spec.submodule_search_locations:
        raise ViewerFileNotFound("viser is not installed on this backend node")
    return Path(next(iter(spec.submodule_search_locations))) / "client" / "build"


@lru_cache(maxsize=16)
def client_file(relpath: str) -> ClientFile:
    """The file ``relpath`` of viser's client build (``""`` is ``index.html``), cached.

    Raises
    ------
    ViewerFileNotFound
        If viser is missing, or ``relpath`` has a ``..`` segment or names no file.

    Examples
    --------
    >>> page = client_file("")
    >>> page.media_type, page.body.startswith(b"<!doctype html>")
    ('text/html; charset=utf-8', True)
    >>> client_file("../_viser.py")
    Traceback (most recent call last):
    ...
    backend.viewer3d.proxy.ViewerFileNotFound: not a file of viser's client: '../_viser.py'
    """
    segments = [s for s in relpath.replace("\\", "/").split("/") if s and s != "."]
    if any(s == ".." for s in segments):
        raise ViewerFileNotFound(f"not a file of viser's client: {relpath!r}")
    root = _client_dir()
    path = root.joinpath(*segments) if segments else root / "index.html"
    if not path.is_file():
        raise ViewerFileNotFound(f"not a file of viser's client: {relpath!r}")
    body = path.read_bytes()
    media_type = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
    if media_type.startswith("text/") or media_type == "application/javascript":
        media_type += "; charset=utf-8"
    # Compressed once (viser 1.1.1's page: 819 kB, 668 kB gzipped; its script is packed already).
    return ClientFile(body=body, gzipped=gzip.compress(body, compresslevel=6, mtime=0), media_type=media_type)


# -- the relay -------------------------------------------------------------------------


_GUI_UPDATE = b"GuiUpdateMessage"


def passes_to_viewer(frame: bytes | str) -> bool:
    """Whether a browser's frame goes on to the viewer (not a GUI change: see the module notes).

    viser's client sends each message as one msgpack map with a ``type`` key.

    Examples
    --------
    >>> import msgspec
    >>> passes_to_viewer(msgspec.msgpack.encode({"type": "ViewerCameraMessage", "fov": 1.0}))
    True
    >>> passes_to_viewer(msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": "u", "updates": {"value": "x"}}))
    False
    """
    if isinstance(frame, str):
        return True  # viser takes binary frames only: it refuses this one itself
    if _GUI_UPDATE not in frame:  # the common case (camera moves) without decoding
        return True
    import msgspec  # viser's dependency (its wire format), as websockets is

    try:
        message = msgspec.msgpack.decode(frame)
    except msgspec.DecodeError:
        return True  # not ours to judge: viser refuses what it cannot read
    return not (isinstance(message, dict) and message.get("type") == "GuiUpdateMessage")


@dataclass
class RelayStats:
    """Counters of the web process's relays (one per app, read by ``GET /api/viewer3d``).

    Attributes
    ----------
    open : int
        Relays open now.
    opened : int
        Relays opened since the start.
    refused : int
        Websockets closed before any relay (no login, no access, no viewer, too many).
    too_slow : int
        Relays closed because the browser took no frame for :data:`SEND_STALL_S`.
    gui_dropped : int
        Browser GUI changes not passed on.
    """

    open: int = 0
    opened: int = 0
    refused: int = 0
    too_slow: int = 0
    gui_dropped: int = 0
    closes: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "open": self.open,
            "opened": self.opened,
            "refused": self.refused,
            "too_slow": self.too_slow,
            "gui_dropped": self.gui_dropped,
        }


class BrowserEnd(Protocol):
    """The browser's side of a relay (an accepted Starlette websocket, adapted)."""

    async def receive(self) -> bytes | str | None:
        """The next frame; None once the browser closed."""

    async def send(self, frame: bytes | str) -> None: ...

    async def close(self, code: int, reason: str) -> None: ...


class ViewerEnd(Protocol):
    """The viewer's side (a ``websockets`` client connection)."""

    close_code: int | None
    close_reason: str | None

    async def recv(self) -> bytes | str: ...

    async def send(self, frame: bytes | str) -> None: ...

    async def close(self, code: int = 1000, reason: str = "") -> None: ...


@dataclass(frozen=True)
class RelayEnd:
    """How a relay ended: which side went first, and the close sent to the other."""

    by: str  # "browser", "viewer", "stall" or "access"
    code: int
    reason: str


async def _browser_to_viewer(browser: BrowserEnd, viewer: ViewerEnd, stats: RelayStats) -> RelayEnd:
    while True:
        frame = await browser.receive()
        if frame is None:
            return RelayEnd("browser", GOING_AWAY, "the browser left")
        if not passes_to_viewer(frame):
            stats.gui_dropped += 1
            continue
        await viewer.send(frame)


async def _viewer_to_browser(browser: BrowserEnd, viewer: ViewerEnd, stall_s: float) -> RelayEnd:
    import websockets.exceptions

    while True:
        try:
            frame = await viewer.recv()
        except websockets.exceptions.ConnectionClosed:
            code = viewer.close_code
            if code not in _SENDABLE:
                return RelayEnd("viewer", INTERNAL_ERROR, "the 3-D viewer went away")
            return RelayEnd("viewer", code, viewer.close_reason or "the 3-D viewer closed")
        try:
            # One frame at a time: while this waits, nothing more is read from viser.
            # asyncio.timeout, not wait_for: Python 3.11's wait_for swallows a
            # cancel that comes as the send completes, and the relay's end then
            # waited forever for this task while it relayed on (a CI run, 2026-12-20).
            async with asyncio.timeout(stall_s):
                await browser.send(frame)
        except TimeoutError:
            return RelayEnd("stall", TRY_AGAIN_LATER, f"the browser took no 3-D view update for {stall_s:g} s")
        except Exception:  # the browser's socket went while we sent (Starlette, uvicorn or OS error)
            return RelayEnd("browser", GOING_AWAY, "the browser left")


async def _watch_access(still_allowed, recheck_s: float) -> RelayEnd:
    while True:
        await asyncio.sleep(recheck_s)
        if not await still_allowed():
            return RelayEnd("access", POLICY_VIOLATION, "signed out, or no longer allowed to see this session")


async def relay(
    browser: BrowserEnd,
    viewer: ViewerEnd,
    stats: RelayStats,
    *,
    stall_s: float = SEND_STALL_S,
    still_allowed=None,
    recheck_s: float = RECHECK_S,
) -> RelayEnd:
    """Relay frames both ways until one side closes, then close the other.

    The browser's GUI changes are dropped (:func:`passes_to_viewer`); a browser
    that takes no frame for ``stall_s`` is closed with 1013 and the viewer
    connection with 1001; a user no longer allowed (``still_allowed``, asked
    every ``recheck_s``) is closed with 1008.  ``stats.open`` counts the relay
    while it runs.

    Parameters
    ----------
    browser : BrowserEnd
        The accepted browser websocket.
    viewer : ViewerEnd
        The open connection to the viewer process.
    stats : RelayStats
        The app's counters.
    stall_s : float
        How long a frame may wait for the browser.
    still_allowed : async callable returning bool, optional
        Whether the user is still signed in and may still see the session.
    recheck_s : float
        How often ``still_allowed`` is asked.

    Returns
    -------
    RelayEnd
        Who ended it and the close code and reason sent to the other side.
    """
    stats.open += 1
    stats.opened += 1
    tasks = [
        asyncio.create_task(_browser_to_viewer(browser, viewer, stats), name="viewer3d-relay-up"),
        asyncio.create_task(_viewer_to_browser(browser, viewer, stall_s), name="viewer3d-relay-down"),
    ]
    if still_allowed is not None:
        tasks.append(asyncio.create_task(_watch_access(still_allowed, recheck_s), name="viewer3d-relay-access"))
    end = RelayEnd("viewer", INTERNAL_ERROR, "relay failed")
    try:
        done, _pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        first = next(iter(done))
        exc = first.exception()
        if exc is None:
            end = first.result()
        else:
            import websockets.exceptions

            if isinstance(exc, websockets.exceptions.ConnectionClosed):  # a send to the viewer
                end = RelayEnd("viewer", INTERNAL_ERROR, "the 3-D viewer went away")
            else:
                log.warning("3-D view relay failed: %r", exc)
                end = RelayEnd("viewer", INTERNAL_ERROR, "relay failed")
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        stats.open -= 1
    if end.by == "stall":
        stats.too_slow += 1
    stats.closes[end.by] = stats.closes.get(end.by, 0) + 1
    # Close the other side (both, after a stall or a withdrawn access); neither close may hang the relay.
    if end.by != "browser":
        await _quietly(browser.close(end.code, end.reason))
    if end.by != "viewer":
        why = {"browser": "the browser left", "stall": "the browser was too slow"}.get(end.by, "access withdrawn")
        await _quietly(viewer.close(GOING_AWAY, why))
    return end


async def _quietly(close, timeout_s: float = 2.0) -> None:
    try:
        async with asyncio.timeout(timeout_s):  # not wait_for: see _viewer_to_browser
            await close
    except Exception:  # the other side is gone already, or stuck: the relay is over either way
        pass
