"""Routes of ``/api/sessions``, including the live telemetry WebSocket."""

from __future__ import annotations

import asyncio
import json

from fastapi import APIRouter, HTTPException, Request, WebSocket, WebSocketDisconnect
from starlette.concurrency import run_in_threadpool

from backend.session.schemas import SessionCreate, SessionRead
from backend.session.service import SessionError, SessionManager

router = APIRouter(prefix="/api/sessions", tags=["sessions"])

# Viewers get at most this many samples per second: a 10 s chart needs no more,
# and ten viewers of a 1 kHz loop must not cost the loop its deadlines.
MAX_VIEWER_RATE_HZ = 125.0
SEND_INTERVAL_S = 0.04
# The 10 s backlog a new viewer gets goes out in pieces this size: one big
# json.dumps would hold the GIL for milliseconds.
MAX_SAMPLES_PER_MESSAGE = 200
STATUS_INTERVAL_S = 1.0


def _manager(request: Request) -> SessionManager:
    return request.app.state.sessions


def _call(fn, **kwargs):
    try:
        return fn(**kwargs)
    except SessionError as exc:
        raise HTTPException(exc.status, exc.message) from exc


@router.post("", status_code=201, response_model=SessionRead)
async def create_session(spec: SessionCreate, request: Request) -> SessionRead:
    """Start a controller session on a device."""
    # Querying the device blocks for up to a couple of seconds: keep it off the event loop.
    session = await run_in_threadpool(_call, _manager(request).create, spec=spec)
    return session.read()


@router.get("", response_model=list[SessionRead])
def list_sessions(request: Request) -> list[SessionRead]:
    return [s.read() for s in _manager(request).list()]


@router.get("/{session_id}", response_model=SessionRead)
def get_session(session_id: str, request: Request) -> SessionRead:
    return _call(_manager(request).get, session_id=session_id).read()


@router.post("/{session_id}/stop", response_model=SessionRead)
async def stop_session(session_id: str, request: Request) -> SessionRead:
    session = await run_in_threadpool(_call, _manager(request).stop, session_id=session_id)
    return session.read()


@router.post("/{session_id}/estop", response_model=SessionRead)
async def estop_session(session_id: str, request: Request) -> SessionRead:
    session = await run_in_threadpool(_call, _manager(request).stop, session_id=session_id, estop=True)
    return session.read()


@router.websocket("/{session_id}/stream")
async def stream_session(websocket: WebSocket, session_id: str) -> None:
    """Telemetry batches every 40 ms and a session status at least once a second."""
    manager: SessionManager = websocket.app.state.sessions
    try:
        session = manager.get(session_id=session_id)
    except SessionError:
        await websocket.close(code=4404, reason="unknown session")
        return
    await websocket.accept()
    runner = session.runner
    buffer = runner.telemetry
    every = max(1, round(1.0 / (runner.period_s * MAX_VIEWER_RATE_HZ)))
    cursor = max(0, buffer.total - int(10.0 / runner.period_s))  # start with the last 10 s
    loop = asyncio.get_running_loop()
    last_status = 0.0
    last_state = None
    try:
        while True:
            finished = runner.state.finished  # read first, so the last samples still go out
            samples, cursor = buffer.since(cursor, every)
            for start in range(0, len(samples), MAX_SAMPLES_PER_MESSAGE):
                chunk = buffer.columns(samples[start : start + MAX_SAMPLES_PER_MESSAGE])
                await websocket.send_text(json.dumps({"type": "telemetry", "samples": chunk}))
                await asyncio.sleep(0)
            now = loop.time()
            if finished or runner.state != last_state or now - last_status >= STATUS_INTERVAL_S:
                last_state, last_status = runner.state, now
                await websocket.send_text(json.dumps({"type": "session", "session": session.read().model_dump(mode="json")}))
            if finished:
                await websocket.close()
                return
            await asyncio.sleep(SEND_INTERVAL_S)
    except (WebSocketDisconnect, RuntimeError):
        return
