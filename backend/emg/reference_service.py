"""A patient's EMG reference contraction (MVC) on the knee exoskeleton: the trial, its row, its use.

The trial is a session of its own on the device (mode ``emg-reference``,
:meth:`backend.session.service.SessionManager.create_emg_reference`): the
exoskeleton holds the knee at :data:`HOLD_DEG` of flexion with the passive
law while the patient, after :data:`PROTOCOL`'s rest, pushes into extension
as hard as they can for its hold, then rests again (:data:`DURATION_S` in
all). It is recorded, stoppable and e-stoppable like every session.
:func:`supervise` follows it from the web process (progress with the cue:
rest, contract, relax), ends it once the protocol is over, then computes the
per-muscle MVC amplitude from the recording in the compute pool
(:func:`reference_job`, :func:`backend.emg.mvc.mvc_levels` on the reviews'
pipeline) and completes the row: ``done`` with ``mvc_V`` and ``mvc_rms_V``,
or ``failed`` with the reason (a stopped, e-stopped or faulted trial, or one
without a clear contraction, stores no reference).

The contracting patient. A real patient contracts because the therapist
says so when the card shows "contract"; the simulated one is told through the
node's ``config`` queryable (:func:`ask_to_contract`: ``{"patient":
"contract", "onset_s", "hold_s"}``, confirmed by the node before any motion,
spent by that one session). A device whose info offers no such hint gets none
and the row says so (``contraction.asked`` false).

Which reference a session uses (:func:`reference_for_session`): the patient's
newest ``done`` reference that was finished before the session started. Not
simply the newest: a reference recorded later (a new visit, electrodes placed
anew) says nothing about an earlier session's electrodes, and a session's
stored summary must not change meaning when a new reference is recorded.
Sessions started before the patient's first reference stay in volts.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from datetime import datetime, timedelta

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.emg.models import EmgReference
from backend.timeutil import as_utc, utcnow

__all__ = [
    "HOLD_DEG",
    "PROTOCOL",
    "DURATION_S",
    "COMPLETE_REASON",
    "ReferenceRunError",
    "ReferenceProgress",
    "progress_of",
    "stage_at",
    "ask_to_contract",
    "reference_job",
    "start",
    "finish",
    "history",
    "current",
    "as_reference",
    "reference_for_session",
    "mark_stale",
    "supervise",
]

log = logging.getLogger(__name__)

#: Knee flexion the exoskeleton holds during the trial [deg]. Quadriceps MVCs are
#: taken at 60-90 deg; near the top leaves room for the knee to give way towards
#: extension against the SEA's compliant hold without leaving the patient's range.
HOLD_DEG = 80.0
#: The simulated patient's (and the card's cue) timing, from the first command [s]:
#: rest while the hold ramps in (2 s) and settles, push for ``hold_s`` (0.5 s ramps
#: included: a 500 ms window fits inside with room), then rest.
PROTOCOL = {"onset_s": 3.0, "hold_s": 4.0, "ramp_s": 0.5}
#: The whole trial: the protocol and 1 s of rest after it [s].
DURATION_S = PROTOCOL["onset_s"] + PROTOCOL["hold_s"] + 1.0
#: The stop reason of a trial that ran to its end (the only one that gets a reference).
COMPLETE_REASON = "EMG reference trial complete"
#: A row still "running" this long after its trial should have ended lost its backend.
STALE_AFTER_S = DURATION_S + 300.0
CONTRACT_TIMEOUT_S = 2.0
#: Longest the trial may take beyond its duration (slow start, late telemetry).
TELEMETRY_GRACE_S = 15.0
NO_PROGRESS_REASON = "EMG reference: the session's telemetry stopped progressing"
SUPERVISION_ENDED_REASON = "EMG reference: its supervision ended before the session did"
POLL_INTERVAL_S = 0.1


class ReferenceRunError(ValueError):
    """A trial that cannot start or gives no reference (plain, so it survives the compute pool)."""


def stage_at(t_s: float, protocol: dict = PROTOCOL) -> str:
    """The cue at ``t_s`` of the trial: ``"rest"``, ``"contract"`` or ``"relax"``.

    Examples
    --------
    >>> [stage_at(t) for t in (1.0, 4.0, 7.5)]
    ['rest', 'contract', 'relax']
    """
    onset = protocol["onset_s"]
    if t_s < onset:
        return "rest"
    return "contract" if t_s < onset + protocol["hold_s"] else "relax"


class ReferenceProgress:
    """Progress of the running trials of this web process (volatile on purpose), by reference id.

    Examples
    --------
    >>> p = ReferenceProgress()
    >>> p.start(2, session_id="s")
    >>> p.update(2, t_s=4.0); p.get(2)["stage"], p.get(2)["fraction"]
    ('contract', 0.5)
    >>> p.computing(2); p.get(2)["stage"]
    'computing'
    >>> p.finish(2); p.get(2) is None
    True
    """

    def __init__(self):
        self._rows: dict[int, dict] = {}
        self._lock = threading.Lock()

    def start(self, reference_id: int, *, session_id: str) -> None:
        with self._lock:
            self._rows[reference_id] = {"stage": "rest", "t_s": 0.0, "fraction": 0.0, "duration_s": DURATION_S,
                                        "session_id": session_id, **PROTOCOL}

    def update(self, reference_id: int, *, t_s: float) -> None:
        with self._lock:
            row = self._rows.get(reference_id)
            if row is not None and row["stage"] != "computing":
                row["t_s"] = float(t_s)
                row["fraction"] = min(1.0, max(0.0, float(t_s) / DURATION_S))
                row["stage"] = stage_at(float(t_s))

    def computing(self, reference_id: int) -> None:
        with self._lock:
            row = self._rows.get(reference_id)
            if row is not None:
                row["stage"], row["fraction"] = "computing", 1.0

    def get(self, reference_id: int) -> dict | None:
        with self._lock:
            row = self._rows.get(reference_id)
            return dict(row) if row is not None else None

    def snapshot(self) -> dict[int, dict]:
        with self._lock:
            return {i: dict(row) for i, row in self._rows.items()}

    def finish(self, reference_id: int) -> None:
        with self._lock:
            self._rows.pop(reference_id, None)


def progress_of(app) -> ReferenceProgress:
    """The app's progress registry (created on first use)."""
    registry = getattr(app.state, "emg_reference_progress", None)
    if registry is None:
        registry = app.state.emg_reference_progress = ReferenceProgress()
    return registry


def ask_to_contract(zenoh_session, *, site: str, device_id: str, info: dict, timeout_s: float = CONTRACT_TIMEOUT_S) -> dict:
    """Tell a simulated knee exoskeleton its wearer is to contract through the next session.

    Returns
    -------
    dict
        ``{"asked": True, "confirmed": True, "device": {...}}`` when the node
        applied it; ``{"asked": False, ...}`` for a device that takes no hint
        (a real one: the therapist gives the cue).

    Raises
    ------
    ReferenceRunError
        The device offers the hint but did not confirm it: no motion then.
    """
    from backend.device.service import DeviceConfigError, configure_device

    if "contract" not in (info.get("config") or {}).get("patient", []):
        return {"asked": False, "how": "the device takes no hint: the therapist gives the cue"}
    try:
        applied = configure_device(zenoh_session, site=site, device_id=device_id,
                                   request={"patient": "contract", **PROTOCOL}, what="the contraction hint", timeout_s=timeout_s)
    except DeviceConfigError as exc:
        raise ReferenceRunError(f"{exc}; nothing moved") from None
    return {"asked": True, "confirmed": True, "device": applied}


def reference_job(recording_path: str) -> dict:
    """Read the trial's recording and compute each muscle's MVC amplitude (in a compute worker).

    The EMG is the reviews' (:func:`backend.emg.views.load_emg`: zero-phase
    pipeline per contiguous stretch), over the state frames' span, each
    stretch's first :data:`~backend.emg.views.SETTLE_S` left out.

    Returns
    -------
    dict
        :meth:`backend.emg.mvc.MvcLevels.as_dict` plus ``fs_hz`` and ``gaps``.

    Raises
    ------
    ReferenceRunError
        An unreadable recording, no EMG, or a trial :func:`~backend.emg.mvc.mvc_levels` refuses.
    """
    from backend.emg.mvc import MvcError, mvc_levels
    from backend.emg.views import SETTLE_S, _emg, _JobError

    try:
        data = _emg(recording_path)
    except _JobError as exc:
        raise ReferenceRunError(f"no reference: {exc.args[-1]}") from None
    fs = data["fs_hz"]
    end = data["duration_s"]
    stretches = []
    for s in data["stretches"]:
        out = s["processed"]
        if out is None:
            continue
        keep = (s["t_s"] >= 0.0) & (s["t_s"] <= end)
        keep[: int(SETTLE_S * fs)] = False
        if keep.any():
            stretches.append((s["t_s"][keep], out.filtered[:, keep], out.envelope[:, keep]))
    try:
        levels = mvc_levels(stretches, fs, names=data["channels"])
    except MvcError as exc:
        raise ReferenceRunError(f"no reference: {exc}") from None
    return {**levels.as_dict(), "fs_hz": float(fs), "gaps": int(data["gaps"])}


# -- rows ---------------------------------------------------------------------------------------
def start(db: Session, *, patient_id: int, user_id: int, device_id: str, session_id: str,
          contraction: dict | None) -> EmgReference:
    """Write the ``running`` row (committed by the caller with its audit entry)."""
    row = EmgReference(patient_id=patient_id, created_by=user_id, device_id=device_id, session_id=session_id,
                       status="running", result={"protocol": dict(PROTOCOL), "hold_deg": HOLD_DEG,
                                                 "contraction": contraction})
    db.add(row)
    db.flush()
    return row


def finish(db: Session, *, reference_id: int, levels: dict | None = None, error: str | None = None) -> None:
    """Complete a row: ``done`` with the levels of :func:`reference_job`, or ``failed`` with the reason."""
    row = db.get(EmgReference, reference_id)
    if row is None:
        return
    row.finished_at = utcnow()
    result = dict(row.result or {})
    if error or levels is None:
        row.status, row.error, row.mvc_V, row.mvc_rms_V = "failed", (error or "no reference")[:500], None, None
    else:
        row.status, row.error = "done", None
        row.mvc_V, row.mvc_rms_V = dict(levels["mvc_V"]), dict(levels["mvc_rms_V"])
        result.update({k: v for k, v in levels.items() if k not in ("mvc_V", "mvc_rms_V")})
    row.result = result
    db.commit()


def history(db: Session, *, patient_id: int) -> list[EmgReference]:
    """The patient's trials, newest first."""
    return list(db.scalars(select(EmgReference).where(EmgReference.patient_id == patient_id)
                           .order_by(EmgReference.created_at.desc(), EmgReference.id.desc())))


def _done(patient_id: int):
    return (select(EmgReference)
            .where(EmgReference.patient_id == patient_id, EmgReference.status == "done")
            .order_by(EmgReference.finished_at.desc(), EmgReference.id.desc()))


def current(db: Session, *, patient_id: int) -> EmgReference | None:
    """The patient's newest done reference (what the next session will be normalised by)."""
    return db.scalars(_done(patient_id).limit(1)).first()


def as_reference(row: EmgReference) -> dict:
    """What the reviews and the clinical summary take of a done row (JSON-ready, picklable)."""
    return {
        "id": row.id,
        "recorded_at": as_utc(row.finished_at).isoformat() if row.finished_at else None,
        "session_id": row.session_id,
        "window_s": (row.result or {}).get("window_s"),
        "mvc_V": dict(row.mvc_V or {}),
        "mvc_rms_V": dict(row.mvc_rms_V or {}),
    }


def reference_for_session(db: Session, *, patient_id: int, started_at: datetime, session_id: str | None = None) -> dict | None:
    """:func:`as_reference` of the newest done reference finished before ``started_at``, or None.

    ``session_id``: the session asking; a trial is never normalised by its own reference.
    """
    query = _done(patient_id).where(EmgReference.finished_at <= as_utc(started_at))
    if session_id is not None:
        query = query.where((EmgReference.session_id.is_(None)) | (EmgReference.session_id != session_id))
    row = db.scalars(query.limit(1)).first()
    return as_reference(row) if row is not None else None


def mark_stale(db: Session, *, running_here: set[int], patient_id: int) -> int:
    """Rows left ``running`` by a backend that stopped mid-trial become ``failed`` (when read)."""
    cutoff = utcnow() - timedelta(seconds=STALE_AFTER_S)
    rows = [r for r in db.scalars(select(EmgReference).where(EmgReference.patient_id == patient_id,
                                                             EmgReference.status == "running"))
            if r.id not in running_here and as_utc(r.created_at) < cutoff]
    for row in rows:
        row.status, row.error, row.finished_at = "failed", "interrupted: the backend stopped during the trial", utcnow()
    if rows:
        db.commit()
    return len(rows)


# -- supervision ----------------------------------------------------------------------------------
def _latest_t_s(session) -> float:
    buffer = session.runner.telemetry
    rows, _ = buffer.since(max(0, buffer.total - 1))
    return float(rows[-1, 0]) if len(rows) else 0.0


async def supervise(*, reference_id: int, session, pool, db_factory, progress: ReferenceProgress,
                    duration_s: float = DURATION_S) -> None:
    """Follow a trial to its end, then compute (or fail) and store its reference.

    The trial ends normally when the loop's time passes ``duration_s``: the
    session is then stopped with :data:`COMPLETE_REASON`. Any other end
    (stopped by a user, e-stop, a fault, a lost link) fails the reference with
    the session's reason.
    """
    runner = session.runner
    levels = None
    # The loop's own time comes with its telemetry; should that stop coming, the wall
    # clock ends the trial (as a failure) rather than leave the exoskeleton holding the knee.
    give_up = time.monotonic() + duration_s + TELEMETRY_GRACE_S
    try:
        try:
            while not runner.state.finished:
                t_s = _latest_t_s(session)
                progress.update(reference_id, t_s=t_s)
                if t_s >= duration_s:
                    runner.request_stop(COMPLETE_REASON)
                    break
                if time.monotonic() > give_up:
                    runner.request_stop(NO_PROGRESS_REASON)
                    break
                await asyncio.sleep(POLL_INTERVAL_S)
            # After the join the recorder has closed the file.
            await asyncio.to_thread(runner.join, 20.0)
            state, reason = runner.state.value, runner.stop_reason
            if state == "stopped" and reason == COMPLETE_REASON:
                progress.computing(reference_id)
                levels = await pool.run(reference_job, str(session.recording_path))
                error = None
            else:
                error = f"the trial did not complete: session {state}" + (f" ({reason})" if reason else "")
        except ReferenceRunError as exc:
            error = str(exc)
        except Exception as exc:  # whatever went wrong, the row must end, and say so
            log.exception("EMG reference %s failed", reference_id)
            error = f"the EMG reference failed ({type(exc).__name__})"
    finally:
        if not runner.state.finished:
            runner.request_stop(SUPERVISION_ENDED_REASON)

    def store() -> None:
        with db_factory.session() as db:
            finish(db, reference_id=reference_id, levels=levels, error=error)

    try:
        await asyncio.to_thread(store)
    finally:
        progress.finish(reference_id)
