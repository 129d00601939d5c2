"""The real-time part of a session: one thread closing the loop at the device period.

The thread is woken by each state frame from the device (so the command that
answers state ``n`` reaches the device inside period ``n``, as seed 002's
discrete model assumes) and watches a monotonic clock: an interval between
frames that is off the period is a period error, a command that leaves after
the device's waiting window is a missed deadline, and no valid state frame for
``link_timeout_s`` is a lost link that faults the session.

It runs inside a session worker process (:mod:`backend.session.worker`), never
in the web server's process, whose GIL and garbage would cost it deadlines.
"""

from __future__ import annotations

import enum
import json
import logging
import math
import threading
import time
import zlib
from dataclasses import dataclass, field

import zenoh

from backend.session.histogram import DurationHistogram
from backend.session.law import ControlLaw, LawFault
from backend.session.telemetry import TelemetryBuffer
from hardware.protocol import keys
from hardware.realtime import make_current_thread_realtime
from hardware.protocol.frames import (
    CommandFlags,
    CommandFrame,
    EstopAction,
    EstopFrame,
    StateFlags,
    StateFrame,
    encode,
)
from hardware.protocol.schemas import COMMAND_SCHEMAS, STATE_SCHEMAS
from hardware.protocol.validate import FrameValidator

__all__ = ["SessionState", "LoopStats", "SessionRunner"]

log = logging.getLogger(__name__)


class SessionState(str, enum.Enum):
    STARTING = "starting"
    RUNNING = "running"
    STOPPED = "stopped"
    ESTOPPED = "estopped"
    FAULTED = "faulted"

    @property
    def finished(self) -> bool:
        return self in (SessionState.STOPPED, SessionState.ESTOPPED, SessionState.FAULTED)


@dataclass
class LoopStats:
    """Timing and validity counters of a session's loop."""

    frames: int = 0
    commands: int = 0
    # A missed deadline is a state frame that got no command (lost, or rejected by the
    # validator) or a command sent more than the command window after its state was
    # stamped (late_commands: the device still takes it if it answers one of its last
    # two states, hardware.node.runtime).
    missed_deadlines: int = 0
    late_commands: int = 0
    # Commands clipped to the command schema's ranges (a law's output out of range).
    u_c_clipped: int = 0
    # Histograms, not sample lists: no garbage and no sorting inside the loop's process.
    period_error: DurationHistogram = field(default_factory=DurationHistogram)
    command_latency: DurationHistogram = field(default_factory=DurationHistogram)

    def as_dict(self) -> dict:
        """JSON-ready summary (seconds)."""
        return {
            "frames": self.frames,
            "commands": self.commands,
            "missed_deadlines": self.missed_deadlines,
            "late_commands": self.late_commands,
            "u_c_clipped": self.u_c_clipped,
            "period_error_p50_s": self.period_error.percentile_s(50),
            "period_error_p99_s": self.period_error.percentile_s(99),
            "period_error_max_s": self.period_error.max_s if self.period_error.count else None,
            "command_latency_p99_s": self.command_latency.percentile_s(99),
        }


class SessionRunner:
    """Run one session's control loop: a device's state frames in, a law's commands out.

    Parameters
    ----------
    session : zenoh.Session
        The backend's Zenoh session.
    site, device_id : str
    period_s : float
        The device's control period (from its info).
    law : ControlLaw
        The device kind's controller (:mod:`backend.session.law`).
    kind : str
        The device kind: the state and command schemas.
    channels : tuple of str
        Names of the law's telemetry samples.
    session_id : str
        Its CRC-32 tags the command frames so the device knows whose they are.
    link_timeout_s : float
        No valid state frame for this long faults the session.
    command_window_fraction : float
        The device waits this share of the period for a command (its
        ``command_wait_fraction``); a later command is a missed deadline.
    events_key : str, optional
        Where the loop publishes its events (start, stop, e-stop, fault, gain
        change) as JSON, for the session's recorder process and any monitor.
    """

    def __init__(
        self,
        *,
        session: zenoh.Session,
        site: str,
        device_id: str,
        period_s: float,
        law: ControlLaw,
        kind: str,
        channels: tuple[str, ...],
        session_id: str,
        link_timeout_s: float = 0.5,
        command_window_fraction: float = 0.5,
        events_key: str | None = None,
    ):
        self.zenoh = session
        self.site = site
        self.device_id = device_id
        self.period_s = period_s
        self.law = law
        # A law may mark its commands (the identification law's force references: CommandFlags.FORCE).
        self._command_flags = int(getattr(law, "command_flags", 0))
        self.session_tag = zlib.crc32(session_id.encode())
        self.link_timeout_s = max(link_timeout_s, 5 * period_s)
        self.command_window_s = command_window_fraction * period_s
        self.events_key = events_key
        self.realtime = False  # set by the loop thread: did it get SCHED_FIFO?
        self.state = SessionState.STARTING
        self.stop_reason: str | None = None
        self.device_flags = StateFlags.NONE
        self.stats = LoopStats()
        self.telemetry = TelemetryBuffer(channels, capacity=max(2000, int(20.0 / period_s)))
        self.state_validator = FrameValidator(STATE_SCHEMAS[kind], StateFrame, max_age_s=max(3 * period_s, 0.005))
        self._command_limits = tuple((c.minimum, c.maximum) for c in COMMAND_SCHEMAS[kind].channels)
        self._stop_request: tuple[SessionState, str] | None = None
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._command_seq = 0
        self._last_command: CommandFrame | None = None  # answered at the end by a RELEASE
        self._running = threading.Event()
        self._pending_gains = None

    # -- control ---------------------------------------------------------------
    def start(self) -> None:
        key = lambda topic: keys.device_key(self.site, self.device_id, topic)  # noqa: E731
        self._command_pub = self.zenoh.declare_publisher(
            key("command"), congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.REAL_TIME, express=True
        )
        # A ring channel, not a Python callback: frames reach the loop thread without
        # a Zenoh thread first having to win the GIL from the web server.
        self._state_key = key("state")
        self._state_sub = self.zenoh.declare_subscriber(self._state_key, zenoh.handlers.RingChannel(256))
        self._last_valid = time.monotonic()
        self._thread = threading.Thread(target=self._run, name=f"session-{self.device_id}", daemon=True)
        self._thread.start()
        self._monitor = threading.Thread(target=self._watch_link, name=f"session-{self.device_id}-link", daemon=True)
        self._monitor.start()

    def change_gains(self, gains: dict[str, float]) -> None:
        """Take new gains at the next period (already checked by the caller).

        The loop thread hands them to the law between two periods (the
        admittance law keeps its filter memory, so the change is bumpless).
        """
        with self._lock:
            self._pending_gains = gains

    def request_stop(self, reason: str = "stopped by user", *, release: bool = True) -> None:
        """Ask the loop to stop. With ``release`` its last command tells the device to go to
        its safe state at once (a normal end); without, the device falls to it by its watchdog
        (the backend is gone: the device must see a lost controller, as it would on a host's crash)."""
        with self._lock:
            if self._stop_request is None:
                self._stop_request = (SessionState.STOPPED, reason, release)
        self._wake()

    def fault(self, reason: str) -> None:
        """End the loop as faulted (something the session needs failed, its recording say)."""
        self._fault(reason)
        self._wake()

    def estop(self, reason: str = "e-stop pressed") -> None:
        """Latch the device's e-stop at once, then end the loop."""
        frame = EstopFrame(1, time.time_ns(), EstopAction.TRIGGER, self.session_tag)
        # A plain put, not a declared publisher: it must work after the loop ended too.
        self.zenoh.put(
            keys.device_key(self.site, self.device_id, "estop"), encode(frame), priority=zenoh.Priority.REAL_TIME, express=True
        )
        with self._lock:
            if not self.state.finished:
                self._stop_request = (SessionState.ESTOPPED, reason)
        self._wake()

    def status(self) -> dict:
        """JSON-ready state, stop reason, counters and device flags."""
        flags = self.device_flags
        return {
            "state": self.state.value,
            "stop_reason": self.stop_reason,
            "realtime": self.realtime,
            "stats": {**self.stats.as_dict(), "rejected": self.state_validator.counters.as_dict()},
            "device_flags": {
                "safe_state": bool(flags & StateFlags.SAFE_STATE),
                "estop_latched": bool(flags & StateFlags.ESTOP_LATCHED),
                "watchdog_tripped": bool(flags & StateFlags.WATCHDOG_TRIPPED),
            },
        }

    def wait_running(self, timeout_s: float) -> bool:
        """Wait until the first state frame closed the loop; False if it did not in time."""
        return self._running.wait(timeout_s) and self.state == SessionState.RUNNING

    def join(self, timeout: float | None = None) -> None:
        if self._thread is not None:
            self._thread.join(timeout)

    # -- loop ------------------------------------------------------------------
    def _wake(self) -> None:
        # An empty sample that only this Zenoh session sees unblocks the loop's recv().
        self.zenoh.put(self._state_key, b"", allowed_destination=zenoh.Locality.SESSION_LOCAL)

    def _watch_link(self) -> None:
        """Wake the loop when no valid state came for ``link_timeout_s``."""
        interval_s = min(0.05, self.link_timeout_s / 4)
        while not self.state.finished:
            time.sleep(interval_s)
            if time.monotonic() - self._last_valid > self.link_timeout_s:
                self._wake()

    def _event(self, kind: str, **fields) -> None:
        if self.events_key is not None:
            event = {"kind": kind, "t_ns": time.time_ns(), **fields}
            self.zenoh.put(self.events_key, json.dumps(event).encode())

    def _finish(self, state: SessionState, reason: str, release: bool = True) -> None:
        self.state = state
        self.stop_reason = reason
        self._event({"stopped": "stop", "estopped": "estop"}.get(state.value, "fault"), reason=reason)
        if release:
            self._release()
        for handle in (self._state_sub, self._command_pub):
            try:
                handle.undeclare()
            except Exception:  # already closed with the session; nothing to free
                pass
        log.info("session on %s ended: %s (%s)", self.device_id, state.value, reason)
        self._running.set()

    def _release(self) -> None:
        """Tell the device the session is over: it goes to its safe state now, as a
        normal end and not a watchdog trip (if this frame is lost, the watchdog does it)."""
        last = self._last_command
        if last is None:
            return
        self._command_seq += 1
        frame = CommandFrame(self._command_seq, time.time_ns(), self.session_tag, last.state_seq, int(CommandFlags.RELEASE),
                             last.values)
        try:
            self._command_pub.put(encode(frame))
        except Exception:  # the Zenoh session is closing: the watchdog ends it instead
            pass

    def _run(self) -> None:
        self.realtime = make_current_thread_realtime()
        period = self.period_s
        stats = self.stats
        prev_arrival: float | None = None
        prev_seq: int | None = None
        seq0: int | None = None
        seen_watchdog_clear = False
        while True:
            payload = self._state_sub.recv().payload.to_bytes()
            with self._lock:
                request = self._stop_request
            if request is not None:
                self._finish(*request)
                return
            if time.monotonic() - self._last_valid > self.link_timeout_s:
                self._finish(SessionState.FAULTED, f"device link lost: no valid state for {self.link_timeout_s:.2f} s")
                return
            if not payload:
                continue
            frame = self.state_validator.accept(payload)
            if frame is None:
                continue
            arrival = time.monotonic()
            self._last_valid = arrival
            if prev_arrival is not None:
                steps = (frame.seq - prev_seq) % (1 << 32)
                stats.period_error.add((arrival - prev_arrival) - steps * period)
                stats.missed_deadlines += steps - 1  # lost frames got no command
            prev_arrival, prev_seq = arrival, frame.seq
            stats.frames += 1
            self.device_flags = frame.flags
            if frame.flags & StateFlags.ESTOP_LATCHED:
                self._finish(SessionState.ESTOPPED, "device e-stop latched")
                return
            if not frame.flags & StateFlags.WATCHDOG_TRIPPED:
                seen_watchdog_clear = True
            elif seen_watchdog_clear:
                self._finish(SessionState.FAULTED, "device watchdog tripped: commands did not arrive")
                return
            if seq0 is None:
                seq0 = frame.seq
                self.state = SessionState.RUNNING
                self._event("start", period_s=period)
                self._running.set()
            self._control(frame, ((frame.seq - seq0) % (1 << 32)) * period)

    def _fault(self, reason: str) -> None:
        # Takes effect at the next frame; no command goes out meanwhile, so the
        # device's watchdog brings it to its safe state within its time anyway.
        with self._lock:
            if self._stop_request is None:
                self._stop_request = (SessionState.FAULTED, reason)

    def _control(self, frame: StateFrame, t_s: float) -> None:
        try:
            if self._pending_gains is not None:
                with self._lock:
                    gains, self._pending_gains = self._pending_gains, None
                self.law.set_gains(gains)
                self._event("gain_change", **gains)
            values, row = self.law.control(frame.values, t_s)
        except LawFault as exc:
            self._fault(str(exc))
            return
        except Exception as exc:  # a controller bug must end the session, not the loop thread
            log.exception("control law failed on %s", self.device_id)
            self._fault(f"controller error ({type(exc).__name__})")
            return
        clipped = False
        out = []
        for value, (lo, hi) in zip(values, self._command_limits):
            if not math.isfinite(value):
                self.request_stop("controller output not finite")
                return
            if value < lo or value > hi:
                clipped = True
                value = min(max(value, lo), hi)
            out.append(value)
        if clipped:
            self.stats.u_c_clipped += 1
        self._command_seq += 1
        command = CommandFrame(self._command_seq, time.time_ns(), self.session_tag, frame.seq, self._command_flags, tuple(out))
        self._last_command = command
        raw = encode(command)
        self._command_pub.put(raw)
        latency_s = (time.time_ns() - frame.t_ns) * 1e-9
        self.stats.command_latency.add(latency_s)
        self.stats.commands += 1
        if latency_s > self.command_window_s:
            self.stats.missed_deadlines += 1
            self.stats.late_commands += 1
        self.telemetry.append(row)
