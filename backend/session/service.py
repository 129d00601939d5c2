"""Start, stop and look up controller sessions (one per device at a time).

Live sessions are held here with their worker process; every session is also a
row of ``sessions`` (written at start and at the end), so it outlives the
process that ran it and can be reviewed later.
"""

from __future__ import annotations

import logging
import shutil
import threading
import time
import uuid
import zlib
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import zenoh
from pydantic import TypeAdapter, ValidationError
from sqlalchemy import select

from backend.database.core import Database
from backend.device.service import DeviceRegistry, ask_json, claim_device
from backend.patient.service import PatientNotFound, visible_patient
from backend.node_id import owned_by
from backend.recording.process import RecorderPool
from backend.session.admittance import InnerPdGains
from backend.session.errors import SessionError
from backend.session.kinds import KINDS, KindContext, kind_of, with_settings
from backend.session.kinds.cable import law_limits as cable_law_limits
from backend.session.kinds.pneumatic import effective_limits
from backend.session.models import SessionRecord
from backend.session.cable_law import cable_law_spec
from backend.session.schemas import (
    CableSettings,
    DeviceFlags,
    GainsChange,
    KneeAssistChange,
    PneumaticGains,
    RecordingInfo,
    SessionCreate,
    SessionRead,
    SessionStats,
    TrajectorySpec,
)
from backend.session.worker import SessionProcess, WorkerSpec
from backend.session.worker_pool import WorkerPool
from backend.timeutil import as_utc, utcnow
from hardware.protocol import keys

__all__ = [
    "SessionError", "Session", "SessionManager", "effective_limits", "visible_session_record", "mark_orphaned_sessions",
    "read_with_status",
]

log = logging.getLogger(__name__)

WORKER_START_TIMEOUT_S = 15.0
#: A gain change sent to another backend's session: its worker waits up to 35 s for its
#: web process's check (backend.session.worker.GAINS_CHECK_TIMEOUT_S), which answers first.
REMOTE_GAINS_TIMEOUT_S = 40.0
#: Whether any worker runs the session at all: a status answers at once.
REMOTE_STATUS_TIMEOUT_S = 2.0
#: The statuses a refused remote gain change may answer with (others read as 409).
_REMOTE_REFUSALS = (404, 409, 422, 503)
_GAINS_CHANGE = TypeAdapter(GainsChange)
#: The kind whose patients are calibrated by a manoeuvre of their own (seed 001's tau_m fit).
CALIBRATED_KIND = "cable"


ORPHANED_REASON = "the backend stopped while the session ran (its device fell to its safe state by its watchdog)"


def mark_orphaned_sessions(db, node_id: str | None = None) -> int:
    """At start-up: this node's rows still ``starting`` or ``running`` lost their worker with its last process.

    Their devices stopped on their own (no commands, then the watchdog); the
    rows say so instead of running forever. Several backends may share the
    database: only rows of ``node_id`` (and rows from before nodes were
    recorded) are this backend's; another node's live session is not touched.

    Returns
    -------
    int
        How many rows were marked ``faulted``.
    """
    mine = owned_by(SessionRecord.backend_node, node_id)
    rows = list(db.scalars(select(SessionRecord).where(SessionRecord.state.in_(("starting", "running")), mine)))
    for row in rows:
        row.state, row.stop_reason, row.stopped_at = "faulted", ORPHANED_REASON, utcnow()
    db.commit()
    return len(rows)


def visible_session_record(db, *, user, session_id: str, treat: bool = False) -> SessionRecord:
    """A session's row if ``user`` may see (``treat``: run) its patient.

    Raises
    ------
    PatientNotFound
        If there is no such session or its patient is not the user's to see.
    """
    row = db.get(SessionRecord, session_id)
    if row is None:
        raise PatientNotFound(session_id)
    visible_patient(db, user=user, patient_id=row.patient_id, treat=treat)
    return row


@dataclass
class Session:
    id: str
    spec: SessionCreate
    runner: SessionProcess
    period_s: float
    therapist_id: int
    recording_path: Path
    device_kind: str  # a key of backend.session.kinds.KINDS
    simulated: bool = False
    stability_leg: dict | None = None  # the identified leg the gains are checked against
    calibration_id: int | None = None  # cable robot: the tau_m calibration in use (None: not calibrated)
    started_at: datetime = field(default_factory=utcnow)
    stopped_at: datetime | None = None
    # One gain change at a time (a local PATCH and one from another backend may meet):
    # the law, the spec and the row then see the changes in the same order.
    gains_lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def read(self) -> SessionRead:
        """The session as the API shows it, from the worker's latest status."""
        r = self.runner
        status = r.status
        flags = status.get("device_flags", {})
        return SessionRead(
            id=self.id,
            patient_id=self.spec.patient_id,
            therapist_id=self.therapist_id,
            device_id=self.spec.device_id,
            mode=self.spec.mode,
            state=r.state.value,
            device_kind=self.device_kind,
            gains=self.spec.gains,
            trajectory=self.spec.trajectory,
            assist=self.spec.assist,
            resist=self.spec.resist,
            calibration_id=self.calibration_id,
            period_s=self.period_s,
            started_at=self.started_at,
            stopped_at=self.stopped_at,
            stop_reason=r.stop_reason,
            realtime=bool(status.get("realtime", False)),
            stats=_stats(status.get("stats", {})),
            device_flags=DeviceFlags(
                safe_state=flags.get("safe_state", True),
                estop_latched=flags.get("estop_latched", False),
                watchdog_tripped=flags.get("watchdog_tripped", False),
            ),
            recording=RecordingInfo(available=self.recording_path.is_file(), duration_s=None),
        )


def _stats(stats: dict) -> SessionStats:
    return SessionStats(
        frames=stats.get("frames", 0),
        commands=stats.get("commands", 0),
        missed_deadlines=stats.get("missed_deadlines", 0),
        late_commands=stats.get("late_commands", 0),
        u_c_clipped=stats.get("u_c_clipped", 0),
        period_error_p50_s=stats.get("period_error_p50_s"),
        period_error_p99_s=stats.get("period_error_p99_s"),
        period_error_max_s=stats.get("period_error_max_s"),
        command_latency_p99_s=stats.get("command_latency_p99_s"),
        rejected=stats.get("rejected", {}),
    )


def read_record(record: SessionRecord, period_s: float | None = None) -> SessionRead:
    """A finished (or orphaned) session from its database row."""
    path = Path(record.recording_path) if record.recording_path else None
    return SessionRead(
        id=record.id,
        patient_id=record.patient_id,
        therapist_id=record.therapist_id,
        device_id=record.device_id,
        mode=record.mode,
        state=record.state,
        device_kind=record.device_kind,
        trajectory=record.trajectory,
        # Each kind keeps its settings in the row's gains column its own way.
        **_stored_fields(record.device_kind, record.gains),
        period_s=period_s or (record.stats or {}).get("period_s", 0.0),
        started_at=as_utc(record.started_at),
        stopped_at=as_utc(record.stopped_at) if record.stopped_at else None,
        stop_reason=record.stop_reason,
        realtime=bool((record.stats or {}).get("realtime", False)),
        stats=_stats(record.stats or {}),
        device_flags=DeviceFlags(safe_state=True, estop_latched=record.state == "estopped", watchdog_tripped=True),
        recording=RecordingInfo(available=bool(path and path.is_file()), duration_s=record.recording_duration_s),
    )


def read_with_status(record: SessionRecord, status: dict) -> SessionRead:
    """A session another backend runs: its row, with its worker's ``control`` answer over it.

    Parameters
    ----------
    record : SessionRecord
        The shared row (patient, device, mode, settings, start).
    status : dict
        The worker's answer (:func:`backend.session.worker._status_reply`):
        state, stop reason, period, counters and the device's flags.
    """
    read = read_record(record, period_s=status.get("period_s"))
    flags = status.get("device_flags") or {}
    return read.model_copy(update={
        "state": status.get("state", read.state),
        "stop_reason": status.get("stop_reason", read.stop_reason),
        "realtime": bool(status.get("realtime", read.realtime)),
        "stats": _stats(status.get("stats") or {}),
        "device_flags": DeviceFlags(
            safe_state=bool(flags.get("safe_state", True)),
            estop_latched=bool(flags.get("estop_latched", False)),
            watchdog_tripped=bool(flags.get("watchdog_tripped", False)),
        ),
    })


def _stored_fields(kind: str, column: dict | None) -> dict:
    """A row's ``gains`` column as the ``SessionRead`` fields its kind keeps there."""
    fields = {"gains": None, "assist": None, "resist": None, "calibration_id": None}
    if kind in KINDS:
        fields.update(KINDS[kind].read_stored(column))
    return fields


class SessionManager:
    """The live sessions of this backend node."""

    def __init__(
        self,
        *,
        zenoh_session: zenoh.Session,
        devices: DeviceRegistry,
        inner_pd: InnerPdGains,
        worker_connect: list[str],
        database: Database,
        recordings_dir: Path,
        link_timeout_s: float = 0.5,
        min_free_recording_bytes: float = 100e6,
        history: int = 200,
        rig_profile: str = "seed-002",
        allow_unstable_on_simulators: bool = False,
        compute=None,
        spare_workers: int = 1,
        spare_recorders: int = 1,
        node_id: str | None = None,
    ):
        # What the kinds' law builders may use; the knee design (scipy, about 0.1 s)
        # runs in the compute pool, not in the web process's GIL.
        self._kind_context = KindContext(database=database, compute=compute, inner_pd=inner_pd, rig_profile=rig_profile,
                                         allow_unstable_on_simulators=allow_unstable_on_simulators)
        self._worker_connect = tuple(worker_connect)
        self._node_id = node_id  # written in each session's row (backend.node_id)
        # Warm workers; with no spares, a new worker per session, ended with it (the old way).
        self._workers = WorkerPool(self._worker_connect, spares=spare_workers, max_idle=2 if spare_workers > 0 else 0)
        # Warm recorders likewise (with no spares, a recorder per session, ended with it).
        self._recorders = RecorderPool(self._worker_connect, spares=spare_recorders) if spare_recorders > 0 else None
        # Ready before the first session, not started beside it while it runs.
        self._workers.warm()
        if self._recorders is not None:
            self._recorders.warm()
        self._zenoh = zenoh_session
        self._devices = devices
        self._db = database
        self._recordings_dir = recordings_dir
        self._link_timeout_s = link_timeout_s
        self._min_free_recording_bytes = float(min_free_recording_bytes)
        self._history = history
        self._sessions: dict[str, Session] = {}
        self._lock = threading.Lock()

    def create(self, *, spec: SessionCreate, therapist_id: int, patient_limits: dict, patient_leg: dict | None = None) -> Session:
        """Start a session for a patient (access already checked by the caller).

        ``patient_leg`` is the patient's identified leg at the foot
        (:func:`backend.identification.service.latest_leg`); the pneumatic rig's
        gains are checked against it within +-2 standard errors, or against the
        rig profile's leg when there is none.

        Raises
        ------
        SessionError
            404 for an unknown device, 409 if it is offline, busy or e-stopped,
            422 if its kind has no controller yet.
        """
        started = time.perf_counter()
        record, info = self._device(spec.device_id)
        kind = kind_of(info)
        spec = with_settings(kind, spec)
        law, settings = kind.build(self._kind_context, spec, info=info, patient_limits=patient_limits, patient_leg=patient_leg)
        return self._launch(spec, record=record, info=info, kind=kind.name, law=law, settings=settings,
                            therapist_id=therapist_id, checked_s=time.perf_counter() - started)

    def create_calibration(self, *, patient_id: int, device_id: str, therapist_id: int, patient_limits: dict,
                           motion, duration_s: float, before_motion=None) -> Session:
        """Start the cable robot's calibration manoeuvre as a session of its own (mode ``calibration``).

        Passive tracking (alpha = 0, K_tau = 0: eq. 44) of ``motion`` for
        ``duration_s``, then at rest until the caller stops it; the patient's
        limits apply as in any cable session (access checked by the caller).
        ``before_motion(info) -> dict``, if given, runs once every check has
        passed and before the first command; its answer is kept with the
        session's metadata (``relax``).

        Raises
        ------
        SessionError
            404 unknown device, 409 offline, e-stopped, busy or not a cable robot,
            422 limits or a motion the controller refuses.
        """
        from backend.session.cable_law import MotionThenRest

        record, info = self._device(device_id)
        if info.get("kind") != CALIBRATED_KIND:
            raise SessionError(409, f"device {device_id!r} is a {info.get('kind')!r} device, not a cable robot")
        if record.busy_session_id is not None:  # checked again when claimed; first so no hint goes to a busy device
            raise SessionError(409, f"device {device_id!r} is busy with session {record.busy_session_id}")
        # Validated fields, built without the Mode check: "calibration" is no mode a client may ask for.
        spec = SessionCreate.model_construct(
            patient_id=patient_id, device_id=device_id, mode="calibration", gains=None, trajectory=TrajectorySpec(),
            assist=None, resist=CableSettings(alpha=0.0, K_tau=0.0),
        )
        try:
            law = cable_law_spec(mode="calibration", settings=spec.resist, device_info=info, patient_limits=patient_limits,
                                 reference=MotionThenRest(motion, float(duration_s)))
        except ValueError as exc:
            raise SessionError(422, str(exc)) from None
        settings = {"resist": spec.resist.model_dump(), "limits": cable_law_limits(law), "calibration_id": None,
                    "calibration_duration_s": float(duration_s)}
        if before_motion is not None:  # e.g. ask the (simulated) patient to relax; kept in the recording
            settings["relax"] = before_motion(info)
        return self._launch(spec, record=record, info=info, kind=CALIBRATED_KIND, law=law, settings=settings,
                            therapist_id=therapist_id)

    def create_emg_reference(self, *, patient_id: int, device_id: str, therapist_id: int, patient_limits: dict,
                             hold_rad: float, before_motion=None) -> Session:
        """Start a knee exoskeleton's EMG reference trial as a session of its own (mode ``emg-reference``).

        The exoskeleton holds the knee at ``hold_rad`` with the passive mode's
        law (:func:`backend.session.kinds.emg_reference.build`) while the
        patient pushes into extension as hard as they can; the patient's limits
        apply as in any knee session (access checked by the caller). It runs
        until the caller stops it. ``before_motion(info) -> dict``, if given,
        runs once every check has passed and before the first command; its
        answer is kept with the session's metadata (``contraction``).

        Raises
        ------
        SessionError
            404 unknown device, 409 offline, e-stopped, busy or not a knee
            exoskeleton, 422 limits the hold does not fit, 503 no compute.
        """
        from backend.session.kinds import emg_reference

        record, info = self._device(device_id)
        kind = KINDS[emg_reference.KIND]
        if info.get("kind") != kind.name:
            raise SessionError(409, f"device {device_id!r} is a {info.get('kind')!r} device, not {kind.label}")
        if record.busy_session_id is not None:  # checked again when claimed; first so no hint goes to a busy device
            raise SessionError(409, f"device {device_id!r} is busy with session {record.busy_session_id}")
        spec, law, settings = emg_reference.build(self._kind_context, patient_id=patient_id, device_id=device_id,
                                                  info=info, patient_limits=patient_limits, hold_rad=hold_rad)
        if before_motion is not None:  # e.g. ask the (simulated) patient to contract; kept in the recording
            settings["contraction"] = before_motion(info)
        return self._launch(spec, record=record, info=info, kind=kind.name, law=law, settings=settings,
                            therapist_id=therapist_id)

    def create_identification(self, *, patient_id: int, device_id: str, therapist_id: int, patient_limits: dict,
                              plan_fn, seed: int, duration_s: float) -> Session:
        """Start one configuration of a device identification run as a session (mode ``identification``).

        ``plan_fn(info) -> IdentificationPlan`` checks and designs the
        configuration's excitation (:func:`backend.session.kinds.identification.plan`,
        the caller runs it where scipy may take its time). The rig is then put
        in the configuration through its ``config`` queryable, and the session
        plays the excitation as force references; the patient's limits apply
        (access checked by the caller). It runs until the caller stops it.

        Raises
        ------
        SessionError
            404 unknown device, 409 offline, e-stopped, busy, not a pneumatic
            rig with an identification set-up or refusing it, 422 what
            :func:`~backend.session.kinds.identification.plan` refuses.
        """
        from backend.device.service import DeviceConfigError, configure_device
        from backend.session.kinds import identification

        record, info = self._device(device_id)
        identification.check_device(info)
        if record.busy_session_id is not None:  # checked again when claimed; first so the rig is not set up under a session
            raise SessionError(409, f"device {device_id!r} is busy with session {record.busy_session_id}")
        checked = plan_fn(info)
        request = {"setup": "identification", "configuration": checked.configuration.label
                   if checked.configuration.table1_index else "custom:" + ",".join(f"{a:g}" for a in checked.configuration.angles_deg),
                   "force_gain": checked.force_loop["kp"]}
        if "leg_geometry" in (info.get("config") or {}):
            # A simulated rig: its simulated patient takes the treated patient's segments (a real rig has the leg).
            request["leg_geometry"] = dict(checked.geometry)
        try:
            applied = configure_device(self._zenoh, site=self._devices.site, device_id=device_id, request=request,
                                       what="the identification set-up")
        except DeviceConfigError as exc:
            raise SessionError(409, f"{exc}; nothing moved") from None
        info = self._devices.refresh_info(device_id) or info
        spec = SessionCreate.model_construct(
            patient_id=patient_id, device_id=device_id, mode=identification.MODE, gains=None, trajectory=TrajectorySpec(),
            assist=None, resist=None,
        )
        settings = {**checked.settings(seed=seed, duration_s=duration_s), "setup": applied}
        return self._launch(spec, record=record, info=info, kind=identification.KIND, law=identification.law_of(checked),
                            settings=settings, therapist_id=therapist_id)

    def _device(self, device_id: str):
        """The device's record and fresh info, or the SessionError that says why not."""
        record = self._devices.get(device_id)
        if record is None:
            raise SessionError(404, f"unknown device {device_id!r}")
        if not record.online:
            raise SessionError(409, f"device {device_id!r} is offline")
        info = self._devices.refresh_info(device_id)
        if info is None:
            raise SessionError(409, f"device {device_id!r} does not answer")
        if info.get("status", {}).get("estop_latched"):
            raise SessionError(409, f"device {device_id!r} has its e-stop latched; re-arm it first")
        return record, info

    def _launch(self, spec: SessionCreate, *, record, info: dict, kind: str, law, settings: dict, therapist_id: int,
                checked_s: float | None = None) -> Session:
        """Claim the device, write the row, start recorder and worker, wait for the loop."""
        started = time.perf_counter()
        simulated = bool(info.get("simulated"))
        period_s = float(info["period_s"])
        self._recordings_dir.mkdir(parents=True, exist_ok=True)
        free_bytes = shutil.disk_usage(self._recordings_dir).free
        if free_bytes < self._min_free_recording_bytes:
            # No therapy unrecorded: refuse before any motion rather than fault in the middle.
            raise SessionError(507, f"not enough disk space for the recording: {free_bytes / 1e6:.1f} MB free, "
                                    f"at least {self._min_free_recording_bytes / 1e6:.0f} MB needed")
        session_id = str(uuid.uuid4())
        recording_path = self._recordings_dir / f"{session_id}.mcap"
        worker = WorkerSpec(
            session_id=session_id,
            site=self._devices.site,
            device_id=spec.device_id,
            period_s=period_s,
            law=law,
            link_timeout_s=self._link_timeout_s,
            command_window_fraction=float(info.get("command_wait_fraction", 0.5)),
            zenoh_connect=self._worker_connect,
            recording_path=str(recording_path),
            device_info=info,
            metadata={
                "session_id": session_id,
                "patient_id": spec.patient_id,
                "therapist_id": therapist_id,
                "mode": spec.mode,
                "device_kind": kind,
                "period_s": period_s,
                "channels": list(law.channels),
                **settings,
            },
        )
        runner = SessionProcess(spec=worker, zenoh_session=self._zenoh, pool=self._workers, recorders=self._recorders,
                                on_finish=self._on_finish, on_gains_request=self._answer_remote_gains)
        session = Session(
            session_id, spec, runner, period_s, therapist_id, recording_path, device_kind=kind, simulated=simulated,
            stability_leg=settings.get("stability_leg"), calibration_id=settings.get("calibration_id"),
        )
        with self._lock:
            if record.busy_session_id is not None:
                raise SessionError(409, f"device {spec.device_id!r} is busy with session {record.busy_session_id}")
            self._devices.set_busy(spec.device_id, session_id)
            self._sessions[session_id] = session
            self._trim()
        # The device decides who controls it: another backend of the mesh may be starting
        # a session on it right now, which this backend's memory cannot know.
        tag = zlib.crc32(session_id.encode())
        refused = claim_device(self._zenoh, site=self._devices.site, device_id=spec.device_id, session_tag=tag)
        if refused is not None:
            with self._lock:
                self._devices.set_busy(spec.device_id, None)
                self._sessions.pop(session_id, None)
            raise SessionError(409, f"device {spec.device_id!r} refused the session: {refused}")
        with self._db.session() as db:
            db.add(
                SessionRecord(
                    id=session_id,
                    patient_id=spec.patient_id,
                    therapist_id=therapist_id,
                    device_id=spec.device_id,
                    device_kind=kind,
                    mode=spec.mode,
                    gains=KINDS[kind].stored(settings),
                    trajectory=spec.trajectory.model_dump(),
                    state="starting",
                    started_at=session.started_at,
                    recording_path=str(recording_path),
                    backend_node=self._node_id,
                )
            )
            db.commit()
        row_written = time.perf_counter()
        try:
            runner.start()
        except RuntimeError as exc:  # no session runs unrecorded
            with self._lock:
                self._devices.set_busy(spec.device_id, None)
                self._sessions.pop(session_id, None)
            claim_device(self._zenoh, site=self._devices.site, device_id=spec.device_id, session_tag=tag, release=True)
            raise SessionError(503, str(exc)) from exc
        # The worker process needs about a second to start and open Zenoh.
        if not runner.wait_running(WORKER_START_TIMEOUT_S):
            runner.request_stop("device sent no valid state")
            runner.join(timeout=2.0)
            claim_device(self._zenoh, site=self._devices.site, device_id=spec.device_id, session_tag=tag, release=True)
            raise SessionError(409, f"device {spec.device_id!r} sent no valid state: {runner.stop_reason}")
        self._save(session)
        # Where a start's time goes, for whoever wonders why one took long (no personal data).
        log.info("session start on %s: checks %s, row %.2f s, %s, first state %.2f s", spec.device_id,
                 "-" if checked_s is None else f"{checked_s:.2f} s", row_written - started,
                 ", ".join(f"{k} {v:.2f} s" for k, v in runner.start_timings.items()),
                 time.perf_counter() - runner.started_at)
        return session

    def _trim(self) -> None:
        finished = [s for s in self._sessions.values() if s.runner.state.finished]
        for s in finished[: max(0, len(self._sessions) - self._history)]:
            del self._sessions[s.id]

    def _save(self, session: Session) -> None:
        read = session.read()
        with self._db.session() as db:
            row = db.get(SessionRecord, session.id)
            if row is None:
                return
            row.state = read.state
            row.stop_reason = read.stop_reason
            row.stopped_at = read.stopped_at
            row.stats = {**read.stats.model_dump(), "period_s": read.period_s, "realtime": read.realtime}
            db.commit()

    def _on_finish(self, runner: SessionProcess) -> None:
        with self._lock:
            finished = [s for s in self._sessions.values() if s.runner is runner]
        for s in finished:
            s.stopped_at = utcnow()
            self._devices.set_busy(s.spec.device_id, None)
            try:
                self._save(s)
            except Exception:  # a full disk must not keep the device marked busy
                log.exception("could not save the end of session %s", s.id)
                continue
            # The recorder has closed the file: summarise it for the review and the
            # patient's progress, in the compute pool, without holding up the stop.
            threading.Thread(target=self._summarise, args=(s.id,), name="session-summary", daemon=True).start()

    def _summarise(self, session_id: str) -> None:
        from backend.review.service import store_summary  # the review reads recordings; not needed before an end

        try:
            store_summary(database=self._db, compute=self._kind_context.compute, session_id=session_id)
        except Exception as exc:  # computed when first read instead (a backend shutting down, a busy pool)
            log.warning("clinical summary of session %s not stored now (%s: %s)", session_id, type(exc).__name__, exc)

    def live(self, *, session_id: str) -> Session | None:
        with self._lock:
            return self._sessions.get(session_id)

    def get(self, *, session_id: str) -> Session:
        session = self.live(session_id=session_id)
        if session is None:
            raise SessionError(404, f"unknown session {session_id!r}")
        return session

    def list(self) -> list[Session]:
        with self._lock:
            return sorted(self._sessions.values(), key=lambda s: s.started_at, reverse=True)

    def change_gains(self, *, session_id: str, gains: PneumaticGains | KneeAssistChange) -> Session:
        """Change a running session's gains, checked like those it started with.

        Raises
        ------
        SessionError
            404 unknown or not live, 409 not running, 422 a change the kind does
            not take or outside its region (the rig's robust region, the knee's eq. 36).
        """
        session = self.get(session_id=session_id)
        with session.gains_lock:
            return self._change_gains(session, gains)

    def _change_gains(self, session: Session, gains: PneumaticGains | KneeAssistChange) -> Session:
        kind = KINDS[session.device_kind]
        if kind.check_live_gains is None:
            raise SessionError(422, f"{kind.label} takes no live gain change")
        if session.runner.state.value != "running":
            raise SessionError(409, f"session is {session.runner.state.value}, not running")
        # A partial change (e.g. one setting of several) becomes the kind's full settings first.
        current = getattr(session.spec, kind.settings_field)
        settings = kind.apply_live_change(current, gains) if kind.apply_live_change else gains
        if not isinstance(settings, kind.settings_model):
            raise SessionError(422, f"{kind.label} takes {kind.settings_noun} as its live change")
        session.runner.change_gains(kind.check_live_gains(self._kind_context, session, settings))
        session.spec = session.spec.model_copy(update={kind.settings_field: settings})
        with self._db.session() as db:
            row = db.get(SessionRecord, session.id)
            if row is not None:
                # What the kind keeps of its settings, over what the row held (e.g. the knee's design).
                column = kind.stored({kind.settings_field: settings.model_dump()})
                row.gains = {**row.gains, **column} if isinstance(row.gains, dict) else column
                db.commit()
        return session

    def _answer_remote_gains(self, runner: SessionProcess, request_id: int, gains: dict) -> None:
        """A gain change that another backend of the mesh sent to this session's worker.

        Checked here, by :meth:`change_gains` as a change asked on this
        backend: the same stability region (the leg and planned stroke the
        session started with, this backend's rig profile), the same row update,
        and only checked gains go down to the law. Here and not in the worker,
        whose GIL the loop needs, nor at the asking backend, which has neither
        the leg the session was checked against (in the start's settings, not
        in the row), nor the knee's design model (the start's law), nor this
        backend's stability settings. The asking backend audits the change,
        since it knows the user. The answer goes back to the worker, which
        answers the query.
        """
        session_id = runner.spec.session_id
        try:
            session = self.change_gains(session_id=session_id, gains=_GAINS_CHANGE.validate_python(gains))
            kind = KINDS[session.device_kind]
            answer = {"ok": True, kind.settings_field: getattr(session.spec, kind.settings_field).model_dump(mode="json")}
            log.info("session %s: gains changed from another backend of the mesh", session_id)
        except ValidationError as exc:  # validated by the asking backend already, unless it runs other code
            answer = {"ok": False, "status": 422, "error": "; ".join(e["msg"] for e in exc.errors())[:500]}
        except SessionError as exc:
            answer = {"ok": False, "status": exc.status, "error": exc.message, "nearest": getattr(exc, "nearest", None)}
        except Exception as exc:  # the row could not be written, say: the asking backend must hear it
            log.exception("session %s: a gain change from another backend failed", session_id)
            answer = {"ok": False, "status": 503,
                      "error": f"the gain change failed on the backend running the session ({type(exc).__name__})"}
        runner.answer_gains(request_id, answer)

    def change_gains_remote(self, *, session_id: str, gains: dict, timeout_s: float = REMOTE_GAINS_TIMEOUT_S) -> dict:
        """Change the gains of a session that another backend of the mesh runs.

        Sent as ``{"type": "gains", "gains": ...}`` to the session worker's
        ``control`` queryable; the backend running the session checks them
        exactly as a change asked there (:meth:`_answer_remote_gains`). The
        caller has checked that its user may, and audits the change.

        Parameters
        ----------
        session_id : str
            The session (its row says it is live, run elsewhere).
        gains : dict
            The change as the API took it (``GainsChange`` dumped without its
            unset fields: a knee change may name one setting).
        timeout_s : float
            How long to wait for the answer (the knee's check may wait for a compute pool).

        Returns
        -------
        dict
            The worker's answer: its status and the settings the session now runs.

        Raises
        ------
        SessionError
            503 if no worker answers (a status, within 2 s) or the gain change is
            not answered within ``timeout_s``; the refusal's own
            status otherwise (409 not running, 422 outside the region, with
            ``nearest`` when the kind names the nearest setting inside).
        """
        key = keys.session_key_any_site(session_id, "control")
        # A status first: a row left live by a backend that died has no worker, and the
        # user hears it in 2 s, not after the time a knee's check may take.
        if ask_json(self._zenoh, key, {"type": "status"}, timeout_s=min(REMOTE_STATUS_TIMEOUT_S, timeout_s)) is None:
            raise SessionError(503, f"no backend of the mesh runs session {session_id} "
                                    f"(no answer within {min(REMOTE_STATUS_TIMEOUT_S, timeout_s):.0f} s)")
        answer = ask_json(self._zenoh, key, {"type": "gains", "gains": gains}, timeout_s=timeout_s)
        if answer is None:
            raise SessionError(503, f"the backend running session {session_id} did not answer the gain change "
                                    f"within {timeout_s:.0f} s")
        if not answer.get("ok"):
            status = answer.get("status")
            refused = SessionError(status if status in _REMOTE_REFUSALS else 409, str(answer.get("error")))
            if answer.get("nearest") is not None:  # what the views answer beside a 422 (nearest_feasible)
                refused.nearest = answer["nearest"]
            raise refused
        return answer

    def stop(self, *, session_id: str, estop: bool = False) -> Session:
        """Stop (or e-stop) a live session and wait for its loop to end."""
        session = self.get(session_id=session_id)
        if estop:
            session.runner.estop()
        elif not session.runner.state.finished:
            session.runner.request_stop()
        session.runner.join(timeout=2.0)
        return session

    def control_remote(self, *, session_id: str, request: dict, timeout_s: float = 2.0) -> dict:
        """Send ``request`` (stop, e-stop) to a session that another backend of the mesh runs.

        Through the session worker's ``control`` queryable, at whichever site it
        runs; the caller has checked that its user may.

        Raises
        ------
        SessionError
            503 if no worker answered within ``timeout_s``; 409 if it refused.
        """
        answer = ask_json(self._zenoh, keys.session_key_any_site(session_id, "control"), request, timeout_s=timeout_s)
        if answer is None:
            raise SessionError(503, f"no backend of the mesh runs session {session_id} (no answer within {timeout_s:.0f} s)")
        if not answer.get("ok"):
            raise SessionError(409, f"the session refused: {answer.get('error')}")
        return answer

    def stop_all(self) -> None:
        """Stop every live session and close the idle workers (at shutdown)."""
        for s in self.list():
            if not s.runner.state.finished:
                s.runner.request_stop("backend shutting down")
                s.runner.join(timeout=2.0)
        self._workers.close()
        if self._recorders is not None:
            self._recorders.close()
