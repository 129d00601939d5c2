"""Calibrations of the cable robot's innate joint torques (tau_m) for a patient.

A calibration is a session of its own on the device (mode ``calibration``,
:meth:`backend.session.service.SessionManager.create_calibration`): passive
tracking of :data:`~backend.resist.calibration.CALIBRATION_MOTION` (20 s) with the
patient relaxed, recorded like every session, stoppable and e-stoppable like
every session. :func:`supervise` follows it from the web process (progress),
ends it once the manoeuvre is over, then fits tau_m from the recording in the
compute pool (:func:`fit_job`) and completes the row: ``done`` with the fit, or
``failed`` with the reason (a stopped, e-stopped or faulted run never gets a fit).

The relaxed patient. A real patient relaxes because the therapist asks; the
simulated one is told through the node's ``config`` queryable
(:func:`ask_to_relax`: ``{"patient": "relax"}``, confirmed by the node before
any motion, spent by that one session). A device whose info offers no such
hint gets none and the row says so (``relax.asked`` false).
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from datetime import timedelta

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.calibration.models import CableCalibration
from backend.patient.models import Patient
from backend.timeutil import as_utc, utcnow

__all__ = [
    "CalibrationRunError",
    "CalibrationProgress",
    "progress_of",
    "ask_to_relax",
    "fit_job",
    "start",
    "finish",
    "history",
    "latest_fit",
    "mark_stale",
    "supervise",
    "COMPLETE_REASON",
    "DURATION_S",
]

log = logging.getLogger(__name__)

#: Length of the manoeuvre: CALIBRATION_MOTION's 10 cycles of 2 s.
DURATION_S = 20.0
#: The stop reason of a manoeuvre that ran to its end (the only one that gets a fit).
COMPLETE_REASON = "calibration manoeuvre complete"
#: A row still "running" this long after its manoeuvre should have ended lost its
#: backend (restarted mid-run): it is marked failed when next read.
STALE_AFTER_S = DURATION_S + 300.0
RELAX_TIMEOUT_S = 2.0
#: Longest the manoeuvre may take beyond its duration (slow start, late telemetry).
TELEMETRY_GRACE_S = 15.0
NO_PROGRESS_REASON = "calibration: the session's telemetry stopped progressing"
SUPERVISION_ENDED_REASON = "calibration: its supervision ended before the session did"
POLL_INTERVAL_S = 0.1


class CalibrationRunError(ValueError):
    """A calibration that cannot start or cannot be fitted (plain, so it survives the compute pool)."""


class CalibrationProgress:
    """Progress of the running calibrations of this web process (volatile on purpose).

    Examples
    --------
    >>> p = CalibrationProgress()
    >>> p.start(3, session_id="s", duration_s=20.0)
    >>> p.update(3, t_s=5.0); p.get(3)["fraction"], p.get(3)["stage"]
    (0.25, 'moving')
    >>> p.update(3, stage="fitting"); p.get(3)["fraction"]
    1.0
    >>> p.finish(3); p.get(3) is None
    True
    """

    def __init__(self):
        self._rows: dict[int, dict] = {}
        self._lock = threading.Lock()

    def start(self, calibration_id: int, *, session_id: str, duration_s: float) -> None:
        with self._lock:
            self._rows[calibration_id] = {"stage": "moving", "t_s": 0.0, "fraction": 0.0, "duration_s": duration_s,
                                          "session_id": session_id}

    def update(self, calibration_id: int, *, t_s: float | None = None, stage: str | None = None) -> None:
        with self._lock:
            row = self._rows.get(calibration_id)
            if row is None:
                return
            if t_s is not None:
                row["t_s"] = float(t_s)
                row["fraction"] = min(1.0, max(0.0, float(t_s) / row["duration_s"]))
            if stage is not None:
                row["stage"] = stage
                if stage == "fitting":
                    row["fraction"] = 1.0

    def get(self, calibration_id: int) -> dict | None:
        with self._lock:
            row = self._rows.get(calibration_id)
            return dict(row) if row is not None else None

    def running(self) -> set[int]:
        with self._lock:
            return set(self._rows)

    def snapshot(self) -> dict[int, dict]:
        """Copies of every running calibration's progress, by id."""
        with self._lock:
            return {i: dict(row) for i, row in self._rows.items()}

    def finish(self, calibration_id: int) -> None:
        with self._lock:
            self._rows.pop(calibration_id, None)


def progress_of(app) -> CalibrationProgress:
    """The app's progress registry (created on first use)."""
    registry = getattr(app.state, "calibration_progress", None)
    if registry is None:
        registry = app.state.calibration_progress = CalibrationProgress()
    return registry


def ask_to_relax(zenoh_session, *, site: str, device_id: str, info: dict, timeout_s: float = RELAX_TIMEOUT_S) -> dict:
    """Tell the device the patient is asked to relax for the next session, if it takes the hint.

    Returns
    -------
    dict
        ``{"asked": True, "confirmed": True, "device": {...}}`` when the node
        applied it; ``{"asked": False, ...}`` for a device that takes no hint
        (a real robot: the therapist asks the patient).

    Raises
    ------
    CalibrationRunError
        The device offers the hint but did not confirm it: no motion then, since
        a simulated patient who keeps working would spoil the fit.
    """
    from backend.device.service import DeviceConfigError, configure_device

    if "relax" not in (info.get("config") or {}).get("patient", []):
        return {"asked": False, "how": "the device takes no hint: the therapist asks the patient to relax"}
    try:
        applied = configure_device(zenoh_session, site=site, device_id=device_id, request={"patient": "relax"},
                                   what="the relax hint", timeout_s=timeout_s)
    except DeviceConfigError as exc:
        raise CalibrationRunError(f"{exc}; nothing moved") from None
    return {"asked": True, "confirmed": True, "device": applied}


def fit_job(recording_path: str, period_s: float, duration_s: float) -> dict:
    """Read the manoeuvre's recording and fit tau_m (in a compute worker).

    Returns ``{"fit": InnateTorqueFit.to_dict(), "result": {...summary, "series", "tracking_rms_rad"}}``.

    Raises
    ------
    CalibrationRunError
        An unreadable recording or data the fit refuses (the message says why).
    """
    from backend.calibration.analysis import CalibrationDataError, analyse_calibration, samples_from_frames
    from backend.recording.reader import RecordingError, open_recording
    from backend.resist.calibration import CALIBRATION_MOTION, CalibrationError

    try:
        recording = open_recording(recording_path)
        seq, flags, values = [], [], []
        for frame, _raw in recording.frames("state"):
            seq.append(frame.seq)
            flags.append(int(frame.flags))
            values.append(frame.values)
        samples = samples_from_frames(seq, flags, np.asarray(values, dtype=float).reshape(-1, 11),
                                      period_s=period_s, duration_s=duration_s)
        analysis = analyse_calibration(samples)
    except (RecordingError, OSError, CalibrationDataError, CalibrationError) as exc:
        raise CalibrationRunError(f"no fit: {exc}") from None
    reference = np.array([CALIBRATION_MOTION.at(float(t))[0] for t in samples.t_s])
    tracking = np.sqrt(np.mean((reference - samples.theta_rad) ** 2, axis=0))
    result = {**analysis.summary(), "tracking_rms_rad": {"hip": float(tracking[0]), "knee": float(tracking[1])},
              "series": analysis.series(), "recording_truncated": recording.truncated}
    return {"fit": analysis.fit.to_dict(), "result": result}


def start(db: Session, *, patient: Patient, user_id: int, device_id: str, session_id: str, relax: dict | None) -> CableCalibration:
    """Write the ``running`` row (committed by the caller with its audit entry)."""
    row = CableCalibration(patient_id=patient.id, created_by=user_id, device_id=device_id, session_id=session_id,
                           status="running", relax=relax)
    db.add(row)
    db.flush()
    return row


def finish(db: Session, *, calibration_id: int, fit: dict | None = None, result: dict | None = None,
           error: str | None = None) -> None:
    """Complete a row: ``done`` with its fit, or ``failed`` with the reason (and never a fit)."""
    row = db.get(CableCalibration, calibration_id)
    if row is None:
        return
    row.finished_at = utcnow()
    if error or fit is None:
        row.status, row.error, row.fit, row.result = "failed", (error or "no fit")[:500], None, None
    else:
        row.status, row.error, row.fit, row.result = "done", None, fit, result
    db.commit()


def history(db: Session, *, patient_id: int) -> list[CableCalibration]:
    """The patient's calibrations, newest first."""
    return list(db.scalars(select(CableCalibration).where(CableCalibration.patient_id == patient_id)
                           .order_by(CableCalibration.created_at.desc(), CableCalibration.id.desc())))


def latest_fit(db: Session, *, patient_id: int) -> dict | None:
    """``{"id", "fit"}`` of the patient's newest successful calibration, or None."""
    row = db.scalars(
        select(CableCalibration)
        .where(CableCalibration.patient_id == patient_id, CableCalibration.status == "done")
        .order_by(CableCalibration.created_at.desc(), CableCalibration.id.desc())
        .limit(1)
    ).first()
    if row is None or not row.fit:
        return None
    return {"id": row.id, "fit": row.fit}


def mark_stale(db: Session, *, running_here: set[int], patient_id: int) -> int:
    """Rows left ``running`` by a backend that stopped mid-run become ``failed`` (when read)."""
    cutoff = utcnow() - timedelta(seconds=STALE_AFTER_S)
    rows = [r for r in db.scalars(select(CableCalibration).where(CableCalibration.patient_id == patient_id,
                                                                 CableCalibration.status == "running"))
            if r.id not in running_here and as_utc(r.created_at) < cutoff]
    for row in rows:
        row.status, row.error, row.finished_at = "failed", "interrupted: the backend stopped during the calibration", utcnow()
    if rows:
        db.commit()
    return len(rows)


def _latest_t_s(session) -> float:
    buffer = session.runner.telemetry
    rows, _ = buffer.since(max(0, buffer.total - 1))
    return float(rows[-1, 0]) if len(rows) else 0.0


async def supervise(*, calibration_id: int, session, pool, db_factory, progress: CalibrationProgress,
                    duration_s: float = DURATION_S) -> None:
    """Follow a calibration session to its end, then fit (or fail) and store.

    The manoeuvre ends normally when the loop's time passes ``duration_s``:
    the session is then stopped with :data:`COMPLETE_REASON`. Any other end
    (stopped by a user, e-stop, a fault, a lost link) fails the calibration
    with the session's reason.
    """
    runner = session.runner
    result = fit = None
    # The loop's own time comes with its telemetry; should that stop coming, the wall
    # clock ends the run (as a failure) rather than leave the robot holding the leg.
    give_up = time.monotonic() + duration_s + TELEMETRY_GRACE_S
    try:
        try:
            while not runner.state.finished:
                t_s = _latest_t_s(session)
                progress.update(calibration_id, t_s=t_s)
                if t_s >= duration_s:
                    runner.request_stop(COMPLETE_REASON)
                    break
                if time.monotonic() > give_up:
                    runner.request_stop(NO_PROGRESS_REASON)
                    break
                await asyncio.sleep(POLL_INTERVAL_S)
            # After the join the recorder has closed the file (SessionProcess._read_status).
            await asyncio.to_thread(runner.join, 20.0)
            state, reason = runner.state.value, runner.stop_reason
            if state == "stopped" and reason == COMPLETE_REASON:
                progress.update(calibration_id, stage="fitting")
                started = time.monotonic()
                out = await pool.run(fit_job, str(session.recording_path), session.period_s, duration_s)
                fit, result = out["fit"], {**out["result"], "fit_s": round(time.monotonic() - started, 3)}
                error = None
            else:
                error = f"the manoeuvre did not complete: session {state}" + (f" ({reason})" if reason else "")
        except CalibrationRunError as exc:
            error = str(exc)
        except Exception as exc:  # whatever went wrong, the row must end, and say so
            log.exception("calibration %s failed", calibration_id)
            error = f"the calibration failed ({type(exc).__name__})"
    finally:
        # However supervision ends (an error, a cancelled task), the robot must not
        # be left holding the leg: the motion has no end of its own (MotionThenRest).
        if not runner.state.finished:
            runner.request_stop(SUPERVISION_ENDED_REASON)

    def store() -> None:
        with db_factory.session() as db:
            finish(db, calibration_id=calibration_id, fit=fit, result=result, error=error)

    try:
        await asyncio.to_thread(store)
    finally:
        progress.finish(calibration_id)
