"""Compact, versioned binary frames for state, command, EMG and e-stop messages.

Every frame starts with the same 16-byte little-endian header::

    magic  "RC"   2 bytes
    schema u8     SCHEMA_VERSION; a receiver rejects any other
    type   u8     FrameType
    seq    u32    per-publisher sequence number, wraps at 2**32
    t_ns   u64    sender's wall clock (time.time_ns) when the frame was made

JSON would cost tens of microseconds per frame and 5-10x the bytes; a fixed
``struct`` layout costs about a microsecond each way (see ``bench/``).  The
channel values are float64 so that nothing is lost between simulator, controller
and recording; what each value means is the device kind's schema
(:mod:`hardware.protocol.schemas`), not the frame.

Decoding here only checks the layout.  :class:`hardware.protocol.validate.FrameValidator`
adds the NaN/range/staleness/sequence checks and counts the rejects.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SCHEMA_VERSION",
    "FrameType",
    "FrameDecodeError",
    "StateFlags",
    "StateFrame",
    "CommandFlags",
    "CommandFrame",
    "EmgFrame",
    "EstopFrame",
    "EstopAction",
    "TelemetryFrame",
    "encode",
    "decode",
]

SCHEMA_VERSION = 1
_MAGIC = b"RC"
_HEADER = struct.Struct("<2sBBIQ")
HEADER_SIZE = _HEADER.size
_STATE = struct.Struct("<HHI")  # flags, n_channels, command_seq
_COMMAND = struct.Struct("<IIHH")  # session_tag, state_seq, flags, n_channels
_EMG = struct.Struct("<HHf")  # n_channels, n_samples, sample_rate_hz
_ESTOP = struct.Struct("<BI")  # action, source_tag
_TELEMETRY = struct.Struct("<HH")  # n_channels, n_samples
MAX_CHANNELS = 64
MAX_EMG_VALUES = 65536


class FrameType(enum.IntEnum):
    """What a frame carries; the second byte after the magic."""

    STATE = 1
    COMMAND = 2
    EMG = 3
    ESTOP = 4
    TELEMETRY = 5


class StateFlags(enum.IntFlag):
    """Device condition bits carried in every state frame."""

    NONE = 0
    SAFE_STATE = 1  # actuator in its safe state (no assistance, force driven to zero)
    ESTOP_LATCHED = 2  # e-stop received and not yet re-armed
    WATCHDOG_TRIPPED = 4  # no valid command for the watchdog's number of periods
    COMMAND_ACTIVE = 8  # a session's command is being applied this period
    SENSOR_FAULT = 16  # a sensor read was invalid this period


class CommandFlags(enum.IntFlag):
    """Bits of a command frame."""

    NONE = 0
    # The session has ended: go to the safe state now and let the device go,
    # instead of waiting for the watchdog (a normal end, not a fault).
    RELEASE = 1
    # The command's first value (u_c_N) is a force reference [N, positive up, on
    # the sole] for the device's inner force loop (the pneumatic rig's
    # identification set-up, seed 003), not the admittance output of seed 002.
    FORCE = 2


class EstopAction(enum.IntEnum):
    """An e-stop frame either latches the stop or re-arms the device."""

    REARM = 0
    TRIGGER = 1


class FrameDecodeError(ValueError):
    """A payload is not a well-formed frame of this schema version."""


@dataclass(frozen=True, slots=True)
class StateFrame:
    """One control period's measurements from a device node."""

    seq: int
    t_ns: int
    flags: int  # StateFlags bits; kept a plain int, an IntFlag costs a microsecond a frame
    command_seq: int
    values: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class CommandFrame:
    """Setpoints from a controller session, answering state frame ``state_seq``."""

    seq: int
    t_ns: int
    session_tag: int
    state_seq: int
    flags: int
    values: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class EmgFrame:
    """A generic block of a device's samples, shape ``(n_channels, n_samples)``, float32 on the wire.

    Named after its first use, EMG (in volts, on a device's ``emg`` key); a
    device's DAQ blocks on its ``samples`` key use it too (the pneumatic rig's
    identification set-up: force [N] and foot displacement [m] at 1 kHz).  The
    channels and units are the device info's, not the frame's.
    """

    seq: int
    t_ns: int
    sample_rate_hz: float
    samples: np.ndarray


@dataclass(frozen=True, slots=True)
class EstopFrame:
    """Latch (``TRIGGER``) or release (``REARM``) a device's e-stop."""

    seq: int
    t_ns: int
    action: EstopAction
    source_tag: int = 0


@dataclass(frozen=True, slots=True)
class TelemetryFrame:
    """A batch of a session's samples, shape ``(n_samples, n_channels)``, float64.

    Published by a session on ``rehab/<site>/sessions/<id>/telemetry`` so that
    the backend's viewers and remote monitors follow the loop without touching it.
    """

    seq: int
    t_ns: int
    samples: np.ndarray


Frame = StateFrame | CommandFrame | EmgFrame | EstopFrame | TelemetryFrame


_STATE_LAYOUTS: dict[int, struct.Struct] = {}
_COMMAND_LAYOUTS: dict[int, struct.Struct] = {}


def _layout(cache: dict[int, struct.Struct], body: str, n: int) -> struct.Struct:
    # One precompiled Struct per channel count: a single pack/unpack per frame.
    layout = cache.get(n)
    if layout is None:
        layout = cache[n] = struct.Struct(f"<2sBBIQ{body}{n}d")
    return layout


def _header(frame_type: FrameType, seq: int, t_ns: int) -> bytes:
    return _HEADER.pack(_MAGIC, SCHEMA_VERSION, frame_type, seq & 0xFFFFFFFF, t_ns)


def encode(frame: Frame) -> bytes:
    """Encode a frame to bytes.

    Parameters
    ----------
    frame : StateFrame, CommandFrame, EmgFrame or EstopFrame

    Returns
    -------
    bytes
        The wire form, header first.

    Examples
    --------
    >>> f = StateFrame(seq=1, t_ns=0, flags=StateFlags.NONE, command_seq=0, values=(0.1,))
    >>> decode(encode(f)) == f
    True
    """
    if isinstance(frame, StateFrame):
        n = len(frame.values)
        return _layout(_STATE_LAYOUTS, "HHI", n).pack(
            _MAGIC, SCHEMA_VERSION, FrameType.STATE, frame.seq & 0xFFFFFFFF, frame.t_ns,
            frame.flags, n, frame.command_seq & 0xFFFFFFFF, *frame.values,
        )
    if isinstance(frame, CommandFrame):
        n = len(frame.values)
        return _layout(_COMMAND_LAYOUTS, "IIHH", n).pack(
            _MAGIC, SCHEMA_VERSION, FrameType.COMMAND, frame.seq & 0xFFFFFFFF, frame.t_ns,
            frame.session_tag, frame.state_seq & 0xFFFFFFFF, frame.flags, n, *frame.values,
        )
    if isinstance(frame, EmgFrame):
        samples = np.ascontiguousarray(frame.samples, dtype="<f4")
        n_channels, n_samples = samples.shape
        return (
            _header(FrameType.EMG, frame.seq, frame.t_ns)
            + _EMG.pack(n_channels, n_samples, frame.sample_rate_hz)
            + samples.tobytes()
        )
    if isinstance(frame, TelemetryFrame):
        samples = np.ascontiguousarray(frame.samples, dtype="<f8")
        n_samples, n_channels = samples.shape
        return (
            _header(FrameType.TELEMETRY, frame.seq, frame.t_ns)
            + _TELEMETRY.pack(n_channels, n_samples)
            + samples.tobytes()
        )
    if isinstance(frame, EstopFrame):
        return _header(FrameType.ESTOP, frame.seq, frame.t_ns) + _ESTOP.pack(
            frame.action, frame.source_tag
        )
    raise TypeError(f"cannot encode {type(frame).__name__}")


def _check_length(payload: bytes, offset: int, n: int) -> None:
    if n > MAX_CHANNELS:
        raise FrameDecodeError(f"{n} channels is more than {MAX_CHANNELS}")
    if len(payload) != offset + 8 * n:
        raise FrameDecodeError(f"length {len(payload)} does not match {n} channels")


def decode(payload: bytes | bytearray | memoryview) -> Frame:
    """Decode bytes into a frame, checking only the layout.

    Raises
    ------
    FrameDecodeError
        On a wrong magic, schema version, frame type or length.
    """
    if not isinstance(payload, bytes):
        payload = bytes(payload)
    if len(payload) < HEADER_SIZE:
        raise FrameDecodeError(f"{len(payload)} bytes is shorter than the header")
    magic, version, frame_type, seq, t_ns = _HEADER.unpack_from(payload)
    if magic != _MAGIC:
        raise FrameDecodeError("bad magic")
    if version != SCHEMA_VERSION:
        raise FrameDecodeError(f"schema version {version}, expected {SCHEMA_VERSION}")
    body = HEADER_SIZE
    try:
        if frame_type == FrameType.STATE:
            n = _STATE.unpack_from(payload, body)[1]
            _check_length(payload, body + _STATE.size, n)
            fields = _layout(_STATE_LAYOUTS, "HHI", n).unpack(payload)
            return StateFrame(seq, t_ns, fields[5], fields[7], fields[8:])
        if frame_type == FrameType.COMMAND:
            n = _COMMAND.unpack_from(payload, body)[3]
            _check_length(payload, body + _COMMAND.size, n)
            fields = _layout(_COMMAND_LAYOUTS, "IIHH", n).unpack(payload)
            return CommandFrame(seq, t_ns, fields[5], fields[6], fields[7], fields[9:])
        if frame_type == FrameType.EMG:
            n_channels, n_samples, rate = _EMG.unpack_from(payload, body)
            count = n_channels * n_samples
            start = body + _EMG.size
            if count > MAX_EMG_VALUES or len(payload) != start + 4 * count:
                raise FrameDecodeError("EMG block length does not match its shape")
            samples = np.frombuffer(payload, dtype="<f4", count=count, offset=start)
            return EmgFrame(seq, t_ns, rate, samples.reshape(n_channels, n_samples))
        if frame_type == FrameType.TELEMETRY:
            n_channels, n_samples = _TELEMETRY.unpack_from(payload, body)
            start = body + _TELEMETRY.size
            if n_channels > MAX_CHANNELS or len(payload) != start + 8 * n_channels * n_samples:
                raise FrameDecodeError("telemetry batch length does not match its shape")
            samples = np.frombuffer(payload, dtype="<f8", offset=start).reshape(n_samples, n_channels)
            return TelemetryFrame(seq, t_ns, samples)
        if frame_type == FrameType.ESTOP:
            action, tag = _ESTOP.unpack_from(payload, body)
            if len(payload) != body + _ESTOP.size:
                raise FrameDecodeError("e-stop frame has trailing bytes")
            return EstopFrame(seq, t_ns, EstopAction(action), tag)
    except struct.error as exc:
        raise FrameDecodeError(f"truncated frame: {exc}") from exc
    except ValueError as exc:  # unknown enum value
        if isinstance(exc, FrameDecodeError):
            raise
        raise FrameDecodeError(str(exc)) from exc
    raise FrameDecodeError(f"unknown frame type {frame_type}")
