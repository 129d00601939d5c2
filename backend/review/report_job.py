"""Gathering a session's PDF report: the database's facts, then the recording's series, events and checks.

:func:`report_facts` reads the rows (in a worker thread of the web process);
:func:`report_job` runs in the compute pool: it opens the recording, reads the
plotted channels decimated and the events, checks the pneumatic rig's gains
against the stability region again (the row keeps the gains, not the verdict)
and draws the PDF with :func:`backend.review.report.render_report`. Reading a
long recording and drawing take a second or more of numpy and reportlab: not
in the process whose event loop relays the live streams.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from sqlalchemy.orm import Session as DbSession

from backend.compute import JobError
from backend.review.report import PLOT_POINTS, SessionFacts, plot_channels, render_report
from backend.session.models import SessionRecord

__all__ = ["MAX_STABILITY_CHECKS", "report_facts", "report_job", "stability_checks"]

#: Gain settings checked in one report: the start's and the first live changes (the events list has every change).
MAX_STABILITY_CHECKS = 6


def _person(user) -> str:
    return (user.display_name or user.username) if user is not None else ""


def report_facts(db: DbSession, row: SessionRecord, *, exported_by) -> SessionFacts:
    """The report's facts about a session row: its patient, therapist, device and settings.

    Parameters
    ----------
    db : sqlalchemy.orm.Session
    row : SessionRecord
        A session the caller may see (access already checked).
    exported_by : backend.user.models.User
        Who asks for the report.

    Returns
    -------
    SessionFacts
        Without the recording's limits (:func:`report_job` adds them).
    """
    from backend.patient.models import Patient
    from backend.timeutil import as_utc, utcnow
    from backend.user.models import User

    patient = db.get(Patient, row.patient_id)
    therapist = db.get(User, row.therapist_id)
    return SessionFacts(
        session_id=row.id,
        patient_id=row.patient_id,
        patient_name=patient.name if patient is not None else "",
        therapist_name=_person(therapist),
        device_id=row.device_id,
        device_kind=row.device_kind,
        mode=row.mode,
        state=row.state,
        started_at=as_utc(row.started_at),
        stopped_at=as_utc(row.stopped_at) if row.stopped_at else None,
        stop_reason=row.stop_reason,
        settings=dict(row.gains or {}),
        trajectory=dict(row.trajectory) if row.device_kind == "pneumatic" and row.trajectory else None,
        period_s=(row.stats or {}).get("period_s"),
        exported_by=_person(exported_by),
        generated_at=utcnow(),
    )


def stability_checks(metadata: dict, events: list[dict], *, rig_profile: str) -> list[dict]:
    """The pneumatic session's gain settings checked against the robust stable region.

    The start's gains (the recording's metadata) and each ``gain_change``
    event's, against the leg the session was checked against
    (``stability_leg``: the patient's identified one within +-2 standard
    errors, or the rig profile's) over the planned stroke, as the session
    service checked them (:func:`backend.session.kinds.pneumatic.check_stable`).

    Parameters
    ----------
    metadata : dict
        The recording's metadata (``gains``, ``trajectory``, ``stability_leg``).
    events : list of dict
        ``{"t_s", "kind", "detail"}``, in time order.
    rig_profile : str
        The backend's rig profile (``seed-002``).

    Returns
    -------
    list of dict
        At most :data:`MAX_STABILITY_CHECKS`, in the form
        :func:`backend.review.report.render_report` takes.
    """
    from backend.stability.enforcement import check_gains, planned_stroke_range_m

    gains = metadata.get("gains")
    if not isinstance(gains, dict):
        return []
    settings = [("at start", dict(gains))]
    for e in events:
        if e.get("kind") == "gain_change":  # a change names the new gains; any it leaves out keep their value
            settings.append((f"changed at {e['t_s']:.2f} s", {**settings[-1][1], **(e.get("detail") or {})}))
    trajectory = metadata.get("trajectory") or {}
    leg = metadata.get("stability_leg")
    if leg:
        source = "the patient's identified leg within +-2 standard errors" + (
            f" (identification {leg['identification_id']})" if leg.get("identification_id") is not None else "")
    else:
        source = "the rig profile's leg"
    checks = []
    for label, g in settings[:MAX_STABILITY_CHECKS]:
        k, c, m = g.get("K_ad_N_per_m"), g.get("C_ad_N_s_per_m"), g.get("M_ad_kg", 0.0)
        entry = {"label": label, "K_ad_N_per_m": k, "C_ad_N_s_per_m": c, "M_ad_kg": m, "leg_source": source}
        try:
            verdict = check_gains(
                rig=rig_profile,
                leg=leg["leg"] if leg else None,
                leg_std=leg.get("leg_std") if leg else None,
                stroke_range_m=planned_stroke_range_m(trajectory.get("kind", "hold"), trajectory.get("amplitude_m", 0.0)),
                K_ad=k,
                C_ad=c,
                M_ad=m or 0.0,
            )
        except (ValueError, TypeError, KeyError) as exc:  # gains or a leg the check refuses: say so, draw the rest
            entry["error"] = str(exc) or type(exc).__name__
        else:
            entry.update(ok=verdict.ok, spectral_radius=verdict.spectral_radius, max_spectral_radius=verdict.max_spectral_radius,
                         margin=verdict.margin, n_cases=verdict.n_cases)
        checks.append(entry)
    return checks


def report_job(path: str, facts: SessionFacts, summary: dict, rig_profile: str = "seed-002") -> bytes:
    """The PDF report of the session recorded at ``path``, in a compute worker.

    Parameters
    ----------
    path : str
        The session's recording.
    facts : SessionFacts
        From :func:`report_facts`.
    summary : dict
        The session's clinical summary (stored, or computed by
        :func:`backend.review.service.clinical_job`).
    rig_profile : str
        The backend's rig profile, for the pneumatic rig's stability check.

    Returns
    -------
    bytes
        The PDF.

    Raises
    ------
    JobError
        404 without a recording file, 409 for a file that is not (yet) a
        readable recording.
    """
    from backend.recording.reader import RecordingError, open_recording

    if not path or not Path(path).is_file():
        raise JobError(404, "this session has no recording")
    try:
        recording = open_recording(path)
        start_ns = recording.summary()["start_ns"] or 0
        names = [c for c in plot_channels(recording.device_kind) if c in recording.units]
        series = recording.series(names, max_points=PLOT_POINTS) if names else None
        raw_events = recording.events()
    except RecordingError as exc:
        raise JobError(409, f"the recording cannot be read: {exc}") from None
    # The same time axis as the plots and GET .../recording/events: seconds since the first state frame.
    events = [{"t_s": (e["t_ns"] - start_ns) * 1e-9, "kind": e["kind"],
               "detail": {k: v for k, v in e.items() if k not in ("kind", "t_ns")}} for e in raw_events]
    meta = recording.metadata
    facts = dataclasses.replace(facts, limits=dict(meta.get("limits") or {}), period_s=meta.get("period_s") or facts.period_s)
    stability = stability_checks(meta, events, rig_profile=rig_profile) if recording.device_kind == "pneumatic" else []
    return render_report(facts=facts, summary=summary, series=series, events=events, stability=stability)
