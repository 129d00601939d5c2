"""Routes of ``/api/sessions``, including the live telemetry WebSocket.

Who may do what: therapists (assigned to the patient) and admins start and stop
sessions; anyone who may see a session's patient may watch it and press E-STOP
(stopping a machine is never refused to someone watching it).
"""

from __future__ import annotations

import asyncio
import json

from fastapi import APIRouter, Depends, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import JSONResponse
from sqlalchemy import select
from sqlalchemy.orm import Session as DbSession
from starlette.concurrency import run_in_threadpool

from backend.audit.service import record
from backend.auth.dependencies import client_ip, get_db, require_role, urgent, user_from_websocket
from backend.identification.service import latest_leg
from backend.patient.models import PatientAssignment
from backend.patient.service import PatientNotFound, visible_patient
from backend.session.models import SessionRecord
from backend.session.remote_stream import RemoteSession, remote_sessions
from backend.session.schemas import GainsChange, SessionCreate, SessionRead
from backend.session.service import SessionError, SessionManager, read_record, read_with_status, visible_session_record
from backend.user.models import ROLES, User

router = APIRouter(prefix="/api/sessions", tags=["sessions"])
anyone = require_role(*ROLES)
carers = require_role("admin", "therapist")

# Viewers get at most this many samples per second: a 10 s chart needs no more,
# and ten viewers of a 1 kHz loop must not cost the web process its CPU.
MAX_VIEWER_RATE_HZ = 125.0
SEND_INTERVAL_S = 0.04
# How often a session's viewers look for new samples (one look for all of them), and at
# most how often they are woken for them: the worker's batches come every 40 ms.
FANOUT_POLL_S = 0.01
FANOUT_MIN_WAKE_S = 0.02
STATUS_INTERVAL_S = 1.0
# The 10 s backlog a new viewer gets goes out in pieces this size.
MAX_SAMPLES_PER_MESSAGE = 200


def _manager(request: Request) -> SessionManager:
    return request.app.state.sessions


def _visible_record(db: DbSession, user: User, session_id: str, *, treat: bool = False) -> SessionRecord:
    try:
        return visible_session_record(db, user=user, session_id=session_id, treat=treat)
    except PatientNotFound as exc:
        raise HTTPException(404, f"unknown session {session_id!r}") from exc


def _read(request: Request, row: SessionRecord) -> SessionRead:
    live = _manager(request).live(session_id=row.id)
    return live.read() if live is not None else read_record(row)


LIVE_STATES = ("starting", "running")


async def _until_ended(db: DbSession, row: SessionRecord, timeout_s: float = 3.0) -> None:
    """Wait (a little) until the backend running the session has written its end."""
    deadline = asyncio.get_running_loop().time() + timeout_s
    while asyncio.get_running_loop().time() < deadline:
        await run_in_threadpool(db.refresh, row)
        if row.state not in LIVE_STATES:
            return
        await asyncio.sleep(0.1)


def _call(fn, **kwargs):
    try:
        return fn(**kwargs)
    except SessionError as exc:
        raise HTTPException(exc.status, exc.message) from exc


@router.post("", status_code=201, response_model=SessionRead, responses={404: {}, 409: {}, 503: {}, 507: {}})
async def create_session(spec: SessionCreate, request: Request, db: DbSession = Depends(get_db), user: User = Depends(carers)) -> SessionRead:
    """Start a controller session for a patient on a device."""
    try:
        patient = visible_patient(db, user=user, patient_id=spec.patient_id, treat=True)
    except PatientNotFound as exc:
        raise HTTPException(404, "unknown patient") from exc
    # Querying the device and starting the worker block for a while: off the event loop.
    leg = await run_in_threadpool(latest_leg, db, patient_id=patient.id)  # the identified leg, if any
    session = await run_in_threadpool(
        _call, _manager(request).create, spec=spec, therapist_id=user.id, patient_limits=patient.limits, patient_leg=leg
    )
    record(db, action="session.start", actor=user, target_type="session", target_id=session.id, patient_id=patient.id, ip=client_ip(request))
    return session.read()


@router.get("", response_model=list[SessionRead])
def list_sessions(request: Request, state: str | None = None, db: DbSession = Depends(get_db), user: User = Depends(anyone)) -> list[SessionRead]:
    """Sessions of the patients the user may see, newest first (at most 200)."""
    statement = select(SessionRecord).order_by(SessionRecord.started_at.desc()).limit(200)
    if user.role != "admin":
        kind = "therapist" if user.role == "therapist" else "viewer"
        statement = statement.join(PatientAssignment, PatientAssignment.patient_id == SessionRecord.patient_id).where(
            PatientAssignment.user_id == user.id, PatientAssignment.kind == kind
        )
    reads = [_read(request, row) for row in db.scalars(statement)]
    return [r for r in reads if state is None or r.state == state]


@router.get("/{session_id}", response_model=SessionRead, responses={404: {}})
def get_session(session_id: str, request: Request, db: DbSession = Depends(get_db), user: User = Depends(anyone)) -> SessionRead:
    return _read(request, _visible_record(db, user, session_id))


@router.patch("/{session_id}/gains", response_model=SessionRead, responses={404: {}, 409: {}, 422: {}})
async def change_gains(
    session_id: str, gains: GainsChange, request: Request, db: DbSession = Depends(get_db), user: User = Depends(carers)
):
    """Change a running session's gains, checked like those it started with.

    The pneumatic rig takes its admittance gains (refused outside the robust
    stable region); the knee exoskeleton ``assist_scale`` and/or ``delta``
    (refused outside eq. 36's feasible set of a band). A refusal whose kind
    knows the nearest feasible setting answers it beside the 422's detail, as
    ``nearest_feasible``.

    A session that another backend of the mesh runs (its row says live) gets
    the change through its worker's ``control`` queryable, and the backend
    running it checks it as it would its own
    (:meth:`~backend.session.service.SessionManager.change_gains_remote`): the
    same refusals, 503 if no backend answers. This backend audits it.
    """
    row = _visible_record(db, user, session_id, treat=True)
    manager = _manager(request)
    try:
        if manager.live(session_id=session_id) is not None:
            read = (await run_in_threadpool(manager.change_gains, session_id=session_id, gains=gains)).read()
        elif row.state in LIVE_STATES:  # run by another backend of the mesh: checked there
            answer = await run_in_threadpool(manager.change_gains_remote, session_id=session_id,
                                             gains=gains.model_dump(exclude_none=True))
            await run_in_threadpool(db.refresh, row)  # the running backend wrote the new gains before it answered
            read = read_with_status(row, answer)
        else:
            raise SessionError(409, f"session is {row.state}, not running")
    except SessionError as exc:
        nearest = getattr(exc, "nearest", None)
        if exc.status == 422 and nearest is not None:
            body = {"detail": [{"loc": [], "msg": exc.message, "type": "value_error"}], "nearest_feasible": nearest}
            return JSONResponse(body, status_code=422)
        raise HTTPException(exc.status, exc.message) from exc
    record(db, action="session.gains.update", actor=user, target_type="session", target_id=session_id, patient_id=row.patient_id, ip=client_ip(request))
    return read


@router.post("/{session_id}/stop", response_model=SessionRead, responses={404: {}})
@urgent
async def stop_session(session_id: str, request: Request, db: DbSession = Depends(get_db), user: User = Depends(carers)) -> SessionRead:
    row = _visible_record(db, user, session_id, treat=True)
    if _manager(request).live(session_id=session_id) is not None:
        await run_in_threadpool(_call, _manager(request).stop, session_id=session_id)
    elif row.state in LIVE_STATES:  # run by another backend of the mesh
        await run_in_threadpool(_call, _manager(request).control_remote, session_id=session_id, request={"type": "stop"})
        await _until_ended(db, row)
    record(db, action="session.stop", actor=user, target_type="session", target_id=session_id, patient_id=row.patient_id, ip=client_ip(request))
    db.refresh(row)
    return _read(request, row)


@router.post("/{session_id}/estop", response_model=SessionRead, responses={404: {}})
@urgent
async def estop_session(session_id: str, request: Request, db: DbSession = Depends(get_db), user: User = Depends(anyone)) -> SessionRead:
    row = _visible_record(db, user, session_id)
    if _manager(request).live(session_id=session_id) is not None:
        await run_in_threadpool(_call, _manager(request).stop, session_id=session_id, estop=True)
    elif row.state in LIVE_STATES:  # run by another backend of the mesh: its worker latches the device
        await run_in_threadpool(_call, _manager(request).control_remote, session_id=session_id, request={"type": "estop"})
        await _until_ended(db, row)
    record(db, action="session.estop", actor=user, target_type="session", target_id=session_id, patient_id=row.patient_id, ip=client_ip(request))
    db.refresh(row)
    return _read(request, row)


@router.websocket("/{session_id}/stream")
async def stream_session(websocket: WebSocket, session_id: str) -> None:
    """Telemetry batches every 40 ms and a session status at least once a second.

    From this backend's own worker when it runs the session; else, when the
    records say another backend of the mesh runs it, relayed from that
    session's Zenoh keys (:mod:`backend.session.remote_stream`). Either way the
    user must be one who may see the session's patient, and each stream opened
    on a live session leaves a ``session.watch`` audit entry.
    """
    user = await run_in_threadpool(user_from_websocket, websocket)
    if user is None:
        await websocket.close(code=4401, reason="not logged in")
        return
    def check() -> tuple[bool, SessionRead | None]:
        # Off the event loop: the access check and the audit insert are database round trips.
        with websocket.app.state.db.session() as db:
            row = db.get(SessionRecord, session_id)
            if row is None:
                return False, None
            try:
                visible_patient(db, user=user, patient_id=row.patient_id)
            except PatientNotFound:
                return False, None
            if row.state not in LIVE_STATES:
                return True, None
            # Watching is seeing the patient's data: audited like a review, once per stream.
            record(db, action="session.watch", actor=user, target_type="session", target_id=session_id,
                   patient_id=row.patient_id, ip=client_ip(websocket))
            return True, read_record(row)  # the session as its row says, for a session run elsewhere

    allowed, base = await run_in_threadpool(check)
    manager: SessionManager = websocket.app.state.sessions
    session = manager.live(session_id=session_id) if allowed else None
    if session is not None:
        await _stream_local(websocket, session)
        return
    relay = None
    if base is not None:  # run by another backend of the mesh
        relays = remote_sessions(websocket.app)
        relay = await run_in_threadpool(relays.acquire, session_id=session_id)
    if relay is None:
        await websocket.close(code=4404, reason="no such live session")
        return
    try:
        await _stream_remote(websocket, relay, base)
    finally:
        relays.release(relay)


class _Fanout:
    """The viewers of one telemetry buffer: woken together when samples arrive, each batch encoded once.

    Each viewer used to sleep :data:`SEND_INTERVAL_S` after its own send and
    encode its own copy of the same samples. With 50 viewers on one event loop
    the work and the queueing stretched each viewer's round to about 50 ms (20
    updates/s, against 24 with one viewer), and the JSON encoding was most of
    the web process's CPU (bench/viewers_mesh.py). Here one task per buffer
    looks at its sample count every :data:`FANOUT_POLL_S` and wakes every
    viewer of it when the count changed (or :data:`SEND_INTERVAL_S` passed
    without samples, so a viewer still sees the session's state and end); the
    batches come from the worker every 40 ms, so a viewer gets one update per
    batch. Viewers that ask for the same rows get the same encoded messages,
    and so for the knee's EMG (:meth:`emg_since`). The session's status goes to
    every viewer at the same wake once a :data:`STATUS_INTERVAL_S`
    (:attr:`status_round`), so that it too is encoded once for all of them.
    """

    _by_buffer: dict[int, _Fanout] = {}
    # Encoded reads kept for the other viewers of the same rows: the latest few.
    CACHE_READS = 8

    def __init__(self, buffer):
        self.buffer = buffer
        self.loop = asyncio.get_running_loop()
        self.viewers = 0
        self._event = asyncio.Event()
        self._texts: dict[tuple, list[str]] = {}
        self._emg_texts: dict[tuple, str] = {}
        self._status_texts: dict[tuple, str] = {}
        #: Counts the status rounds: a viewer sends the status when it changes (and on a state change).
        self.status_round = 0
        # The count now, not when the task first runs: samples in between wake the viewers too.
        self._task = self.loop.create_task(self._watch(buffer.total, self.loop.time()))

    @classmethod
    def acquire(cls, buffer) -> _Fanout:
        """The fan-out of ``buffer`` for one more viewer (on the running event loop); give it back with :meth:`release`."""
        fanout = cls._by_buffer.get(id(buffer))
        if fanout is None or fanout.buffer is not buffer or fanout.loop is not asyncio.get_running_loop():
            fanout = cls._by_buffer[id(buffer)] = cls(buffer)
        fanout.viewers += 1
        return fanout

    def release(self) -> None:
        """One viewer left; the last one stops the watch."""
        self.viewers -= 1
        if self.viewers <= 0:
            self._task.cancel()
            if self._by_buffer.get(id(self.buffer)) is self:
                del self._by_buffer[id(self.buffer)]

    async def _watch(self, last_total: int, last_wake: float) -> None:
        last_round = last_wake
        while True:
            await asyncio.sleep(FANOUT_POLL_S)
            now, total = self.loop.time(), self.buffer.total
            # New samples, but no more than one wake per FANOUT_MIN_WAKE_S, else at least one per SEND_INTERVAL_S.
            if (total != last_total and now - last_wake >= FANOUT_MIN_WAKE_S) or now - last_wake >= SEND_INTERVAL_S:
                last_total, last_wake = total, now
                if now - last_round >= STATUS_INTERVAL_S:
                    last_round = now
                    self.status_round += 1
                event, self._event = self._event, asyncio.Event()
                event.set()

    async def wait(self) -> None:
        """Until the next wake: new samples, or :data:`SEND_INTERVAL_S` since the last wake."""
        await self._event.wait()

    async def send_since(self, websocket: WebSocket, cursor: int, every: int) -> int:
        """Send ``websocket`` the telemetry messages of the rows from ``cursor`` on (one in ``every``); the next cursor."""
        rows, next_cursor = self.buffer.since(cursor, every)
        if not len(rows):
            return next_cursor
        # (cursor, next cursor, step, count) names the rows exactly; a row's values never change once written.
        key = (cursor, next_cursor, every, len(rows))
        texts = self._texts.get(key)
        if texts is None:
            texts = [json.dumps({"type": "telemetry", "samples": self.buffer.columns(rows[i : i + MAX_SAMPLES_PER_MESSAGE])})
                     for i in range(0, len(rows), MAX_SAMPLES_PER_MESSAGE)]
            if len(texts) == 1:  # a new viewer's 10 s backlog is its own: not kept
                _remember(self._texts, key, texts, self.CACHE_READS)
        for text in texts:
            await websocket.send_text(text)
            if len(texts) > 1:
                await asyncio.sleep(0)  # a backlog's pieces: let the other viewers in between
        return next_cursor

    def emg_since(self, emg, cursors: tuple[int, int]) -> tuple[str | None, tuple[int, int]]:
        """The encoded EMG message of what ``emg`` (an :class:`backend.emg.live.EmgRelay`) holds
        since ``cursors`` (None: nothing new), and the next cursors.

        Viewers at the same cursors share one encoding: the rows are the same, and
        the message's counters (frames, gaps) those of the first viewer's moment.
        """
        raw_rows, env_rows, next_cursors = emg.rows_since(cursors)
        key = (cursors, next_cursors)
        text = self._emg_texts.get(key)
        if text is None:
            message = emg.message(raw_rows, env_rows)
            if message is None:
                return None, next_cursors
            text = _remember(self._emg_texts, key, json.dumps(message), self.CACHE_READS)
        return text, next_cursors

    def status_text(self, session, state) -> str:
        """The encoded ``session`` message of this status round and ``state``, shared by the viewers."""
        key = (self.status_round, state)
        text = self._status_texts.get(key)
        if text is None:
            message = {"type": "session", "session": session.read().model_dump(mode="json")}
            text = _remember(self._status_texts, key, json.dumps(message), self.CACHE_READS)
        return text


def _remember(cache: dict, key, value, keep: int):
    """Put ``value`` in ``cache`` under ``key``, keeping only the ``keep`` newest; returns ``value``."""
    cache[key] = value
    while len(cache) > keep:
        del cache[next(iter(cache))]
    return value


async def _stream_local(websocket: WebSocket, session) -> None:
    """The stream of a session this backend runs, from its worker's telemetry buffer."""
    await websocket.accept()
    runner = session.runner
    buffer = runner.telemetry
    every = max(1, round(1.0 / (runner.period_s * MAX_VIEWER_RATE_HZ)))
    cursor = max(0, buffer.total - int(10.0 / runner.period_s))  # start with the last 10 s
    last_state = None
    emg = getattr(runner, "emg", None)  # the knee exoskeleton's live EMG
    emg_cursors = emg.cursors() if emg is not None else None
    fanout = _Fanout.acquire(buffer)
    status_round = None
    try:
        while True:
            finished = runner.state.finished  # read first, so the last samples still go out
            cursor = await fanout.send_since(websocket, cursor, every)
            if emg is not None:
                text, emg_cursors = fanout.emg_since(emg, emg_cursors)
                if text is not None:
                    await websocket.send_text(text)
            state = runner.state
            if finished or state != last_state or fanout.status_round != status_round:
                last_state, status_round = state, fanout.status_round
                # The last status of a finished session is this viewer's own read: it has the final figures.
                await websocket.send_text(json.dumps({"type": "session", "session": session.read().model_dump(mode="json")})
                                          if finished else fanout.status_text(session, state))
            if finished:
                await websocket.close()
                return
            await fanout.wait()
    except (WebSocketDisconnect, RuntimeError):
        return
    finally:
        fanout.release()


# After a remote session's end: its worker's last telemetry batch follows the end by
# up to one publish interval (40 ms), and the Zenoh mesh adds its latency.
REMOTE_LAST_SAMPLES_S = 0.25
# After a remote session's gain change its row is read again for this long [s], once a
# status: the running backend writes the new settings beside its worker's event, not before.
REMOTE_SETTINGS_REREAD_S = 3.0


async def _stream_remote(websocket: WebSocket, relay: RemoteSession, base: SessionRead) -> None:
    """The stream of a session another backend runs, from the relay of its Zenoh keys.

    The same messages as :func:`_stream_local` (no EMG: a device's data stay in
    its site). At the end the last ``session`` message is the row the running
    backend wrote, once it is there (the live page reads the same row after the
    stream closes); if the running backend stops answering, the stream closes
    with 1011.
    """
    await websocket.accept()
    buffer = relay.telemetry
    every = max(1, round(1.0 / (relay.period_s * MAX_VIEWER_RATE_HZ)))
    cursor = max(0, buffer.total - int(10.0 / relay.period_s))  # what the relay holds of the last 10 s
    loop = asyncio.get_running_loop()
    last_status = 0.0
    last_state = None
    seen_changes, reread_until = 0, -1.0  # a change counted before this stream began: read the row again too
    fanout = _Fanout.acquire(buffer)
    try:
        while True:
            finished = relay.finished
            if finished:
                await asyncio.sleep(REMOTE_LAST_SAMPLES_S)
            cursor = await fanout.send_since(websocket, cursor, every)
            if relay.lost:
                await websocket.close(code=1011, reason="the backend running the session does not answer")
                return
            now = loop.time()
            if finished:
                final = await _ended_read(websocket, base.id)
                read = final if final is not None else relay.read(base)
                await websocket.send_text(json.dumps({"type": "session", "session": read.model_dump(mode="json")}))
                await websocket.close()
                return
            if relay.gain_changes != seen_changes:  # new settings: show them at once
                seen_changes, reread_until, last_status = relay.gain_changes, now + REMOTE_SETTINGS_REREAD_S, 0.0
            if relay.state != last_state or now - last_status >= STATUS_INTERVAL_S:
                last_state, last_status = relay.state, now
                if now < reread_until:
                    base = await _live_row(websocket, base)
                await websocket.send_text(json.dumps({"type": "session", "session": relay.read(base).model_dump(mode="json")}))
            await fanout.wait()
    except (WebSocketDisconnect, RuntimeError):
        return
    finally:
        fanout.release()


async def _live_row(websocket: WebSocket, base: SessionRead) -> SessionRead:
    """The session's row as it is now (its settings), or ``base`` if it is gone."""

    def read() -> SessionRead:
        with websocket.app.state.db.session() as db:
            row = db.get(SessionRecord, base.id)
            return read_record(row) if row is not None else base

    return await run_in_threadpool(read)


async def _ended_read(websocket: WebSocket, session_id: str, timeout_s: float = 3.0) -> SessionRead | None:
    """The session's row once the backend that ran it has written its end (None if not within ``timeout_s``)."""

    def ended() -> SessionRead | None:
        with websocket.app.state.db.session() as db:
            row = db.get(SessionRecord, session_id)
            return read_record(row) if row is not None and row.state not in LIVE_STATES else None

    deadline = asyncio.get_running_loop().time() + timeout_s
    while True:
        read = await run_in_threadpool(ended)
        if read is not None or asyncio.get_running_loop().time() >= deadline:
            return read
        await asyncio.sleep(0.1)
