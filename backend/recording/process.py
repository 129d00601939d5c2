"""A session's recorder in a process of its own, fed by Zenoh.

It subscribes to what the session's loop sees on the wire (the device's state
and EMG frames and its DAQ sample blocks, the session's command frames,
identified by the session's CRC-32 tag, and the session's events) and writes
them with a :class:`RecorderThread`.  EMG and sample blocks are both
:class:`~hardware.protocol.frames.EmgFrame`: each device topic has a callback
of its own, so what a frame is comes from the key it arrived on, never from
its type.  In
its own process it shares no GIL with the 1 kHz loop, and it records the
frames exactly as they were published.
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

from backend import processes
from backend.recording.writer import RecorderThread, SessionRecorder, channel_units
from hardware.protocol import keys
from hardware.protocol.frames import CommandFrame, EmgFrame, FrameDecodeError, StateFrame, decode
from hardware.protocol.schemas import COMMAND_SCHEMAS, STATE_SCHEMAS, ChannelSpec
from hardware.realtime import lower_process_priority
from hardware.zenoh_config import make_config

__all__ = ["RecorderProcess", "sample_channel_specs"]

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


def _recorder_main(spec: _Spec, conn: Connection) -> None:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s session-recorder %(levelname)s %(message)s")
    # Background work: below the loops and the web server, and a Zenoh client of
    # the router rather than a peer, so that a session's start does not open a
    # link into every device node and worker (each new link costs them time).
    lower_process_priority(5)
    session = zenoh.open(make_config(mode="client", connect=list(spec.zenoh_connect)))
    send_lock = threading.Lock()

    def failed(reason: str) -> None:
        # To the web process, which ends the session (RecorderProcess.on_failure).
        with send_lock:
            try:
                conn.send({"failed": reason})
            except (BrokenPipeError, OSError):
                pass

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
        on_error=failed,
    )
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
    with send_lock:
        conn.send("ready")
    try:
        conn.recv()  # "stop", or EOFError when the web process is gone
    except (EOFError, OSError):
        pass
    for subscriber in subscribers:
        subscriber.undeclare()
    writer.stop()
    session.close()
    log.info("recording closed (%d undecodable samples)", undecodable["count"])


class RecorderProcess:
    """Start, and later stop, the recorder of one session.

    ``on_failure(reason)`` is called (from a thread of this object's) when the
    recording cannot be written any more, a full disk say, so that the session
    ends rather than going on unrecorded.

    ``samples_info`` is the device info's ``"samples"`` entry (channel names
    and units of its sample blocks, see :func:`sample_channel_specs`); it
    names the recording's ``/samples`` channels.  Without it the blocks are
    recorded all the same, their channels in index order.
    """

    def __init__(self, *, path: str, session_id: str, site: str, device_id: str, device_kind: str, metadata: dict, zenoh_connect,
                 on_failure: Callable[[str], None] | None = None, samples_info: dict | None = None):
        self._spec = _Spec(path, session_id, site, device_id, device_kind, metadata, tuple(zenoh_connect),
                           sample_channel_specs(samples_info))
        self._lock = threading.Lock()
        self._stopped = False
        self.on_failure = on_failure
        self.failure: str | None = None

    def start(self) -> None:
        """Start it and wait until it listens (so the session's first frames are kept)."""
        ctx = processes.context()  # a fork server's child: no re-import of numpy and Zenoh
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(target=_recorder_main, args=(self._spec, child), name="session-recorder", daemon=True)
        self._process.start()
        child.close()
        if not self._conn.poll(START_TIMEOUT_S) or self._conn.recv() != "ready":
            self._process.kill()
            raise RuntimeError("the session recorder did not start")
        threading.Thread(target=self._watch, name="session-recorder-watch", daemon=True).start()

    def _watch(self) -> None:
        # The recorder's only message after "ready": that it failed. EOF when it ends.
        while True:
            try:
                message = self._conn.recv()
            except (EOFError, OSError):
                return
            if isinstance(message, dict) and "failed" in message and self.failure is None:
                self.failure = str(message["failed"])
                log.warning("session %s: recording failed (%s)", self._spec.session_id, self.failure)
                if self.on_failure is not None:
                    self.on_failure(self.failure)

    def stop(self, timeout_s: float = 15.0) -> None:
        """Let the last frames arrive, then close the file (idempotent)."""
        with self._lock:
            if self._stopped:
                return
            self._stopped = True
        time.sleep(0.1)
        try:
            self._conn.send("stop")
        except (BrokenPipeError, OSError):
            pass
        self._process.join(timeout_s)
        if self._process.is_alive():
            self._process.kill()
