"""A session's control loop in a process of its own.

The web server's Python work (JSON, WebSocket handshakes, validation) holds
the GIL for milliseconds at a time; a 1 kHz loop sharing a process with it
misses deadlines and trips the device's watchdog.  So each session runs its
:class:`~backend.session.runner.SessionRunner` in a worker process with its own
Zenoh session, a warm one that has opened Zenoh before the session and runs
session after session (:mod:`backend.session.worker_pool`), and talks to the
web process through

* a pipe: ``stop`` / ``estop`` / ``gains`` requests in, status dictionaries
  out (the pipe closing means the other side died: the worker stops, the
  device's watchdog does the rest);
* Zenoh: telemetry batches on ``rehab/<site>/sessions/<id>/telemetry``, which
  the web process and any remote monitor subscribe to, and events on
  ``.../events``; the session's ``control`` queryable, through which any
  backend of the mesh stops, e-stops or changes the gains of the session
  (:func:`_on_control`).

The recording is a third process (:mod:`backend.recording.process`) that
subscribes to the same Zenoh keys: writing MCAP holds the GIL for up to a
millisecond per chunk, which a 1 kHz loop in the same process cannot afford.
"""

from __future__ import annotations

import gc
import json
import logging
import math
import queue
import threading
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection

import zenoh

from backend.recording.process import RecorderProcess
from backend.session.law import LawSpec
from backend.session.runner import SessionRunner, SessionState
from backend.session.telemetry import TelemetryBuffer
from hardware.protocol import keys
from hardware.protocol.frames import (
    EstopAction,
    EstopFrame,
    TelemetryFrame,
    encode,
)
from hardware.realtime import (
    SUPPORT_PRIORITY,
    allowed_cpus,
    colocated_cpu,
    make_current_thread_normal,
    make_current_thread_realtime,
    pin_process_to_cpu,
    promote_zenoh_threads,
    shorten_gil_switch_interval,
    set_process_cpus,
    thread_ids,
)
from hardware.zenoh_config import make_config

__all__ = ["WorkerSpec", "SessionProcess", "parse_control_request"]

log = logging.getLogger(__name__)

PUBLISH_INTERVAL_S = 0.04
STATUS_INTERVAL_S = 0.25
#: How long a gain change asked over Zenoh waits for the web process's check: the knee's
#: eq. 36 check may wait up to 30 s for the compute pool (kinds.knee_exo.DESIGN_TIMEOUT_S).
GAINS_CHECK_TIMEOUT_S = 35.0
#: A live change names a few settings (the rig's three gains, the knee's two); more is no request of ours.
MAX_GAIN_NAMES = 8
CONTROL_TYPES = ("stop", "estop", "status", "gains")


@dataclass(frozen=True)
class WorkerSpec:
    """Everything a worker needs to run one session (picklable)."""

    session_id: str
    site: str
    device_id: str
    period_s: float
    law: LawSpec  # the device kind's controller, built in the worker
    link_timeout_s: float
    command_window_fraction: float
    zenoh_connect: tuple[str, ...]
    recording_path: str
    device_info: dict
    metadata: dict  # kept in the recording: ids, gains, trajectory; no personal data


def _worker_main(conn: Connection, zenoh_connect: tuple[str, ...]) -> None:
    """A warm worker: open Zenoh once, then run the sessions it is handed, one at a time.

    Messages in: ``{"type": "session", "spec": WorkerSpec}``, then requests for
    that session (``stop``, ``estop``, ``gains``, ``fault``, each with its
    ``session_id``; one for another session is a late one and is dropped).
    Messages out: ``{"type": "ready"}`` once Zenoh is open, ``{"type": "status",
    ...}`` during a session, ``{"type": "idle"}`` when it is over and cleaned up.
    The pipe closing means the web process died: the worker ends.
    """
    logging.basicConfig(level=logging.INFO, format="%(asctime)s session-worker %(levelname)s %(message)s")
    shorten_gil_switch_interval()  # the loop thread shares the GIL with the telemetry thread and Zenoh's callbacks
    cpus = allowed_cpus()
    # Opened once, before any session: a new Zenoh peer makes every peer of the
    # mesh (devices, running workers) open a link to it, which a running session
    # must not pay for at each start (docs/ARCHITECTURE.md, warm workers).
    threads_before = thread_ids()
    session = zenoh.open(make_config(mode="peer", connect=list(zenoh_connect)))
    try:
        conn.send({"type": "ready"})
        while True:
            try:
                request = conn.recv()
            except EOFError:
                break
            if request.get("type") != "session":
                continue  # a late request for a session that has ended
            ended = _run_session(request["spec"], session, conn, threads_before)
            if ended == "backend gone":
                break
            set_process_cpus(cpus)  # the next session's device may be on another CPU
            conn.send({"type": "idle"})
    except (BrokenPipeError, OSError):
        pass
    finally:
        session.close()
        conn.close()


def _run_session(spec: WorkerSpec, session: zenoh.Session, conn: Connection, threads_before: set[int]) -> str:
    """Run one session on this worker's Zenoh session; return ``"backend gone"`` if the pipe closed."""
    # Start-up (building the law, the GC pass) at the normal policy: at FIFO it
    # would hold the CPUs away from the running sessions' frames (hardware.realtime).
    make_current_thread_normal()
    # Beside a simulated device on this machine, on its CPU: a stall of that CPU
    # (the host's, see hardware.realtime) then stops both, not the worker alone.
    cpu = colocated_cpu(spec.device_info)
    if cpu is not None and pin_process_to_cpu(cpu):
        log.info("session on %s: on CPU %d, beside its device", spec.device_id, cpu)
    runner = SessionRunner(
        session=session,
        site=spec.site,
        device_id=spec.device_id,
        period_s=spec.period_s,
        law=spec.law.build(spec.period_s),
        kind=spec.law.kind,
        channels=spec.law.channels,
        session_id=spec.session_id,
        link_timeout_s=spec.link_timeout_s,
        command_window_fraction=spec.command_window_fraction,
        events_key=keys.session_key(spec.site, spec.session_id, "events"),
    )
    telemetry_pub = session.declare_publisher(keys.session_key(spec.site, spec.session_id, "telemetry"))
    # Gain changes asked over Zenoh, (query, gains): this loop hands them to the web process to check.
    gain_queries: queue.SimpleQueue = queue.SimpleQueue()
    # Any backend of the mesh may stop, e-stop or change the gains of this session (its user checked there).
    control = session.declare_queryable(keys.session_key(spec.site, spec.session_id, "control"),
                                        lambda query: _on_control(query, runner, spec, gain_queries))
    # Sent to the web process, not answered yet: request id -> (query, deadline on time.monotonic()).
    gains_asked: dict[int, tuple[zenoh.Query, float]] = {}
    gains_request_id = 0
    gc.collect()
    gc.freeze()  # what exists now lives as long as the session: keep it out of GC passes
    promote_zenoh_threads(started_since=threads_before)  # they carry the state and command frames
    # This thread shares the GIL with the loop: at a low priority it could be
    # preempted while holding it, and the loop would wait behind the CPU hogs.
    make_current_thread_realtime(SUPPORT_PRIORITY)
    runner.start()  # its loop thread makes itself real-time, above Zenoh's
    cursor, seq, last_status, last_state = 0, 0, 0.0, None
    outcome = "ended"
    try:
        while True:
            try:
                request = conn.recv() if conn.poll(PUBLISH_INTERVAL_S) else None
            except (EOFError, OSError):
                # No release: the device must see its controller lost. A killed web process's
                # end of the pipe reads as EOF, or as a reset when it died with statuses unread.
                request = {"type": "stop", "reason": "backend process gone", "release": False,
                           "session_id": spec.session_id}
                outcome = "backend gone"
            if request is not None:
                kind = request.get("type")
                if request.get("session_id") != spec.session_id:
                    pass  # for an earlier session of this worker
                elif kind == "gains":
                    runner.change_gains(dict(request["gains"]))
                elif kind == "gains_answer":  # after the "gains" it let through, if it did: the law has them
                    asked = gains_asked.pop(request.get("request_id"), None)
                    if asked is not None:
                        _reply(asked[0], spec, {**_status_reply(runner, spec), **request["answer"]})
                elif kind == "estop":
                    runner.estop(request.get("reason", "e-stop pressed"))
                elif kind == "stop":
                    runner.request_stop(request.get("reason", "stopped by user"), release=request.get("release", True))
                elif kind == "fault":
                    runner.fault(request.get("reason", "fault"))
            finished = runner.state.finished
            rows, cursor = runner.telemetry.since(cursor)
            if len(rows):
                seq += 1
                telemetry_pub.put(encode(TelemetryFrame(seq, time.time_ns(), rows)))
            now = time.monotonic()
            # One at a time: two checked at once could reach the law and the row in different orders.
            query, gains = _next_gain_query(gain_queries) if outcome != "backend gone" and not finished and not gains_asked \
                else (None, None)
            if query is not None:
                # Checked by the web process exactly as a change asked there (SessionManager.change_gains).
                gains_request_id += 1
                gains_asked[gains_request_id] = (query, now + GAINS_CHECK_TIMEOUT_S)
                try:
                    conn.send({"type": "gains_request", "session_id": spec.session_id,
                               "request_id": gains_request_id, "gains": gains})
                except (BrokenPipeError, OSError):
                    runner.request_stop("backend process gone", release=False)
                    outcome = "backend gone"
            for request_id in [i for i, (_, deadline) in gains_asked.items() if now > deadline]:
                _reply(gains_asked.pop(request_id)[0], spec, {
                    "ok": False, "status": 503, "error": "the backend running the session did not check the gains in time "
                                                         "(it may still take them: read the session's gains again)"})
            if outcome != "backend gone" and (finished or runner.state != last_state or now - last_status >= STATUS_INTERVAL_S):
                last_state, last_status = runner.state, now
                try:
                    conn.send({"type": "status", "session_id": spec.session_id, **runner.status()})
                except (BrokenPipeError, OSError):
                    runner.request_stop("backend process gone", release=False)
                    outcome = "backend gone"
            if finished:
                break
    finally:
        runner.request_stop("worker exiting")
        runner.join(timeout=2.0)
        telemetry_pub.undeclare()
        control.undeclare()
        # Gain changes not taken before the end: refused as on a session that is not running.
        unanswered = [query for query, _ in gains_asked.values()]
        while True:
            try:
                unanswered.append(gain_queries.get_nowait()[0])
            except queue.Empty:
                break
        for query in unanswered:
            _reply(query, spec, {"ok": False, "status": 409, "error": f"session is {runner.state.value}, not running"})
        gc.unfreeze()  # this session's objects may be collected again
    return outcome


def _next_gain_query(gain_queries: queue.SimpleQueue) -> tuple[zenoh.Query | None, dict | None]:
    try:
        return gain_queries.get_nowait()
    except queue.Empty:
        return None, None


def parse_control_request(payload: bytes | None) -> dict:
    """A ``control`` query's payload as a request: its ``type`` and, for a stop or an e-stop, ``reason``.

    A ``gains`` request keeps only its ``gains``: a small dictionary of names
    to finite numbers. Whether they are gains the session may take (the
    kind's schema, its stability region) is the web process's check, not this.

    Parameters
    ----------
    payload : bytes or None
        The query's JSON; none asks for the status.

    Returns
    -------
    dict
        ``{"type": "stop" | "estop" | "status", "reason": str}`` or
        ``{"type": "gains", "gains": {name: float}}``.

    Raises
    ------
    ValueError
        Not a JSON object, an unknown type, or gains that are not a few named numbers.

    Examples
    --------
    >>> parse_control_request(b'{"type": "gains", "gains": {"K_ad_N_per_m": 8000}}')
    {'type': 'gains', 'gains': {'K_ad_N_per_m': 8000.0}}
    >>> parse_control_request(None)
    {'type': 'status', 'reason': ''}
    """
    request = json.loads(payload) if payload else {}
    if not isinstance(request, dict):
        raise ValueError("a control request is a JSON object")
    kind = request.get("type", "status")
    if kind not in CONTROL_TYPES:
        raise ValueError(f"unknown request {kind!r}")
    if kind != "gains":
        return {"type": kind, "reason": str(request.get("reason", ""))[:200]}
    gains = request.get("gains")
    if not isinstance(gains, dict) or not 0 < len(gains) <= MAX_GAIN_NAMES:
        raise ValueError(f"gains must be an object of 1 to {MAX_GAIN_NAMES} named numbers")
    checked = {}
    for name, value in gains.items():
        # bool is an int to Python, and no gain of ours.
        if len(name) > 40 or isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"gain {name[:40]!r} is not a finite number")
        checked[name] = float(value)
    return {"type": "gains", "gains": checked}


def _status_reply(runner: SessionRunner, spec: WorkerSpec) -> dict:
    """The session's status with what a backend that does not run it needs to stream it
    (its site, device, period and channels: backend.session.remote_stream)."""
    return {"ok": True, "site": spec.site, "device_id": spec.device_id, "period_s": spec.period_s,
            "channels": list(spec.law.channels), "viewer_channels": list(spec.law.viewer_channels),
            **runner.status()}


def _reply(query: zenoh.Query, spec: WorkerSpec, answer: dict) -> None:
    """Answer a ``control`` query, then finalise it (a gain change's is answered after its callback returned)."""
    try:
        payload = json.dumps(answer, default=float)  # numpy scalars of a refusal's nearest setting
    except (TypeError, ValueError) as exc:
        payload = json.dumps({"ok": False, "status": 503, "error": f"unreadable answer ({exc})"})
    try:
        # On the session's own key, not the query's (rehab/*/sessions/<id>/control from a backend
        # that does not know the site): a router's ACL checks a reply by its key, per site.
        query.reply(keys.session_key(spec.site, spec.session_id, "control"), payload.encode())
    except Exception as exc:  # the asking backend gave up, or the session closed: nobody to tell
        log.debug("control reply not sent: %s", exc)
    finally:
        query.drop()


def _on_control(query: zenoh.Query, runner: SessionRunner, spec: WorkerSpec,
                gain_queries: queue.SimpleQueue) -> None:
    """The session's ``control`` queryable (:func:`parse_control_request`): stop, e-stop, status or gains.

    The backend that asks has checked its user may (the records are shared).
    A stop, an e-stop or a status is answered here at once with the session's
    status after the request was taken (:func:`_status_reply`).

    A gain change is not checked here but by the web process that runs the
    session, with the very code of a change asked there
    (``SessionManager.change_gains``): the check needs the kind's context (the
    rig's stability profile, the simulator switch, the compute pool for the
    knee's eq. 36), and the rig's robust-region check holds the GIL for 1-15 ms,
    which the 1 kHz loop of this process cannot spare. So the query waits in
    ``gain_queries``; the session's loop sends it up the pipe (one at a time:
    the law and the row take changes in one order), and answers it
    when the web process has answered: with the status and the settings taken
    (sent down the pipe first, so the law has them), or with the refusal's
    HTTP status and message (422 outside the region, 409 not running). Gains
    outside the region never reach the law.
    """
    try:
        request = parse_control_request(query.payload.to_bytes() if query.payload is not None else None)
        kind, reason = request["type"], request.get("reason", "")
        if kind == "gains":
            gain_queries.put((query, request["gains"]))
            return  # answered by the session's loop (_run_session)
        if kind == "stop":
            runner.request_stop(reason or "stopped from another backend")
        elif kind == "estop":
            runner.estop(reason or "e-stop from another backend")
        reply = _status_reply(runner, spec)
    except (ValueError, TypeError, AttributeError) as exc:
        reply = {"ok": False, "error": str(exc)}
    _reply(query, spec, reply)


class SessionProcess:
    """The web process's handle on a session worker.

    It mirrors the runner's interface (``state``, ``stop_reason``,
    ``telemetry``, ``request_stop``, ``estop``, ``wait_running``, ``join``)
    from the status messages and telemetry the worker sends.
    """

    def __init__(self, *, spec: WorkerSpec, zenoh_session: zenoh.Session, pool, recorders=None, on_finish=None,
                 on_gains_request=None):
        self.spec = spec
        # on_gains_request(process, request_id, gains): a gain change another backend asked the
        # worker for; it checks them and calls answer_gains (SessionManager; None: refused).
        self.on_gains_request = on_gains_request
        self.pool = pool  # backend.session.worker_pool.WorkerPool: where the worker comes from and goes back
        self.recorders = recorders  # backend.recording.process.RecorderPool, or None: a recorder of its own
        self.period_s = spec.period_s
        self.zenoh = zenoh_session
        self.on_finish = on_finish
        self.state = SessionState.STARTING
        self.stop_reason: str | None = None
        self.status: dict = {}
        self.telemetry = TelemetryBuffer(
            spec.law.channels, capacity=max(2000, int(20.0 / spec.period_s)), viewer_channels=spec.law.viewer_channels
        )
        self.telemetry_rejects = 0
        # Live EMG for the viewers (knee exoskeleton): filtered here, in the web process.
        self.emg = None  # backend.emg.live.EmgRelay
        self._running = threading.Event()
        self._finished = threading.Event()
        self._send_lock = threading.Lock()
        self._conn = None  # the worker's pipe, from start() on
        self.start_timings: dict[str, float] = {}  # s per step of start(), for the start's log line
        self.started_at = time.perf_counter()

    def start(self) -> None:
        """Start the recorder process, then (once it listens) the worker.

        Raises
        ------
        RuntimeError
            If the recorder does not come up: no session runs unrecorded.
        """
        spec = self.spec
        t0 = time.perf_counter()
        self.recorder = RecorderProcess(
            path=spec.recording_path,
            session_id=spec.session_id,
            site=spec.site,
            device_id=spec.device_id,
            device_kind=spec.device_info.get("kind", "pneumatic"),
            metadata=spec.metadata,
            zenoh_connect=spec.zenoh_connect,
            samples_info=spec.device_info.get("samples"),  # names the DAQ blocks' channels (the rig's identification set-up)
            # No therapy goes on unrecorded: a recording that fails (a full disk) ends the session.
            on_failure=lambda reason: self.fault(f"recording failed: {reason}"),
            pool=self.recorders,
        )
        self.recorder.start()
        t1 = time.perf_counter()
        self._telemetry_sub = self.zenoh.declare_subscriber(
            keys.session_key(self.spec.site, self.spec.session_id, "telemetry"), self._on_telemetry
        )
        if spec.device_info.get("kind") == "knee_exo":
            from backend.emg.live import EmgRelay  # scipy: the web process needs it, the loop's process not

            self.emg = EmgRelay.for_device(spec.device_info)  # listens once the loop runs (see _read_status)
        try:
            self._worker = self.pool.acquire()
        except RuntimeError:
            self.recorder.stop()
            raise
        self._conn = self._worker.conn
        self._send({"type": "session", "spec": spec})
        self.started_at = time.perf_counter()
        self.start_timings = {"recorder": t1 - t0, "worker": self.started_at - t1}
        self._reader = threading.Thread(target=self._read_status, name="session-status", daemon=True)
        self._reader.start()
        if self.recorder.failure is not None:  # failed before the worker could be told
            self.fault(f"recording failed: {self.recorder.failure}")

    def _on_telemetry(self, sample: zenoh.Sample) -> None:
        if not self.telemetry.extend_from_frame(sample.payload.to_bytes()):
            self.telemetry_rejects += 1

    def _read_status(self) -> None:
        while True:
            try:
                status = self._conn.recv()
            except (EOFError, OSError):
                break
            if status.get("session_id") != self.spec.session_id:
                continue
            if status.get("type") == "gains_request":
                self._gains_requested(status["request_id"], status["gains"])
                continue
            if status.get("type") != "status":
                continue
            self.status = status
            self.state = SessionState(status["state"])
            self.stop_reason = status["stop_reason"]
            if self.state == SessionState.RUNNING:
                if self.emg is not None and not self._running.is_set():
                    # From the loop's start on, so the EMG's time axis starts with the
                    # telemetry's (within one status interval).
                    self.emg.start(self.zenoh, keys.device_key(self.spec.site, self.spec.device_id, "emg"))
                self._running.set()
            if self.state.finished:
                break
        clean = self.state.finished and self._wait_idle()
        with self._send_lock:
            self._conn = None  # the pipe is the next session's now: nothing more from this one
        if clean:
            self.pool.release(self._worker)
        else:
            self.pool.discard(self._worker)
        if not self.state.finished:
            self.state = SessionState.FAULTED
            self.stop_reason = f"session worker exited (code {self._worker.process.exitcode})"
        try:
            self._telemetry_sub.undeclare()
        except Exception:  # the Zenoh session may already be closed at shutdown
            pass
        if self.emg is not None:
            self.emg.stop()
        self.recorder.stop()  # after the worker: its last frames and events are in
        self._running.set()
        if self.on_finish is not None:
            self.on_finish(self)
        self._finished.set()

    def _gains_requested(self, request_id: int, gains: dict) -> None:
        if self.on_gains_request is None:
            self.answer_gains(request_id, {"ok": False, "status": 409,
                                           "error": "this session takes no gain change from another backend"})
            return
        # In a thread of its own: the check may wait for the compute pool, the statuses may not.
        threading.Thread(target=self.on_gains_request, args=(self, request_id, gains), name="session-gains",
                         daemon=True).start()

    def answer_gains(self, request_id: int, answer: dict) -> None:
        """Answer a gain change the worker was asked for over Zenoh (after :meth:`change_gains`, if taken).

        Parameters
        ----------
        request_id : int
            The worker's id of the request.
        answer : dict
            JSON-ready: ``{"ok": True, ...}`` or ``{"ok": False, "status": int, "error": str, ...}``.
        """
        self._send({"type": "gains_answer", "request_id": request_id, "answer": answer})

    def _wait_idle(self, timeout_s: float = 5.0) -> bool:
        """After the last status: wait for the worker's ``idle`` (cleaned up, ready for another session)."""
        deadline = time.monotonic() + timeout_s
        try:
            while self._conn.poll(max(0.0, deadline - time.monotonic())):
                if self._conn.recv().get("type") == "idle":
                    return True
        except (EOFError, OSError):
            pass
        return False

    def _send(self, message: dict) -> None:
        with self._send_lock:
            conn = self._conn
            if conn is None:
                return  # not started yet (start() passes on a recording failure itself)
            try:
                conn.send({"session_id": self.spec.session_id, **message})
            except (BrokenPipeError, OSError):
                pass  # the worker is gone; its exit is reported by the reader

    def request_stop(self, reason: str = "stopped by user") -> None:
        self._send({"type": "stop", "reason": reason})

    def fault(self, reason: str) -> None:
        """End the session as faulted, e.g. when its recording can no longer be written."""
        self._send({"type": "fault", "reason": reason})

    def change_gains(self, gains: dict[str, float]) -> None:
        """Send new gains (already checked) to the law in the worker."""
        self._send({"type": "gains", "gains": dict(gains)})

    def estop(self, reason: str = "e-stop pressed") -> None:
        """Latch the device's e-stop from here at once (not via the worker), then stop."""
        frame = EstopFrame(1, time.time_ns(), EstopAction.TRIGGER, 0)
        self.zenoh.put(
            keys.device_key(self.spec.site, self.spec.device_id, "estop"),
            encode(frame),
            priority=zenoh.Priority.REAL_TIME,
            express=True,
        )
        self._send({"type": "estop", "reason": reason})

    def wait_running(self, timeout_s: float) -> bool:
        return self._running.wait(timeout_s) and self.state == SessionState.RUNNING

    def join(self, timeout: float | None = None) -> None:
        self._finished.wait(timeout)
