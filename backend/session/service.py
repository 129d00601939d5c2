"""Start, stop and look up controller sessions (one per device at a time).

Live sessions are held here with their worker process; every session is also a
row of ``sessions`` (written at start and at the end), so it outlives the
process that ran it and can be reviewed later.
"""

from __future__ import annotations

import functools
import logging
import shutil
import threading
import uuid
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import zenoh
from sqlalchemy import select

from backend.database.core import Database
from backend.device.service import DeviceRegistry
from backend.patient.service import PatientNotFound, visible_patient
from backend.session.admittance import AdmittanceGains, InnerPdGains
from backend.session.models import SessionRecord
from backend.compute import ComputeUnavailable
from backend.session.cable_law import cable_law_spec
from backend.session.knee_law import knee_law_spec
from backend.session.schemas import (
    CableSettings,
    DeviceFlags,
    KneeAssistSettings,
    PneumaticGains,
    RecordingInfo,
    SessionCreate,
    SessionRead,
    SessionStats,
    TrajectorySpec,
)
from backend.session.trajectory import Trajectory
from backend.session.pneumatic_law import PneumaticAdmittanceSpec
from backend.session.worker import SessionProcess, WorkerSpec
from backend.stability.enforcement import check_gains, planned_stroke_range_m
from backend.timeutil import as_utc, utcnow
from hardware.plants.pneumatic_cylinder import CylinderGeometry

__all__ = [
    "SessionError", "Session", "SessionManager", "effective_limits", "visible_session_record", "mark_orphaned_sessions",
]

log = logging.getLogger(__name__)

WORKER_START_TIMEOUT_S = 15.0
# Keep the stroke's last 5 mm free: x_c never asks for the end cushion.
_STROKE_MARGIN_M = 0.005


ORPHANED_REASON = "the backend stopped while the session ran (its device fell to its safe state by its watchdog)"


def mark_orphaned_sessions(db) -> int:
    """At start-up: rows still ``starting`` or ``running`` lost their worker with the last process.

    Their devices stopped on their own (no commands, then the watchdog); the
    rows say so instead of running forever. One backend per database today
    (several, issue 15, will need an owner per row).

    Returns
    -------
    int
        How many rows were marked ``faulted``.
    """
    rows = list(db.scalars(select(SessionRecord).where(SessionRecord.state.in_(("starting", "running")))))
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


class SessionError(Exception):
    """A request the session manager refuses; ``status`` is the HTTP code."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status
        self.message = message


def effective_limits(*, device_info: dict, patient_limits: dict) -> dict:
    """The patient's limits narrowed to the device's hard limits (never widened).

    Returns ``x_c_m`` (the commanded-position range) and ``max_force_N``.

    Examples
    --------
    >>> info = {"hard_limits": {"x_m": [-0.125, 0.125], "force_N": [-1100.0, 1100.0]}}
    >>> effective_limits(device_info=info, patient_limits={"stroke_m": [-0.2, 0.05], "max_interaction_force_N": 300.0})
    {'x_c_m': (-0.12, 0.05), 'max_force_N': 300.0}
    """
    hard = device_info["hard_limits"]
    lo = max(hard["x_m"][0] + _STROKE_MARGIN_M, patient_limits["stroke_m"][0])
    hi = min(hard["x_m"][1] - _STROKE_MARGIN_M, patient_limits["stroke_m"][1])
    force = min(float(hard["force_N"][1]), float(patient_limits["max_interaction_force_N"]))
    return {"x_c_m": (round(lo, 6), round(hi, 6)), "max_force_N": force}


@dataclass
class Session:
    id: str
    spec: SessionCreate
    runner: SessionProcess
    period_s: float
    therapist_id: int
    recording_path: Path
    simulated: bool = False
    device_kind: str = "pneumatic"
    stability_leg: dict | None = None  # the identified leg the gains are checked against
    calibration_id: int | None = None  # cable robot: the tau_m calibration in use (None: not calibrated)
    started_at: datetime = field(default_factory=utcnow)
    stopped_at: datetime | None = None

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
        # The knee exoskeleton's and the cable robot's rows keep their settings
        # under "assist" and "resist" (see _stored_settings).
        gains=record.gains if record.device_kind == "pneumatic" else None,
        trajectory=record.trajectory,
        assist=(record.gains or {}).get("assist"),
        resist=(record.gains or {}).get("resist"),
        calibration_id=(record.gains or {}).get("calibration_id") if record.device_kind == "cable" else None,
        period_s=period_s or (record.stats or {}).get("period_s", 0.0),
        started_at=as_utc(record.started_at),
        stopped_at=as_utc(record.stopped_at) if record.stopped_at else None,
        stop_reason=record.stop_reason,
        realtime=bool((record.stats or {}).get("realtime", False)),
        stats=_stats(record.stats or {}),
        device_flags=DeviceFlags(safe_state=True, estop_latched=record.state == "estopped", watchdog_tripped=True),
        recording=RecordingInfo(available=bool(path and path.is_file()), duration_s=record.recording_duration_s),
    )


def _stored_settings(kind: str, settings: dict) -> dict:
    """What a session's row keeps in its ``gains`` column, per device kind."""
    if kind == "pneumatic":
        return settings["gains"]
    if kind == "knee_exo":
        return {"assist": settings["assist"], "design": settings["design"]}
    return {"resist": settings["resist"], "limits": settings["limits"], "calibration_id": settings.get("calibration_id")}


def _cable_limits(law) -> dict:
    lim = law.limits
    return {"f_min_N": lim.f_min_N, "f_max_N": lim.f_max_N, "df_max_N": lim.df_max_N,
            "rom_rad": [list(r) for r in law.rom_rad], "max_torque_Nm": law.max_torque_Nm}


#: How long a session start waits for the knee design in the compute pool (about
#: 0.1 s of work; longer only when a fit holds the pool).
DESIGN_TIMEOUT_S = 30.0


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
    ):
        # The knee design (scipy, about 0.1 s) runs there, not in the web process's GIL.
        self._compute = compute
        self._rig_profile = rig_profile
        self._allow_unstable_on_simulators = allow_unstable_on_simulators
        self._worker_connect = tuple(worker_connect)
        self._zenoh = zenoh_session
        self._devices = devices
        self._inner_pd = inner_pd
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
        record, info = self._device(spec.device_id)
        kind = info.get("kind")
        if kind not in ("pneumatic", "knee_exo", "cable"):
            raise SessionError(422, f"no controller for device kind {kind!r} yet")
        simulated = bool(info.get("simulated"))
        if kind == "pneumatic":
            law, settings = self._pneumatic_law(
                spec, info=info, patient_limits=patient_limits, simulated=simulated, patient_leg=patient_leg
            )
        elif kind == "knee_exo":
            if spec.assist is None:  # the defaults, kept with the session
                spec = spec.model_copy(update={"assist": KneeAssistSettings()})
            law, settings = self._knee_law(spec, info=info, patient_limits=patient_limits)
        else:
            if spec.resist is None:
                spec = spec.model_copy(update={"resist": CableSettings()})
            law, settings = self._cable_law(spec, info=info, patient_limits=patient_limits)
        return self._launch(spec, record=record, info=info, kind=kind, law=law, settings=settings, therapist_id=therapist_id)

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
        if info.get("kind") != "cable":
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
        settings = {"resist": spec.resist.model_dump(), "limits": _cable_limits(law), "calibration_id": None,
                    "calibration_duration_s": float(duration_s)}
        if before_motion is not None:  # e.g. ask the (simulated) patient to relax; kept in the recording
            settings["relax"] = before_motion(info)
        return self._launch(spec, record=record, info=info, kind="cable", law=law, settings=settings, therapist_id=therapist_id)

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

    def _launch(self, spec: SessionCreate, *, record, info: dict, kind: str, law, settings: dict, therapist_id: int) -> Session:
        """Claim the device, write the row, start recorder and worker, wait for the loop."""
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
        runner = SessionProcess(spec=worker, zenoh_session=self._zenoh, on_finish=self._on_finish)
        session = Session(
            session_id, spec, runner, period_s, therapist_id, recording_path, simulated=simulated, device_kind=kind,
            stability_leg=settings.get("stability_leg"), calibration_id=settings.get("calibration_id"),
        )
        with self._lock:
            if record.busy_session_id is not None:
                raise SessionError(409, f"device {spec.device_id!r} is busy with session {record.busy_session_id}")
            self._devices.set_busy(spec.device_id, session_id)
            self._sessions[session_id] = session
            self._trim()
        with self._db.session() as db:
            db.add(
                SessionRecord(
                    id=session_id,
                    patient_id=spec.patient_id,
                    therapist_id=therapist_id,
                    device_id=spec.device_id,
                    device_kind=kind,
                    mode=spec.mode,
                    gains=_stored_settings(kind, settings),
                    trajectory=spec.trajectory.model_dump(),
                    state="starting",
                    started_at=session.started_at,
                    recording_path=str(recording_path),
                )
            )
            db.commit()
        try:
            runner.start()
        except RuntimeError as exc:  # no session runs unrecorded
            with self._lock:
                self._devices.set_busy(spec.device_id, None)
                self._sessions.pop(session_id, None)
            raise SessionError(503, str(exc)) from exc
        # The worker process needs about a second to start and open Zenoh.
        if not runner.wait_running(WORKER_START_TIMEOUT_S):
            runner.request_stop("device sent no valid state")
            runner.join(timeout=2.0)
            raise SessionError(409, f"device {spec.device_id!r} sent no valid state: {runner.stop_reason}")
        self._save(session)
        return session

    def _pneumatic_law(self, spec: SessionCreate, *, info: dict, patient_limits: dict, simulated: bool, patient_leg: dict | None):
        """The admittance law of seed 002, its gains checked against the robust region."""
        if spec.gains is None:
            raise SessionError(422, "a session on the pneumatic rig needs admittance gains")
        if spec.assist is not None or spec.resist is not None:
            raise SessionError(422, "the pneumatic rig takes admittance gains (not assist or resist settings)")
        limits = effective_limits(device_info=info, patient_limits=patient_limits)
        t = spec.trajectory
        self._check_gains(spec, simulated=simulated, leg=patient_leg)
        if t.kind != "hold" and not (limits["x_c_m"][0] <= -abs(t.amplitude_m) and abs(t.amplitude_m) <= limits["x_c_m"][1]):
            raise SessionError(
                422, f"trajectory amplitude {t.amplitude_m} m leaves the patient's stroke range {list(limits['x_c_m'])} m"
            )
        g = spec.gains
        law = PneumaticAdmittanceSpec(
            gains=AdmittanceGains(g.K_ad_N_per_m, g.C_ad_N_s_per_m, g.M_ad_kg),
            inner_pd=self._inner_pd,
            x_c_limits_m=limits["x_c_m"],
            max_force_N=limits["max_force_N"],
            trajectory=Trajectory(t.kind, t.amplitude_m, t.frequency_hz),
            geometry=CylinderGeometry(**info["parameters"]["geometry"]),
        )
        settings = {
            "gains": g.model_dump(),
            "trajectory": t.model_dump(),
            "limits": {"x_c_m": list(limits["x_c_m"]), "max_force_N": limits["max_force_N"]},
            # Which leg the gains were checked against (None: the rig profile's).
            "stability_leg": patient_leg,
        }
        return law, settings

    def _knee_law(self, spec: SessionCreate, *, info: dict, patient_limits: dict):
        """Fuzzy OFAC (designed now for the patient), passive or resistive; every
        gain checked against eq. 36's bounds by the controller before it runs."""
        if spec.gains is not None or spec.resist is not None:
            raise SessionError(422, "the knee exoskeleton takes assist settings (not admittance gains or resist settings)")
        a = spec.assist
        design = functools.partial(knee_law_spec, mode=spec.mode, settings=a, device_info=info, patient_limits=patient_limits)
        try:
            law, design_summary = self._compute.call(design, timeout_s=DESIGN_TIMEOUT_S) if self._compute is not None else design()
        except ValueError as exc:  # InfeasibleBand, UnsafeGains, a trajectory outside the range
            raise SessionError(422, str(exc)) from None
        except ComputeUnavailable as exc:
            raise SessionError(503, str(exc)) from None
        settings = {"assist": a.model_dump(), "design": design_summary, "limits": {
            "knee_rom_rad": list(law.rom_rad), "max_torque_N_m": law.max_torque_N_m}}
        return law, settings

    def _cable_law(self, spec: SessionCreate, *, info: dict, patient_limits: dict):
        """Estimation + impedance law + exact force distribution; limits narrowed to
        the robot's and the patient's, every check before any motion."""
        if spec.gains is not None or spec.assist is not None:
            raise SessionError(422, "the cable robot takes resist settings (not admittance gains or assist settings)")
        calibration = None
        if spec.mode != "passive":  # the active modes estimate tau_p = tau_hat - tau_m_hat (eq. 18)
            from backend.calibration.service import latest_fit

            with self._db.session() as db:
                calibration = latest_fit(db, patient_id=spec.patient_id)
        try:
            law = cable_law_spec(mode=spec.mode, settings=spec.resist, device_info=info, patient_limits=patient_limits,
                                 innate_fit=calibration["fit"] if calibration else None)
        except ValueError as exc:  # GainError, LimitsError, GeometryError, ConfigError, a malformed stored fit
            raise SessionError(422, str(exc)) from None
        settings = {
            "resist": spec.resist.model_dump(),
            "limits": _cable_limits(law),
            "calibration_id": calibration["id"] if calibration else None,
        }
        return law, settings

    def _check_gains(self, spec: SessionCreate, *, simulated: bool, leg: dict | None = None) -> None:
        """Refuse gains outside the robust stable region (422 with the nearest stable ones):
        every actuator stiffness along the planned stroke and, when the patient has
        an identified leg, every corner of its +-2 standard-error box.

        ``allow_unstable_on_simulators`` lets a simulated rig run them anyway: an
        engineer's switch to show instability (and the tests that must), never
        honoured for a real device.
        """
        if simulated and self._allow_unstable_on_simulators:
            return
        g, t = spec.gains, spec.trajectory
        verdict = check_gains(
            rig=self._rig_profile,
            leg=leg["leg"] if leg else None,
            leg_std=leg["leg_std"] if leg else None,
            stroke_range_m=planned_stroke_range_m(t.kind, t.amplitude_m),
            K_ad=g.K_ad_N_per_m,
            C_ad=g.C_ad_N_s_per_m,
            M_ad=g.M_ad_kg,
        )
        if not verdict.ok:
            nearest = verdict.nearest_stable
            hint = (
                f" Nearest stable gains: K_ad = {nearest['K_ad_N_per_m']:.0f} N/m, C_ad = {nearest['C_ad_N_s_per_m']:.1f} N·s/m."
                if nearest
                else " No nearby gains are stable for this rig."
            )
            raise SessionError(422, f"{verdict.reason}{hint}")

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

    def change_gains(self, *, session_id: str, gains: PneumaticGains) -> Session:
        """Change a running session's gains, checked like those it started with.

        Raises
        ------
        SessionError
            404 unknown or not live, 409 not running, 422 outside the robust region.
        """
        session = self.get(session_id=session_id)
        if session.device_kind != "pneumatic":
            raise SessionError(422, f"live gain changes are for the pneumatic rig, not the {session.device_kind} device")
        if session.runner.state.value != "running":
            raise SessionError(409, f"session is {session.runner.state.value}, not running")
        proposed = session.spec.model_copy(update={"gains": gains})
        self._check_gains(proposed, simulated=session.simulated, leg=session.stability_leg)
        # Validated as AdmittanceGains, sent as the law's dict.
        checked = AdmittanceGains(gains.K_ad_N_per_m, gains.C_ad_N_s_per_m, gains.M_ad_kg)
        session.runner.change_gains(
            {"K_ad_N_per_m": checked.K_ad_N_per_m, "C_ad_N_s_per_m": checked.C_ad_N_s_per_m, "M_ad_kg": checked.M_ad_kg}
        )
        session.spec = proposed
        with self._db.session() as db:
            row = db.get(SessionRecord, session.id)
            if row is not None:
                row.gains = gains.model_dump()
                db.commit()
        return session

    def stop(self, *, session_id: str, estop: bool = False) -> Session:
        """Stop (or e-stop) a live session and wait for its loop to end."""
        session = self.get(session_id=session_id)
        if estop:
            session.runner.estop()
        elif not session.runner.state.finished:
            session.runner.request_stop()
        session.runner.join(timeout=2.0)
        return session

    def stop_all(self) -> None:
        for s in self.list():
            if not s.runner.state.finished:
                s.runner.request_stop("backend shutting down")
                s.runner.join(timeout=2.0)
