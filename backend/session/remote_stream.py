"""The live stream of a session that another backend of the mesh runs.

A backend streams the sessions it runs from its own worker's telemetry
(:class:`~backend.session.worker.SessionProcess`). A session run by another
backend of the mesh (the shared records say it is live) is followed over Zenoh
instead, from what that session's worker publishes for anyone:

* its telemetry batches, ``rehab/<site>/sessions/<id>/telemetry``;
* its events (``start``, ``stop``, ``estop``, ``fault`` ...), ``.../events``,
  which tell the end at once, and a ``gain_change`` (counted in
  ``gain_changes``: the stream then reads the session's row again, which holds
  the settings the running backend let through);
* its ``control`` queryable, asked for the ``status`` once a second: state,
  stop reason, the loop's counters, the device's flags, and what a viewer needs
  to draw the samples (``channels``, ``viewer_channels``, ``period_s``, ``site``).

All three are found at whichever site runs the session
(:func:`hardware.protocol.keys.session_key_any_site`; session ids are UUIDs).
One :class:`RemoteSession` per session and backend serves all of that
backend's viewers of it (:class:`RemoteSessions`), so ten viewers cost the
worker one subscriber and one status query a second, not ten.

The relay holds nothing of the patient but the samples it passes on; the
access check (the user may see the patient) is the view's, as for a local
session.
"""

from __future__ import annotations

import json
import logging
import threading
import time

import zenoh

from backend.device.service import ask_json
from backend.session.schemas import DeviceFlags, SessionRead, SessionStats
from backend.session.telemetry import TelemetryBuffer
from hardware.protocol import keys

__all__ = ["RemoteSession", "RemoteSessions", "remote_sessions", "STATUS_INTERVAL_S", "LOST_AFTER_S"]

log = logging.getLogger(__name__)

#: How often the relay asks the session's worker for its status [s] (the local stream's status rate).
STATUS_INTERVAL_S = 1.0
#: How long one status query may wait for the worker's answer [s].
ANSWER_TIMEOUT_S = 2.0
#: No answer from the worker for this long, and no end seen: the session is lost to this backend [s].
LOST_AFTER_S = 6.0
#: The events that end a session, and the state each ends it in (backend.session.runner._finish).
END_EVENTS = {"stop": "stopped", "estop": "estopped", "fault": "faulted"}
FINISHED_STATES = frozenset(("stopped", "estopped", "faulted"))

_STATS_DEFAULTS = {
    "frames": 0, "commands": 0, "missed_deadlines": 0, "late_commands": 0, "u_c_clipped": 0, "period_error_p50_s": None,
    "period_error_p99_s": None, "period_error_max_s": None, "command_latency_p99_s": None, "rejected": {},
}


class RemoteSession:
    """A session another backend runs, followed over Zenoh for this backend's viewers.

    Parameters
    ----------
    zenoh_session : zenoh.Session
        This backend's Zenoh session.
    session_id : str
    status : dict
        The worker's first answer to ``{"type": "status"}`` on its ``control``
        queryable: ``period_s`` and ``channels`` (and ``viewer_channels``,
        ``site``) besides the status itself.

    Raises
    ------
    ValueError
        If ``status`` lacks the channels or the period (a worker that does not
        tell them cannot be drawn).

    Notes
    -----
    ``telemetry`` holds what arrived since the relay started: a viewer of a
    remote session gets no 10 s backlog from before (the local stream does).
    """

    def __init__(self, zenoh_session: zenoh.Session, *, session_id: str, status: dict):
        channels = tuple(status.get("channels") or ())
        if not channels or not status.get("period_s"):
            raise ValueError("the session's worker does not tell its channels and period")
        self.session_id = keys.validate_name(session_id)
        self.zenoh = zenoh_session
        self.period_s = float(status["period_s"])
        self.site = status.get("site")
        self.device_id = status.get("device_id")
        self.telemetry = TelemetryBuffer(channels, capacity=max(2000, int(20.0 / self.period_s)),
                                         viewer_channels=tuple(status.get("viewer_channels") or channels))
        self.status = status  # the latest answer
        self.telemetry_rejects = 0
        self.lost = False  # the worker stopped answering before any end was seen
        self.gain_changes = 0  # gain_change events seen: the row's settings changed
        self.viewers = 0  # kept by RemoteSessions
        self._end: tuple[str, str | None] | None = None  # (state, reason) from an end event
        self._last_answer = time.monotonic()
        self._closed = threading.Event()
        self._wake = threading.Event()
        self._subscribers: list = []
        self._poller: threading.Thread | None = None

    # -- what the view reads ---------------------------------------------------
    @property
    def state(self) -> str:
        """The session's state as last heard: from its status, or its end event if that came first."""
        state = str(self.status.get("state", "running"))
        if state not in FINISHED_STATES and self._end is not None:
            return self._end[0]
        return state

    @property
    def stop_reason(self) -> str | None:
        if self.status.get("state") in FINISHED_STATES or self._end is None:
            return self.status.get("stop_reason")
        return self._end[1]

    @property
    def finished(self) -> bool:
        """The session ended (or was lost): nothing more will come."""
        return self.lost or self.state in FINISHED_STATES

    def read(self, base: SessionRead) -> SessionRead:
        """``base`` (the session's row, :func:`~backend.session.service.read_record`) with the live status over it.

        Parameters
        ----------
        base : SessionRead
            What the records say: patient, device, mode, settings, start.

        Returns
        -------
        SessionRead
            As the running backend's own stream would show it: state, stop
            reason, period, counters and the device's flags from the worker.
        """
        status = self.status
        flags = status.get("device_flags") or {}
        return base.model_copy(update={
            "state": self.state,
            "stop_reason": self.stop_reason,
            "period_s": self.period_s,
            "realtime": bool(status.get("realtime", False)),
            "stats": SessionStats.model_validate({**_STATS_DEFAULTS, **(status.get("stats") or {})}),
            "device_flags": DeviceFlags(
                safe_state=bool(flags.get("safe_state", True)),
                estop_latched=bool(flags.get("estop_latched", False)),
                watchdog_tripped=bool(flags.get("watchdog_tripped", False)),
            ),
        })

    # -- lifecycle -------------------------------------------------------------
    def start(self) -> None:
        """Subscribe to the session's telemetry and events, and start asking for its status."""
        for topic, callback in (("telemetry", self._on_telemetry), ("events", self._on_event)):
            self._subscribers.append(
                self.zenoh.declare_subscriber(keys.session_key_any_site(self.session_id, topic), callback))
        self._poller = threading.Thread(target=self._poll, name="remote-session-status", daemon=True)
        self._poller.start()

    def close(self) -> None:
        """Stop following the session (the last viewer left, or it ended)."""
        self._closed.set()
        self._wake.set()
        for subscriber in self._subscribers:
            try:
                subscriber.undeclare()
            except Exception:  # the Zenoh session may already be closed at shutdown
                pass
        self._subscribers.clear()

    # -- Zenoh -----------------------------------------------------------------
    def _on_telemetry(self, sample: zenoh.Sample) -> None:
        if not self.telemetry.extend_from_frame(sample.payload.to_bytes()):
            self.telemetry_rejects += 1

    def _on_event(self, sample: zenoh.Sample) -> None:
        try:
            event = json.loads(sample.payload.to_bytes())
        except ValueError:
            return
        kind = event.get("kind") if isinstance(event, dict) else None
        if kind == "gain_change":
            self.gain_changes += 1
        state = END_EVENTS.get(kind)
        if state is not None and self._end is None:
            reason = event.get("reason")
            self._end = (state, str(reason)[:255] if reason is not None else None)
            self._wake.set()  # the final status (counters, flags) at once

    def _poll(self) -> None:
        request = {"type": "status"}
        key = keys.session_key_any_site(self.session_id, "control")
        while not self._closed.is_set():
            try:
                answer = ask_json(self.zenoh, key, request, timeout_s=ANSWER_TIMEOUT_S)
            except Exception:  # the Zenoh session closed (shutdown)
                return
            now = time.monotonic()
            if answer is not None and answer.get("ok"):
                self.status, self._last_answer = answer, now
            elif self._end is not None:
                pass  # ended, and its worker took its queryable away: the end event is the last word
            elif now - self._last_answer > LOST_AFTER_S:
                log.warning("session %s: its worker has not answered for %.0f s", self.session_id, now - self._last_answer)
                self.lost = True
            if self.finished:
                return
            self._wake.wait(STATUS_INTERVAL_S)
            self._wake.clear()


class RemoteSessions:
    """This backend's relays of sessions that other backends run: one per session, shared by its viewers.

    Parameters
    ----------
    zenoh_session : zenoh.Session
        This backend's Zenoh session.
    """

    def __init__(self, zenoh_session: zenoh.Session):
        self.zenoh = zenoh_session
        self._relays: dict[str, RemoteSession] = {}
        self._lock = threading.Lock()

    def acquire(self, *, session_id: str, timeout_s: float = ANSWER_TIMEOUT_S) -> RemoteSession | None:
        """The relay of ``session_id`` for one more viewer, started if it is the first.

        Blocks up to ``timeout_s`` on the worker's first status: call it off the
        event loop. The caller has checked the user may see the session, and
        gives the relay back with :meth:`release`.

        Returns
        -------
        RemoteSession or None
            None if no worker of the mesh answers for the session (it ended, or
            its backend is gone), or its answer names no channels.
        """
        with self._lock:
            relay = self._relays.get(session_id)
            if relay is not None and not relay.finished:
                relay.viewers += 1
                return relay
        try:
            status = ask_json(self.zenoh, keys.session_key_any_site(session_id, "control"), {"type": "status"},
                              timeout_s=timeout_s)
        except ValueError:  # not a session id
            return None
        if status is None or not status.get("ok") or status.get("state") in FINISHED_STATES:
            return None
        try:
            fresh = RemoteSession(self.zenoh, session_id=session_id, status=status)
        except ValueError as exc:
            log.warning("session %s: not streamed from here (%s)", session_id, exc)
            return None
        with self._lock:
            relay = self._relays.get(session_id)
            if relay is None or relay.finished:  # else another viewer's start won meanwhile: share it
                relay = self._relays[session_id] = fresh
                relay.start()
            relay.viewers += 1
            return relay

    def release(self, relay: RemoteSession) -> None:
        """One viewer of ``relay`` left; the last one closes it."""
        with self._lock:
            relay.viewers -= 1
            if relay.viewers > 0:
                return
            if self._relays.get(relay.session_id) is relay:
                del self._relays[relay.session_id]
        relay.close()

    def __len__(self) -> int:
        with self._lock:
            return len(self._relays)


def remote_sessions(app) -> RemoteSessions:
    """The app's :class:`RemoteSessions` (made with the first remote viewer: app.py knows nothing of it)."""
    relays = getattr(app.state, "remote_sessions", None)
    if relays is None:
        relays = app.state.remote_sessions = RemoteSessions(app.state.zenoh)
    return relays
