"""A session's clinical summary and a patient's progress over visits.

``GET /api/sessions/{id}/clinical-summary``
    :func:`backend.review.clinical.clinical_summary` of the session: the
    stored one of an ended session, computed (in the compute pool) and stored
    when there is none yet; a running session's from its recording so far.
    404 for an unknown session, one of a patient the user may not see, or one
    without a recording; 409 while the recording is not readable. Audited as
    ``session.review``, like the other review routes.
``GET /api/sessions/{id}/report.pdf``
    The session's report for the patient's file, one to three A4 pages
    (:mod:`backend.review.report`): facts, settings and gains (with the
    stability check of the pneumatic rig's), the clinical summary above, the
    key plots, the events and a signature block. Same 404 and 409 as the
    clinical summary; read and drawn in the compute pool. Sent as an
    attachment, never cached. Audited as ``session.report.export``.
``GET /api/patients/{id}/progress``
    One row per ended session of the patient, oldest first, with the
    session's headline numbers (:data:`backend.review.clinical.HEADLINE_KEYS`);
    ``[]`` for a patient without sessions, 404 for one the user may not see.
    Read from the stored summaries; a row without one has it computed and
    stored now (once), and a session whose recording cannot be read has
    ``metrics`` null and ``summary_error`` saying why. Audited as
    ``patient.progress.read``.
"""

from __future__ import annotations

from datetime import datetime

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel
from sqlalchemy.orm import Session as DbSession

from backend.audit.service import record
from backend.auth.dependencies import client_ip, get_db, require_role
from backend.compute import run_for_request
from backend.ids import PathId
from backend.patient.service import PatientNotFound, visible_patient
from backend.review.report_job import report_facts, report_job
from backend.review.service import (
    ENDED_STATES,
    clinical_job,
    ended_sessions,
    job_args,
    progress_item,
    save_summary,
    stored_summary,
)
from backend.session.models import SessionRecord
from backend.session.service import visible_session_record
from backend.user.models import ROLES, User

__all__ = ["router", "patient_router", "ProgressRow"]

router = APIRouter(prefix="/api/sessions", tags=["review"])
patient_router = APIRouter(prefix="/api/patients", tags=["review"])
anyone = require_role(*ROLES)


class ProgressRow(BaseModel):
    """One ended session in a patient's progress."""

    session_id: str
    started_at: datetime
    stopped_at: datetime | None
    device_kind: str
    device_id: str
    mode: str
    state: str
    # The summary's headline: names end in their unit; None where a figure does not apply.
    metrics: dict[str, float | int | None] | None
    summary_error: str | None


# The database work runs in the worker threads, never in the event loop that serves
# the live streams.
async def _summary(request: Request, db: DbSession, row: SessionRecord) -> dict:
    """The row's stored summary, or one computed now (and stored if the session has ended)."""
    summary = stored_summary(row)
    if summary is None:
        if not row.recording_path:
            raise HTTPException(404, "this session has no recording")
        args = await run_in_threadpool(job_args, db, row)
        summary = await run_for_request(request, clinical_job, *args)
        if row.state in ENDED_STATES:
            await run_in_threadpool(save_summary, db, row, summary)
    return summary


@router.get("/{session_id}/clinical-summary", responses={404: {}, 409: {}})
async def clinical_summary_route(session_id: str, request: Request, db: DbSession = Depends(get_db),
                                 user: User = Depends(anyone)) -> dict:
    """Range of motion, effort, shares, tracking, EMG, events and safety counts of one session."""
    try:
        row = await run_in_threadpool(visible_session_record, db, user=user, session_id=session_id)
    except PatientNotFound as exc:
        raise HTTPException(404, f"unknown session {session_id!r}") from exc
    summary = await _summary(request, db, row)
    await run_in_threadpool(record, db, action="session.review", actor=user, target_type="session", target_id=session_id,
           patient_id=row.patient_id, ip=client_ip(request))
    return summary


@router.get(
    "/{session_id}/report.pdf",
    response_class=Response,
    responses={200: {"content": {"application/pdf": {}}, "description": "The report, one to three A4 pages"}, 404: {}, 409: {}},
)
async def report_route(session_id: str, request: Request, db: DbSession = Depends(get_db),
                       user: User = Depends(anyone)) -> Response:
    """The session's report as a PDF: facts, settings, clinical summary, plots, events and a signature line."""
    try:
        row = await run_in_threadpool(visible_session_record, db, user=user, session_id=session_id)
    except PatientNotFound as exc:
        raise HTTPException(404, f"unknown session {session_id!r}") from exc
    summary = await _summary(request, db, row)  # the stored summary: the report shows what the review shows
    facts = await run_in_threadpool(report_facts, db, row, exported_by=user)
    # The profile the gains were checked against at start (a test's bare app has no settings: the default).
    rig_profile = getattr(getattr(request.app.state, "settings", None), "rig_profile", "seed-002")
    pdf = await run_for_request(request, report_job, row.recording_path or "", facts, summary, rig_profile)
    await run_in_threadpool(record, db, action="session.report.export", actor=user, target_type="session",
                            target_id=session_id, patient_id=row.patient_id, ip=client_ip(request))
    # A patient's record: a download, never left in a shared browser's or proxy's cache.
    headers = {"Content-Disposition": f'attachment; filename="session-{row.id}.pdf"', "Cache-Control": "no-store"}
    return Response(pdf, media_type="application/pdf", headers=headers)


@patient_router.get("/{patient_id}/progress", response_model=list[ProgressRow], responses={404: {}})
async def progress_route(patient_id: PathId, request: Request, db: DbSession = Depends(get_db),
                         user: User = Depends(anyone)) -> list[dict]:
    """The patient's ended sessions, oldest first, each with its headline numbers."""
    try:
        patient = await run_in_threadpool(visible_patient, db, user=user, patient_id=patient_id)
    except PatientNotFound as exc:
        raise HTTPException(404, "unknown patient") from exc
    items = []
    for row in await run_in_threadpool(ended_sessions, db, patient_id=patient.id):
        try:
            items.append(progress_item(row, await _summary(request, db, row)))
        except HTTPException as exc:  # no recording, or an unreadable one: the row stays, without numbers
            items.append(progress_item(row, None, str(exc.detail)))
    await run_in_threadpool(record, db, action="patient.progress.read", actor=user, target_type="patient", target_id=patient.id,
           patient_id=patient.id, ip=client_ip(request))
    return items
