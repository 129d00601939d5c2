"""Clinical summaries of session rows: computed in the compute pool, stored on the row.

A session's summary is computed once its session ends (:func:`store_summary`,
called by the session manager after the recorder has closed the file) and kept
in ``sessions.clinical_summary`` (migration 0004), so a patient's progress is
read from the rows, never from every recording again. Rows without one (ended
before this existed, or whose end-of-session computation did not happen: a
backend stopped meanwhile) get it computed and stored on first read; so do
rows whose stored summary is of an older :data:`~backend.review.clinical.SUMMARY_VERSION`.
A running session's summary is computed from the file so far and not stored.
"""

from __future__ import annotations

import logging
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session as DbSession

from backend.compute import JobError
from backend.session.models import SessionRecord

__all__ = [
    "ENDED_STATES",
    "SUMMARY_TIMEOUT_S",
    "clinical_job",
    "job_args",
    "stored_summary",
    "save_summary",
    "store_summary",
    "ended_sessions",
    "progress_item",
]

log = logging.getLogger(__name__)

#: The states of a session that has ended (its recording is closed).
ENDED_STATES = ("stopped", "estopped", "faulted")
#: How long the end-of-session summary waits for the compute pool (a long session's EMG takes seconds).
SUMMARY_TIMEOUT_S = 300.0


def clinical_job(path: str, mode: str | None, live_stats: dict | None, innate_fit: dict | None,
                 emg_reference: dict | None = None) -> dict:
    """The clinical summary of the recording at ``path``, in a compute worker.

    ``emg_reference``: the patient's reference contraction for the session
    (:func:`backend.emg.reference_service.reference_for_session`), whose MVC
    levels put the EMG in %MVC beside volts.

    Raises
    ------
    JobError
        404 without a recording file, 409 for a file that is not (yet) a
        readable recording.
    """
    from backend.recording.reader import RecordingError, open_recording
    from backend.review.clinical import clinical_summary

    if not path or not Path(path).is_file():
        raise JobError(404, "this session has no recording")
    try:
        recording = open_recording(path)
        recording.summary()
    except RecordingError as exc:
        raise JobError(409, f"the recording cannot be read: {exc}") from None
    emg = emg_unavailable = None
    if recording.device_kind == "knee_exo" or recording.summary()["emg_frames"]:
        from backend.emg.views import summary_job

        try:
            emg = summary_job(path)
        except Exception as exc:  # noqa: BLE001 - no EMG, too short, unreadable: the rest of the summary stands
            emg_unavailable = str(exc.args[-1]) if exc.args else type(exc).__name__
    try:
        return clinical_summary(recording, mode=mode, emg=emg, emg_unavailable=emg_unavailable, innate_fit=innate_fit,
                                live_stats=live_stats, emg_reference=emg_reference)
    except RecordingError as exc:
        raise JobError(409, f"the recording cannot be read: {exc}") from None


def job_args(db: DbSession, row: SessionRecord) -> tuple:
    """The picklable arguments of :func:`clinical_job` for a session row."""
    innate_fit = None
    calibration_id = (row.gains or {}).get("calibration_id") if row.device_kind == "cable" else None
    if calibration_id is not None:
        from backend.calibration.models import CableCalibration

        calibration = db.get(CableCalibration, calibration_id)
        innate_fit = calibration.fit if calibration is not None else None
    emg_reference = None
    if row.device_kind == "knee_exo":
        from backend.emg.reference_service import reference_for_session

        emg_reference = reference_for_session(db, patient_id=row.patient_id, started_at=row.started_at, session_id=row.id)
    return (row.recording_path or "", row.mode, row.stats, innate_fit, emg_reference)


def stored_summary(row: SessionRecord) -> dict | None:
    """The row's stored summary if it is of the current version, else None."""
    from backend.review.clinical import SUMMARY_VERSION

    summary = row.clinical_summary
    if isinstance(summary, dict) and summary.get("version") == SUMMARY_VERSION:
        return summary
    return None


def save_summary(db: DbSession, row: SessionRecord, summary: dict) -> None:
    """Keep ``summary`` on an ended session's row (a running session's changes yet: not kept)."""
    if row.state in ENDED_STATES:
        row.clinical_summary = summary
        db.commit()


def store_summary(*, database, compute, session_id: str) -> dict | None:
    """Compute an ended session's summary and store it on its row (at the end of a session).

    Runs in the caller's thread, the computation in ``compute`` (a
    :class:`~backend.compute.ComputePool`; None: here).

    Returns
    -------
    dict or None
        The summary, or None when the session has no readable recording.
    """
    with database.session() as db:
        row = db.get(SessionRecord, session_id)
        if row is None or row.state not in ENDED_STATES:
            return None
        args = job_args(db, row)
    try:
        summary = compute.call(clinical_job, *args, timeout_s=SUMMARY_TIMEOUT_S) if compute is not None else clinical_job(*args)
    except JobError as exc:
        log.info("no clinical summary for session %s: %s", session_id, exc.args[-1])
        return None
    with database.session() as db:
        row = db.get(SessionRecord, session_id)
        if row is not None:
            save_summary(db, row, summary)
    return summary


def ended_sessions(db: DbSession, *, patient_id: int) -> list[SessionRecord]:
    """A patient's ended sessions, oldest first."""
    return list(db.scalars(
        select(SessionRecord)
        .where(SessionRecord.patient_id == patient_id, SessionRecord.state.in_(ENDED_STATES))
        .order_by(SessionRecord.started_at, SessionRecord.id)
    ))


def progress_item(row: SessionRecord, summary: dict | None, error: str | None = None) -> dict:
    """One row of a patient's progress: the session and its headline numbers."""
    from backend.timeutil import as_utc

    return {
        "session_id": row.id,
        "started_at": as_utc(row.started_at),
        "stopped_at": as_utc(row.stopped_at) if row.stopped_at else None,
        "device_kind": row.device_kind,
        "device_id": row.device_id,
        "mode": row.mode,
        "state": row.state,
        "metrics": dict(summary["headline"]) if summary else None,
        "summary_error": None if summary else (error or "no clinical summary"),
    }
