"""Routes of ``/api/viewer3d``: where the browser finds the 3-D view of the cable robot, and
the view itself behind the login (viser's page and a websocket relay, :mod:`backend.viewer3d.proxy`).

Who may see what: every logged-in role gets the page and the view's URL; the
relay of a session's view is opened only for a user who may see that session's
patient (as for the session's telemetry stream: a viewer sees the patients
shared with them, a therapist those assigned to them, an admin all).
"""

from __future__ import annotations

import asyncio
import logging

from fastapi import APIRouter, Depends, HTTPException, Query, Request, WebSocket
from fastapi.responses import Response
from pydantic import BaseModel
from starlette.concurrency import run_in_threadpool

from backend.auth.dependencies import request_token, require_role, user_from_websocket
from backend.auth.service import lookup
from backend.patient.service import PatientNotFound
from backend.session.service import visible_session_record
from backend.user.models import ROLES
from backend.viewer3d.proxy import (
    MAX_RELAYS,
    PAGE_CSP,
    POLICY_VIOLATION,
    TRY_AGAIN_LATER,
    UPSTREAM_MAX_QUEUE,
    UPSTREAM_MAX_SIZE,
    RelayStats,
    ViewerFileNotFound,
    client_file,
    proxied_url,
    relay,
    upstream_url,
    viser_subprotocols,
    websocket_param_allowed,
)
from hardware.protocol import keys

__all__ = ["router", "Viewer3DRead", "viewer_url", "relay_stats"]

log = logging.getLogger(__name__)

router = APIRouter(prefix="/api/viewer3d", tags=["viewer3d"])
anyone = require_role(*ROLES)


class Viewer3DSessionStatus(BaseModel):
    state: str
    frames: int
    samples: int
    rejected: int
    redraws: int
    first_t_s: float | None = None
    last_t_s: float | None = None
    subscribed: bool


class Viewer3DRelays(BaseModel):
    open: int  # relays of this web process open now
    opened: int
    refused: int
    too_slow: int  # closed: the browser took no update for SEND_STALL_S
    gui_dropped: int


class Viewer3DRead(BaseModel):
    url: str  # same origin, through this backend (login, access check)
    direct_url: str  # the viewer process itself, loopback only: for debugging on this machine
    available: bool  # viser installed on this backend node
    running: bool
    port: int
    viewers: int
    sessions: dict[str, Viewer3DSessionStatus]
    relays: Viewer3DRelays


def viewer_url(*, host: str, port: int, session_id: str | None = None) -> str:
    """The viewer page's URL on ``host``, naming ``session_id`` in its websocket path.

    Examples
    --------
    >>> viewer_url(host="127.0.0.1", port=8081)
    'http://127.0.0.1:8081/'
    >>> viewer_url(host="clinic.local", port=8081, session_id="ab-12")
    'http://clinic.local:8081/?websocket=ws://clinic.local:8081/sessions/ab-12'
    """
    if ":" in host and not host.startswith("["):
        host = f"[{host}]"  # IPv6 literal
    base = f"http://{host}:{port}/"
    if session_id is None:
        return base
    return f"{base}?websocket=ws://{host}:{port}/sessions/{session_id}"


def relay_stats(app) -> RelayStats:
    """The app's relay counters (made with the first use: app.py knows nothing of them)."""
    stats = getattr(app.state, "viewer3d_relays", None)
    if stats is None:
        stats = app.state.viewer3d_relays = RelayStats()
    return stats


@router.get("", response_model=Viewer3DRead, responses={422: {}}, dependencies=[Depends(anyone)])
async def get_viewer3d(request: Request, session_id: str | None = Query(default=None, max_length=64)) -> Viewer3DRead:
    """The 3-D view's URL (this page's origin, through the relay) and its counters.

    The viewer process starts with the first cable session; until then
    ``running`` is false and ``direct_url`` names the configured port.  Over
    https the page's websocket is ``wss``.
    """
    if session_id is not None:
        try:
            keys.validate_name(session_id)
        except ValueError as exc:
            raise HTTPException(422, f"session_id: {exc}") from exc
    supervisor = request.app.state.viewer3d
    info = supervisor.info()
    port = info["port"] or supervisor.configured_port
    return Viewer3DRead(
        url=proxied_url(scheme=request.url.scheme, netloc=request.url.netloc or "127.0.0.1", session_id=session_id),
        direct_url=viewer_url(host="127.0.0.1", port=port, session_id=session_id),  # where the viewer binds
        available=info["available"],
        running=info["running"],
        port=port,
        viewers=info["viewers"],
        sessions=info["sessions"],
        relays=relay_stats(request.app).as_dict(),
    )


@router.get("/page/{path:path}", include_in_schema=False, responses={404: {}}, dependencies=[Depends(anyone)])
async def get_viewer_page(path: str, request: Request) -> Response:
    """viser's client page (and any other file of its build), as the viewer process serves it."""
    if not websocket_param_allowed(request.query_params.get("websocket"), netloc=request.url.netloc):
        raise HTTPException(400, "the 3-D view connects only to this server's relay")
    try:
        f = client_file(path)
    except ViewerFileNotFound as exc:
        raise HTTPException(404, str(exc)) from exc
    headers = {"Cache-Control": "private, max-age=300", "Vary": "Accept-Encoding", "Content-Security-Policy": PAGE_CSP}
    if "gzip" in request.headers.get("accept-encoding", ""):
        return Response(f.gzipped, media_type=f.media_type, headers={**headers, "Content-Encoding": "gzip"})
    return Response(f.body, media_type=f.media_type, headers=headers)


class _Browser:
    """A Starlette websocket as the relay's browser end."""

    def __init__(self, websocket: WebSocket):
        self.websocket = websocket

    async def receive(self) -> bytes | str | None:
        message = await self.websocket.receive()
        if message["type"] == "websocket.disconnect":
            return None
        data = message.get("bytes")
        return data if data is not None else message.get("text") or ""

    async def send(self, frame: bytes | str) -> None:
        if isinstance(frame, str):
            await self.websocket.send_text(frame)
        else:
            await self.websocket.send_bytes(frame)

    async def close(self, code: int, reason: str) -> None:
        await self.websocket.close(code=code, reason=reason)


def _may_see(app, user, session_id: str) -> bool:
    with app.state.db.session() as db:
        try:
            visible_session_record(db, user=user, session_id=session_id)
        except PatientNotFound:
            return False
    return True


def _still_allowed(app, token: str | None, session_id: str) -> bool:
    """The relay's re-check: the login still live (not counted as activity) and the patient still visible."""
    if not token:
        return False
    with app.state.db.session() as db:
        found = lookup(db, token=token, policy=app.state.auth_policy, activity=False)
        if found is None:
            return False
        try:
            visible_session_record(db, user=found[0], session_id=session_id)
        except PatientNotFound:
            return False
    return True


async def _refuse(websocket: WebSocket, stats: RelayStats, subprotocol: str | None, code: int, reason: str) -> None:
    # Accepted, then closed: a close before the handshake reaches a browser as a bare
    # HTTP 403, without the code and the reason.
    stats.refused += 1
    await websocket.accept(subprotocol=subprotocol)
    await websocket.close(code=code, reason=reason)


@router.websocket("/ws/{session_id}")
async def relay_viewer(websocket: WebSocket, session_id: str) -> None:
    """The 3-D view of one session, relayed from the viewer process for a user who may see it.

    Refusals close with 1008 (not logged in, an invalid id, a session whose
    patient is not the user's to see: these two are not told apart) or 1013 (the
    viewer is not running, or too many relays are open).  An open relay checks
    again every :data:`~backend.viewer3d.proxy.RECHECK_S` and closes with 1008
    once the user signed out, the login expired or the patient is no longer
    shared with them (watching is not activity: it keeps no login alive).
    """
    stats = relay_stats(websocket.app)
    offered = viser_subprotocols(websocket.scope.get("subprotocols"))
    first = offered[0] if offered else None
    user = await run_in_threadpool(user_from_websocket, websocket)
    if user is None:
        await _refuse(websocket, stats, first, POLICY_VIOLATION, "not logged in")
        return
    try:
        keys.validate_name(session_id)
        allowed = await run_in_threadpool(_may_see, websocket.app, user, session_id)
    except ValueError:
        allowed = False
    if not allowed:
        await _refuse(websocket, stats, first, POLICY_VIOLATION, "no such session for this user")
        return
    # A slot is taken before the first await that follows, so concurrent opens
    # cannot all pass the check while their connections are being set up.
    slots = _relay_slots(websocket.app)
    if slots.locked():
        await _refuse(websocket, stats, first, TRY_AGAIN_LATER, "too many 3-D views open")
        return
    await slots.acquire()  # free: returns at once
    try:
        await _relay_to_viewer(websocket, stats, first, offered, user, session_id)
    finally:
        slots.release()


def _relay_slots(app) -> asyncio.Semaphore:
    slots = getattr(app.state, "viewer3d_relay_slots", None)
    if slots is None:
        slots = app.state.viewer3d_relay_slots = asyncio.Semaphore(MAX_RELAYS)
    return slots


async def _relay_to_viewer(websocket: WebSocket, stats: RelayStats, first, offered, user, session_id: str) -> None:
    """Connect to the viewer process and relay until either side closes."""
    supervisor = websocket.app.state.viewer3d
    port = supervisor.bound_port if supervisor.running else None
    if port is None:
        await _refuse(websocket, stats, first, TRY_AGAIN_LATER, "the 3-D viewer is not running")
        return

    import websockets.asyncio.client
    import websockets.exceptions

    try:
        viewer = await websockets.asyncio.client.connect(
            upstream_url(port, session_id),
            subprotocols=offered or None,
            compression=None,  # as viser serves: its frames are compressed already
            proxy=None,  # loopback: never an HTTP proxy from the environment
            open_timeout=5.0,
            ping_interval=None,  # loopback needs no keepalive
            max_size=UPSTREAM_MAX_SIZE,
            max_queue=UPSTREAM_MAX_QUEUE,
        )
    except (OSError, TimeoutError, websockets.exceptions.InvalidHandshake) as exc:
        log.warning("3-D view relay: cannot reach the viewer on port %d: %r", port, exc)
        await _refuse(websocket, stats, first, TRY_AGAIN_LATER, "cannot reach the 3-D viewer")
        return
    try:
        await websocket.accept(subprotocol=viewer.subprotocol)
        log.info("3-D view relay of session %s opened for user %s (%d open)", session_id, user.id, stats.open + 1)
        token = request_token(websocket.headers, websocket.cookies)

        async def still_allowed() -> bool:
            return await run_in_threadpool(_still_allowed, websocket.app, token, session_id)

        end = await relay(_Browser(websocket), viewer, stats, still_allowed=still_allowed)
        log.info("3-D view relay of session %s closed by the %s: %d %s (%d open)",
                 session_id, end.by, end.code, end.reason, stats.open)
    finally:
        await viewer.close()
