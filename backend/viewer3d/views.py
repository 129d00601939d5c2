"""Route of ``/api/viewer3d``: where the browser finds the 3-D view of the cable robot."""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from pydantic import BaseModel

from backend.auth.dependencies import require_role
from backend.user.models import ROLES
from hardware.protocol import keys

__all__ = ["router", "Viewer3DRead", "viewer_url"]

router = APIRouter(prefix="/api/viewer3d", tags=["viewer3d"])


class Viewer3DSessionStatus(BaseModel):
    state: str
    frames: int
    samples: int
    rejected: int
    redraws: int
    first_t_s: float | None = None
    last_t_s: float | None = None
    subscribed: bool


class Viewer3DRead(BaseModel):
    url: str
    available: bool  # viser installed on this backend node
    running: bool
    port: int
    viewers: int
    sessions: dict[str, Viewer3DSessionStatus]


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


@router.get("", response_model=Viewer3DRead, responses={422: {}}, dependencies=[Depends(require_role(*ROLES))])
async def get_viewer3d(request: Request, session_id: str | None = Query(default=None, max_length=64)) -> Viewer3DRead:
    """The 3-D view's URL (same host as this page, the viewer's own port) and its counters.

    The viewer process starts with the first cable session; until then
    ``running`` is false and the URL names the configured port.
    """
    if session_id is not None:
        try:
            keys.validate_name(session_id)
        except ValueError as exc:
            raise HTTPException(422, f"session_id: {exc}") from exc
    supervisor = request.app.state.viewer3d
    info = supervisor.info()
    port = info["port"] or supervisor.configured_port
    host = request.url.hostname or "127.0.0.1"
    return Viewer3DRead(
        url=viewer_url(host=host, port=port, session_id=session_id),
        available=info["available"],
        running=info["running"],
        port=port,
        viewers=info["viewers"],
        sessions=info["sessions"],
    )
