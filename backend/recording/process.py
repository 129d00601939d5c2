"""A session's recorder in a process of its own, fed by Zenoh.

It subscribes to what the session's loop sees on the wire (the device's state
and EMG frames and its DAQ sample blocks, the session's command frames,
identified by the session's CRC-32 tag, and the session's events) and writes
them with a :class:`RecorderThread`.  EMG and sample blocks are both
:class:`~hardware.protocol.frames.EmgFrame`: each device topic has a callback
of its own, so what a frame is comes from the key it arrived on, never from
its type.  In its own process it shares no GIL with the 1 kHz loop, and it
records the frames exactly as they were published.

A recorder is warm (:mod:`backend.warm_pool`): it opens Zenoh once and
records session after session, so that starting a session adds no Zenoh
participant while others run.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection

import zenoh

from backend.recording.writer import RecorderThread, SessionRecorder, channel_units
from backend.warm_pool import WarmPool, WarmProcess
from hardware.protocol import keys
from hardware.protocol.frames import CommandFrame, EmgFrame, FrameDecodeError, StateFrame, decode
from hardware.protocol.schemas import COMMAND_SCHEMAS, STATE_SCHEMAS, ChannelSpec
from hardware.realtime import lower_process_priority
from hardware.zenoh_config import make_config

__all__ = ["RecorderPool", "RecorderProcess", "sample_channel_specs"]

log = logging.getLogger(__name__)

START_TIMEOUT_S = 15.0
# Zenoh needs a moment after declaring a subscriber before remote publishers route to it.
SUBSCRIPTION_SETTLE_S = 0.3


@dataclass(frozen=True)
class _Spec:
    path: str
    session_id: str
    site: str
    device_id: str
    device_kind: str
    metadata: dict
    zenoh_connect: tuple[str, ...]
    sample_channels: tuple[ChannelSpec, ...] = ()


def sample_channel_specs(samples_info: dict | None) -> tuple[ChannelSpec, ...]:
    """The channels of a device's ``samples`` frames from its info's ``"samples"`` entry.

    Parameters
    ----------
    samples_info : dict or None
        ``{"channels": [name, ...], "units": [unit, ...], "sample_rate_hz": ...}``;
        ``units`` may be missing (the recorder then takes them from the names'
        suffixes).

    Returns
    -------
    tuple of ChannelSpec
        In frame order, unbounded ranges (the recorder does not check them);
        empty when there is no entry.
    """
    if not samples_info:
        return ()
    names = [str(n) for n in samples_info.get("channels") or ()]
    units = [str(u) for u in samples_info.get("units") or ()]
    if len(units) != len(names):
        # No units, or not one per channel: each from its name's suffix instead.
        units = [u for _, u in channel_units(names)]
    return tuple(ChannelSpec(n, u, -math.inf, math.inf) for n, u in zip(names, units))


def _recorder_main(conn: Connection, zenoh_connect: tuple[str, ...]) -> None:
    """A warm recorder: open Zenoh once, then record the sessions it is handed, one at a time.

    Messages in: ``{"type": "record", "spec": _Spec}``, then ``{"type":
    "stop", "session_id": ...}`` (one for another session is a late one and
    is dropped). Messages out, each with the session id: ``recording`` once
    it listens (or ``refused`` with a reason), ``failed`` with a reason when
    the file cannot be written any more, ``closed`` once the file is closed.
    The pipe closing means the web process died: the recorder ends.
    """
    logging.basicConfig(level=logging.INFO, format="%(asctime)s session-recorder %(levelname)s %(message)s")
    # Background work: below the loops and the web server, and a Zenoh client of
    # the router rather than a peer, so that it does not open a link into every
    # device node and worker (each new link costs them time). Opened once, before
    # any session, so that a session's start costs the running ones nothing here.
    lower_process_priority(5)
    session = zenoh.open(make_config(mode="client", connect=list(zenoh_connect)))
    try:
        conn.send({"type": "ready"})
        while True:
            try:
                request = conn.recv()
            except EOFError:
                break
            if request.get("type") == "record" and _record(request["spec"], session, conn) == "backend gone":
                break
    except (BrokenPipeError, OSError):
        pass
    finally:
        session.close()
        conn.close()


def _record(spec: _Spec, session: zenoh.Session, conn: Connection) -> str:
    """Record one session until its stop; return ``"backend gone"`` if the pipe closed."""
    send_lock = threading.Lock()

    def send(message: dict) -> None:
        with send_lock:
            try:
                conn.send({"session_id": spec.session_id, **message})
            except (BrokenPipeError, OSError):
                pass

    try:
        writer = RecorderThread(
            SessionRecorder(
                spec.path,
                session_id=spec.session_id,
                device_id=spec.device_id,
                device_kind=spec.device_kind,
                state_channels=STATE_SCHEMAS[spec.device_kind],
                command_channels=COMMAND_SCHEMAS[spec.device_kind],
                metadata=spec.metadata,
                fsync=False,
                sample_channels=spec.sample_channels,
            ),
            # To the web process, which ends the session (RecorderProcess.on_failure).
            on_error=lambda reason: send({"type": "failed", "reason": reason}),
        )
    except Exception as exc:  # the file cannot be made (a missing folder, no space): no session
        log.warning("recording not started: %s", exc)
        send({"type": "refused", "reason": str(exc)})
        return "refused"
    tag = zlib.crc32(spec.session_id.encode())
    undecodable = {"count": 0}

    def recorded_as(kind: str, frame_type: type, accept: Callable | None = None) -> Callable[[zenoh.Sample], None]:
        # One callback per key: an EMG block and a samples block have the same
        # type, so the key a frame came on says which stream it belongs to.
        def on_frame(sample: zenoh.Sample) -> None:
            raw = sample.payload.to_bytes()
            try:
                frame = decode(raw)
            except FrameDecodeError:
                undecodable["count"] += 1
                return
            if not isinstance(frame, frame_type):
                undecodable["count"] += 1  # well-formed, but not what this key carries
                return
            if accept is None or accept(frame):
                writer.submit(kind, frame, raw, time.time_ns())

        return on_frame

    def on_event(sample: zenoh.Sample) -> None:
        try:
            event = json.loads(sample.payload.to_bytes())
            kind, t_ns = event.pop("kind"), int(event.pop("t_ns"))
        except (ValueError, KeyError, TypeError):
            undecodable["count"] += 1
            return
        writer.submit("event", kind, t_ns, **event)

    device = lambda topic: keys.device_key(spec.site, spec.device_id, topic)  # noqa: E731
    subscribers = [
        session.declare_subscriber(device("state"), recorded_as("state", StateFrame)),
        # Other sessions' commands (another tag) are not this recording's.
        session.declare_subscriber(device("command"), recorded_as("command", CommandFrame, lambda f: f.session_tag == tag)),
        session.declare_subscriber(device("emg"), recorded_as("emg", EmgFrame)),
        session.declare_subscriber(device("samples"), recorded_as("samples", EmgFrame)),
        session.declare_subscriber(keys.session_key(spec.site, spec.session_id, "events"), on_event),
    ]
    time.sleep(SUBSCRIPTION_SETTLE_S)
    send({"type": "recording"})
    ended = "closed"
    while True:
        try:
            request = conn.recv()
        except (EOFError, OSError):
            ended = "backend gone"
            break
        if request.get("type") == "stop" and request.get("session_id") == spec.session_id:
            break
    for subscriber in subscribers:
        subscriber.undeclare()
    writer.stop()
    log.info("recording closed (%d undecodable samples)", undecodable["count"])
    send({"type": "closed"})
    return ended


class RecorderPool(WarmPool):
    """Warm recorders for a backend's sessions (see :class:`backend.warm_pool.WarmPool`)."""

    def __init__(self, zenoh_connect, *, spares: int = 1, max_idle: int = 2):
        super().__init__(_recorder_main, zenoh_connect, name="session-recorder", spares=spares, max_idle=max_idle)


class RecorderProcess:
    """Start, and later stop, the recorder of one session.

    ``on_failure(reason)`` is called (from a thread of this object's) when the
    recording cannot be written any more, a full disk say, so that the session
    ends rather than going on unrecorded.

    ``samples_info`` is the device info's ``"samples"`` entry (channel names
    and units of its sample blocks, see :func:`sample_channel_specs`); it
    names the recording's ``/samples`` channels.  Without it the blocks are
    recorded all the same, their channels in index order.

    ``pool`` is where a warm recorder comes from and goes back to
    (:class:`RecorderPool`); without one, a recorder process is started for
    this session alone and ended with it.
    """

    def __init__(self, *, path: str, session_id: str, site: str, device_id: str, device_kind: str, metadata: dict, zenoh_connect,
                 on_failure: Callable[[str], None] | None = None, samples_info: dict | None = None,
                 pool: RecorderPool | None = None):
        self._spec = _Spec(path, session_id, site, device_id, device_kind, metadata, tuple(zenoh_connect),
                           sample_channel_specs(samples_info))
        self._pool = pool
        self._lock = threading.Lock()
        self._stopped = False
        self._done = threading.Event()  # the recorder said closed, or its pipe ended
        self._closed_cleanly = False
        self.on_failure = on_failure
        self.failure: str | None = None

    def start(self) -> None:
        """Start it and wait until it listens (so the session's first frames are kept).

        Raises
        ------
        RuntimeError
            If no recorder comes up, or it cannot make the file.
        """
        if self._pool is not None:
            self._child = self._pool.acquire()
        else:
            self._child = WarmProcess(_recorder_main, self._spec.zenoh_connect, "session-recorder")
            if not self._child.wait_ready(START_TIMEOUT_S):
                self._child.close()
                raise RuntimeError("the session recorder did not start")
        self._conn = self._child.conn
        reply = None
        try:
            self._conn.send({"type": "record", "spec": self._spec})
            deadline = time.monotonic() + START_TIMEOUT_S
            while reply is None and self._conn.poll(max(0.0, deadline - time.monotonic())):
                message = self._conn.recv()
                if message.get("session_id") == self._spec.session_id:
                    reply = message
        except (EOFError, OSError, BrokenPipeError):
            pass
        if reply is None or reply.get("type") != "recording":
            self._release(clean=reply is not None and reply.get("type") == "refused")
            why = f": {reply['reason']}" if reply is not None and reply.get("reason") else ""
            raise RuntimeError(f"the session recorder did not start{why}")
        threading.Thread(target=self._watch, name="session-recorder-watch", daemon=True).start()

    def _watch(self) -> None:
        # After "recording": that it failed, then that it closed the file. EOF if it died.
        try:
            while True:
                message = self._conn.recv()
                if message.get("session_id") != self._spec.session_id:
                    continue
                if message.get("type") == "failed" and self.failure is None:
                    self.failure = str(message["reason"])
                    log.warning("session %s: recording failed (%s)", self._spec.session_id, self.failure)
                    if self.on_failure is not None:
                        self.on_failure(self.failure)
                elif message.get("type") == "closed":
                    self._closed_cleanly = True
                    return
        except (EOFError, OSError):
            return
        finally:
            self._done.set()

    def stop(self, timeout_s: float = 15.0) -> None:
        """Let the last frames arrive, then close the file (idempotent); returns once it is closed."""
        with self._lock:
            if self._stopped:
                return
            self._stopped = True
        time.sleep(0.1)
        try:
            self._conn.send({"type": "stop", "session_id": self._spec.session_id})
        except (BrokenPipeError, OSError):
            pass
        self._done.wait(timeout_s)
        self._release(clean=self._closed_cleanly)

    def _release(self, *, clean: bool) -> None:
        if self._pool is None:
            self._child.close()
        elif clean:
            self._pool.release(self._child)
        else:
            self._pool.discard(self._child)
