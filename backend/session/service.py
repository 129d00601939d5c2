"""Start, stop and look up controller sessions (one per device at a time)."""

from __future__ import annotations

import threading
import uuid
from dataclasses import dataclass, field
from datetime import datetime, timezone

import zenoh

from backend.device.service import DeviceRegistry
from backend.session.admittance import AdmittanceGains, InnerPdGains
from backend.session.worker import SessionProcess, WorkerSpec
from backend.session.schemas import DeviceFlags, SessionCreate, SessionRead, SessionStats
from backend.session.trajectory import Trajectory
from hardware.plants.pneumatic_cylinder import CylinderGeometry

__all__ = ["SessionError", "Session", "SessionManager"]

WORKER_START_TIMEOUT_S = 15.0
# Keep the stroke's last 5 mm free: x_c never asks for the end cushion.
_STROKE_MARGIN_M = 0.005


class SessionError(Exception):
    """A request the session manager refuses; ``status`` is the HTTP code."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass
class Session:
    id: str
    spec: SessionCreate
    runner: SessionProcess
    period_s: float
    started_at: datetime = field(default_factory=lambda: datetime.now(timezone.utc))
    stopped_at: datetime | None = None

    def read(self) -> SessionRead:
        """The session as the API shows it, from the worker's latest status."""
        r = self.runner
        status = r.status
        stats = status.get("stats", {})
        flags = status.get("device_flags", {})
        return SessionRead(
            id=self.id,
            device_id=self.spec.device_id,
            mode=self.spec.mode,
            state=r.state.value,
            gains=self.spec.gains,
            trajectory=self.spec.trajectory,
            period_s=self.period_s,
            started_at=self.started_at,
            stopped_at=self.stopped_at,
            stop_reason=r.stop_reason,
            realtime=bool(status.get("realtime", False)),
            stats=SessionStats(
                frames=stats.get("frames", 0),
                commands=stats.get("commands", 0),
                missed_deadlines=stats.get("missed_deadlines", 0),
                u_c_clipped=stats.get("u_c_clipped", 0),
                period_error_p50_s=stats.get("period_error_p50_s"),
                period_error_p99_s=stats.get("period_error_p99_s"),
                period_error_max_s=stats.get("period_error_max_s"),
                command_latency_p99_s=stats.get("command_latency_p99_s"),
                rejected=stats.get("rejected", {}),
            ),
            device_flags=DeviceFlags(
                safe_state=flags.get("safe_state", True),
                estop_latched=flags.get("estop_latched", False),
                watchdog_tripped=flags.get("watchdog_tripped", False),
            ),
        )


class SessionManager:
    """All sessions of this backend node, live and finished."""

    def __init__(
        self,
        *,
        zenoh_session: zenoh.Session,
        devices: DeviceRegistry,
        inner_pd: InnerPdGains,
        worker_connect: list[str],
        link_timeout_s: float = 0.5,
        history: int = 200,
    ):
        self._worker_connect = tuple(worker_connect)
        self._zenoh = zenoh_session
        self._devices = devices
        self._inner_pd = inner_pd
        self._link_timeout_s = link_timeout_s
        self._history = history
        self._sessions: dict[str, Session] = {}
        self._lock = threading.Lock()

    def create(self, *, spec: SessionCreate) -> Session:
        """Start a session.

        Raises
        ------
        SessionError
            404 for an unknown device, 409 if it is offline, busy or e-stopped,
            422 if its kind has no controller yet.
        """
        record = self._devices.get(spec.device_id)
        if record is None:
            raise SessionError(404, f"unknown device {spec.device_id!r}")
        if not record.online:
            raise SessionError(409, f"device {spec.device_id!r} is offline")
        info = self._devices.refresh_info(spec.device_id)
        if info is None:
            raise SessionError(409, f"device {spec.device_id!r} does not answer")
        if info.get("kind") != "pneumatic":
            raise SessionError(422, f"no controller for device kind {info.get('kind')!r} yet")
        if info.get("status", {}).get("estop_latched"):
            raise SessionError(409, f"device {spec.device_id!r} has its e-stop latched; re-arm it first")
        period_s = float(info["period_s"])
        geometry = CylinderGeometry(**info["parameters"]["geometry"])
        half = geometry.stroke_m / 2.0 - _STROKE_MARGIN_M
        session_id = str(uuid.uuid4())
        g, t = spec.gains, spec.trajectory
        worker = WorkerSpec(
            session_id=session_id,
            site=self._devices.site,
            device_id=spec.device_id,
            period_s=period_s,
            gains=AdmittanceGains(g.K_ad_N_per_m, g.C_ad_N_s_per_m, g.M_ad_kg),
            inner_pd=self._inner_pd,
            x_c_limits_m=(-half, half),
            trajectory=Trajectory(t.kind, t.amplitude_m, t.frequency_hz),
            geometry=geometry,
            link_timeout_s=self._link_timeout_s,
            command_window_fraction=float(info.get("command_wait_fraction", 0.5)),
            zenoh_connect=self._worker_connect,
        )
        runner = SessionProcess(spec=worker, zenoh_session=self._zenoh, on_finish=self._on_finish)
        session = Session(session_id, spec, runner, period_s)
        with self._lock:
            if record.busy_session_id is not None:
                raise SessionError(409, f"device {spec.device_id!r} is busy with session {record.busy_session_id}")
            self._devices.set_busy(spec.device_id, session_id)
            self._sessions[session_id] = session
            self._trim()
        runner.start()
        # The worker process needs about a second to start and open Zenoh.
        if not runner.wait_running(WORKER_START_TIMEOUT_S):
            runner.request_stop("device sent no valid state")
            runner.join(timeout=2.0)
            raise SessionError(409, f"device {spec.device_id!r} sent no valid state: {runner.stop_reason}")
        return session

    def _trim(self) -> None:
        finished = [s for s in self._sessions.values() if s.runner.state.finished]
        for s in finished[: max(0, len(self._sessions) - self._history)]:
            del self._sessions[s.id]

    def _on_finish(self, runner: SessionProcess) -> None:
        with self._lock:
            for s in self._sessions.values():
                if s.runner is runner:
                    s.stopped_at = datetime.now(timezone.utc)
                    self._devices.set_busy(s.spec.device_id, None)

    def get(self, *, session_id: str) -> Session:
        with self._lock:
            session = self._sessions.get(session_id)
        if session is None:
            raise SessionError(404, f"unknown session {session_id!r}")
        return session

    def list(self) -> list[Session]:
        with self._lock:
            return sorted(self._sessions.values(), key=lambda s: s.started_at, reverse=True)

    def stop(self, *, session_id: str, estop: bool = False) -> Session:
        """Stop (or e-stop) a session and wait for its loop to end."""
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
