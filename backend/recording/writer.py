"""Write a session's frames and events to an MCAP file, crash-safe and cheap per frame.

Layout of a recording (one file per session)
--------------------------------------------
Every stream is recorded twice:

=================  ==================  =========================================
topic              message encoding    content
=================  ==================  =========================================
``/state``         ``json``            one object per state frame: ``seq``,
                                       ``t_ns``, ``flags``, ``command_seq`` and
                                       one member per state channel (name with
                                       unit suffix); JSON Schema with units
``/command``       ``json``            ``seq``, ``t_ns``, ``session_tag``,
                                       ``state_seq``, ``flags``, command channels
``/emg``           ``json``            ``seq``, ``t_ns``, ``sample_rate_hz``,
                                       ``channels[i].samples_V``
``/samples``       ``json``            a block of the device's DAQ samples:
                                       ``seq``, ``t_ns``, ``sample_rate_hz``,
                                       ``channels[i].samples`` (and
                                       ``channels[i].name``/``unit`` when the
                                       recorder was given the channels)
``/events``        ``json``            ``kind``, ``t_ns`` and the event's fields
``/raw/state``     ``rehab-frame-v1``  the binary frame exactly as received
``/raw/command``   ``rehab-frame-v1``  the binary frame exactly as published
``/raw/emg``       ``rehab-frame-v1``  the binary frame exactly as received
``/raw/samples``   ``rehab-frame-v1``  the binary frame exactly as received
=================  ==================  =========================================

``/samples`` is the device's ``samples`` topic (e.g. the pneumatic rig's
1 kHz force and displacement in its identification set-up).  Its frames are
:class:`~hardware.protocol.frames.EmgFrame` like EMG's (``n_channels x
n_samples`` float32 on the wire), told apart by the topic they came on, not by
their type; the channel order is the device info's ``samples.channels``,
recorded in the raw channel's metadata and in ``rehab.session``
(``sample_channels``, empty when not given).

The JSON channels are what Foxglove (or any MCAP tool) plots without knowing
our protocol; their JSON Schema (schema encoding ``jsonschema``) names every
field with its unit (``description`` and a ``unit`` annotation).  A NaN or
infinite channel value, which JSON cannot carry, is left out of its object
(channel members are not ``required``); an EMG block with a NaN sample gets no
JSON message.  The raw frames always have them.

The ``rehab-frame-v1`` channels are the record of truth: their messages are
the bytes of :func:`hardware.protocol.frames.encode` unchanged (16-byte
little-endian header, ``SCHEMA_VERSION`` 1, float64 channels), so a recording
read back gives the frames bit for bit, whatever JSON's float formatting or a
viewer does.  ``rehab-frame-v1`` is our own message encoding, not one of
MCAP's registered ones.  Its channels each have a schema record named
``rehab.frame.v1.State`` / ``.Command`` / ``.Emg`` (``/raw/samples`` too) with the empty schema
encoding and no data (the layout is defined by ``hardware/protocol/frames.py``,
not by the file); the channel metadata says the frame type, schema version and
channels with units.  (Not schema id 0: Foxglove refuses a whole unindexed file
with a schema-less channel.)

MCAP times: ``log_time`` is when this side got (state, EMG, samples) or sent (command)
the frame, ``publish_time`` the frame's own ``t_ns`` (the sender's clock) and
``sequence`` its sequence number.  All times are ``time.time_ns()``
nanoseconds since the Unix epoch.  Two metadata records, written before any
message, carry the session: ``rehab.session`` (ids, device kind, channels with
units, format version, and the MCAP channel id of every topic, since ``mcap``
writes channel records only into the first chunk) and ``rehab.metadata`` (the
caller's ``metadata``, every value as JSON text).

Crash safety
------------
The file is chunked MCAP with small chunks (64 KiB before compression), and
the chunk in progress is written out and the file flushed (and by default
``fsync``-ed) whenever ``flush_interval_s`` (0.25 s) has passed since the last
flush, checked on every frame and, through :class:`RecorderThread`, when the
stream goes idle.  A writer killed mid-session therefore leaves a file with no
summary or footer whose last complete chunk is at most about a quarter of a
second old; :func:`backend.recording.reader.open_recording` reads such a file
sequentially up to its last complete chunk.  (Tools that need the index can
rebuild it with ``mcap recover``; Foxglove opens unindexed files as they are.)

Cost
----
Most of a frame's cost is ``mcap.writer.Writer.add_message`` (pure Python,
several microseconds a message, two messages per frame with the JSON
channels); the JSON objects are made with a precompiled ``%`` template, about
a third of the cost of ``json.dumps`` of a dict.  ``bench/recording_write.py``
measures frames per second with and without the JSON channels, and what a
:class:`RecorderThread` costs a 1 kHz thread of the same process.
"""

from __future__ import annotations

import json
import logging
import math
import os
import queue
import threading
import time
from collections.abc import Iterable, Sequence
from typing import Any, Callable

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, IndexType, Writer

from hardware.protocol.frames import SCHEMA_VERSION, CommandFrame, EmgFrame, StateFlags, StateFrame
from hardware.protocol.schemas import COMMAND_SCHEMAS, STATE_SCHEMAS, ChannelSpec, FrameSchema

__all__ = [
    "FORMAT_VERSION",
    "RAW_MESSAGE_ENCODING",
    "RAW_SCHEMA_PREFIX",
    "TOPICS",
    "EVENT_KINDS",
    "SessionRecorder",
    "RecorderThread",
    "channel_units",
]

log = logging.getLogger(__name__)

FORMAT_VERSION = "rehab-recording-1"
RAW_MESSAGE_ENCODING = "rehab-frame-v1"
RAW_SCHEMA_PREFIX = "rehab.frame.v1."  # + State, Command, Emg
TOPICS = {
    "state": "/state",
    "command": "/command",
    "emg": "/emg",
    "events": "/events",
    "raw_state": "/raw/state",
    "raw_command": "/raw/command",
    "raw_emg": "/raw/emg",
    "samples": "/samples",
    "raw_samples": "/raw/samples",
}
# The kinds the session code emits; others are accepted and recorded as they are.
EVENT_KINDS = ("start", "stop", "gain_change", "estop", "fault")

DEFAULT_CHUNK_SIZE_BYTES = 64 * 1024
DEFAULT_FLUSH_INTERVAL_S = 0.25
_SEQ_MASK = 0xFFFFFFFF

# Unit of a channel from its name's suffix, for channels no schema describes.
# Longest suffix first: "_m_per_s" must win over "_s".
_SUFFIX_UNITS = (
    ("_N_per_m", "N/m"),
    ("_m_per_s", "m/s"),
    ("_rad_per_s", "rad/s"),
    ("_Nm", "N*m"),
    ("_Pa", "Pa"),
    ("_rad", "rad"),
    ("_deg", "deg"),
    ("_N", "N"),
    ("_m", "m"),
    ("_V", "V"),
    ("_A", "A"),
    ("_s", "s"),
)


def channel_units(
    channels: FrameSchema | Iterable[str | ChannelSpec], known: FrameSchema | None = None
) -> tuple[tuple[str, str], ...]:
    """Resolve channel names to ``(name, unit)`` pairs.

    Parameters
    ----------
    channels : FrameSchema or iterable of str or ChannelSpec
        The frame's channels in frame order.
    known : FrameSchema, optional
        The device kind's schema; a bare name found there takes its unit.

    Returns
    -------
    tuple of (str, str)
        Name and unit per channel; the unit comes from the spec, else from
        ``known``, else from the name's suffix (``_m`` -> ``m``), else ``""``.

    Examples
    --------
    >>> channel_units(["x_m", "v_m_per_s", "gain"])
    (('x_m', 'm'), ('v_m_per_s', 'm/s'), ('gain', ''))
    """
    if isinstance(channels, FrameSchema):
        channels = channels.channels
    known_units = {c.name: c.unit for c in known.channels} if known is not None else {}
    out = []
    for channel in channels:
        if isinstance(channel, ChannelSpec):
            out.append((channel.name, channel.unit))
            continue
        name = str(channel)
        unit = known_units.get(name)
        if unit is None:
            unit = next((u for suffix, u in _SUFFIX_UNITS if name.endswith(suffix)), "")
        out.append((name, unit))
    return tuple(out)


# -- JSON schemas --------------------------------------------------------------
_JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def _integer(description: str, unit: str | None = None) -> dict:
    field = {"type": "integer", "description": description}
    if unit:
        field["unit"] = unit  # an annotation keyword: validators ignore it, readers show it
    return field


def _number(name: str, unit: str) -> dict:
    # A plain "number": Foxglove's JSON Schema parser rejects type unions such
    # as ["number", "null"], so a NaN or infinite value (JSON has none) is left
    # out of the object instead, and channel fields are not "required".
    return {
        "type": "number",
        "description": (f"{name} in {unit}" if unit else name) + "; absent when not finite (see the raw frame)",
        "unit": unit,
    }


def _object_schema(
    title: str, description: str, properties: dict, required: Sequence[str], *, extra: bool = False
) -> bytes:
    schema = {
        "$schema": _JSON_SCHEMA_DIALECT,
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": list(required),
        "additionalProperties": extra,
    }
    return json.dumps(schema, indent=1).encode()


def _flags_description() -> str:
    bits = ", ".join(f"{flag.value}={flag.name.lower()}" for flag in StateFlags if flag.value)
    return f"StateFlags bits ({bits})"


def _state_schema(kind: str, channels: Sequence[tuple[str, str]]) -> bytes:
    props = {
        "seq": _integer("device's state frame sequence number (wraps at 2**32)"),
        "t_ns": _integer("device wall clock when the frame was made, ns since the Unix epoch", "ns"),
        "flags": _integer(_flags_description()),
        "command_seq": _integer("sequence number of the last command the device applied"),
    }
    required = list(props)
    props.update({name: _number(name, unit) for name, unit in channels})
    return _object_schema(
        f"rehab.{kind}.State", f"State frame of a {kind} device, one per control period", props, required
    )


def _command_schema(kind: str, channels: Sequence[tuple[str, str]]) -> bytes:
    props = {
        "seq": _integer("session's command frame sequence number (wraps at 2**32)"),
        "t_ns": _integer("controller wall clock when the command was made, ns since the Unix epoch", "ns"),
        "session_tag": _integer("CRC-32 of the session id: whose command this is"),
        "state_seq": _integer("sequence number of the state frame this command answers"),
        "flags": _integer("command flags (0: none defined yet)"),
    }
    required = list(props)
    props.update({name: _number(name, unit) for name, unit in channels})
    return _object_schema(f"rehab.{kind}.Command", f"Command frame to a {kind} device", props, required)


def _emg_schema() -> bytes:
    props = {
        "seq": _integer("EMG frame sequence number (wraps at 2**32)"),
        "t_ns": _integer("sender wall clock when the block was made, ns since the Unix epoch", "ns"),
        "sample_rate_hz": {"type": "number", "description": "sampling rate in Hz", "unit": "Hz"},
        # An array of objects, not of arrays: Foxglove does not take nested arrays.
        "channels": {
            "type": "array",
            "description": "one entry per EMG channel",
            "items": {
                "type": "object",
                "properties": {
                    "samples_V": {
                        "type": "array",
                        "description": "the channel's samples in V, oldest first",
                        "unit": "V",
                        "items": {"type": "number"},
                    }
                },
                "required": ["samples_V"],
                "additionalProperties": False,
            },
        },
    }
    return _object_schema("rehab.Emg", "A block of EMG samples", props, list(props))


def _samples_schema(channels: Sequence[tuple[str, str]]) -> bytes:
    if channels:
        order = "; ".join(f"[{i}] {n} in {u}" if u else f"[{i}] {n}" for i, (n, u) in enumerate(channels))
        described = f"one entry per channel, in frame order: {order}"
    else:  # no channel names given to the recorder: the device info's order
        described = "one entry per channel, in the frame's (the device info's samples.channels) order"
    props = {
        "seq": _integer("samples frame sequence number (wraps at 2**32); a missing number is a lost block"),
        "t_ns": _integer("sender wall clock when the block was made, ns since the Unix epoch", "ns"),
        "sample_rate_hz": {"type": "number", "description": "sampling rate in Hz", "unit": "Hz"},
        "channels": {
            "type": "array",
            "description": described,
            "items": {
                "type": "object",
                "properties": {
                    "name": {"type": "string", "description": "channel name (unit suffix); absent when not known"},
                    "unit": {"type": "string", "description": "channel unit; absent when not known"},
                    "samples": {
                        "type": "array",
                        "description": "the channel's samples in its unit, oldest first",
                        "items": {"type": "number"},
                    },
                },
                "required": ["samples"],
                "additionalProperties": False,
            },
        },
    }
    return _object_schema("rehab.Samples", "A block of a device's DAQ samples", props, list(props))


def _event_schema() -> bytes:
    props = {
        "kind": {
            "type": "string",
            "description": "what happened: " + ", ".join(EVENT_KINDS) + " (others allowed)",
            "examples": list(EVENT_KINDS),
        },
        "t_ns": _integer("when it happened, ns since the Unix epoch", "ns"),
    }
    return _object_schema(
        "rehab.Event", "A session event; further members are the event's fields", props, list(props), extra=True
    )


def _template(int_fields: Sequence[str], float_fields: Sequence[str]) -> str:
    # '{"seq":%d,...,"x_m":%s}': one %-format per frame.  %s of a float is its
    # shortest round-trip repr, which is valid JSON when the value is finite.
    parts = [json.dumps(n).replace("%", "%%") + ":%d" for n in int_fields]
    parts += [json.dumps(n).replace("%", "%%") + ":%s" for n in float_fields]
    return "{" + ",".join(parts) + "}"


def _json_default(value: Any) -> Any:
    # numpy scalars and arrays, enums, paths...: what event fields tend to carry.
    if hasattr(value, "tolist"):
        return value.tolist()
    if hasattr(value, "value"):
        return value.value
    return str(value)


def _dumps_event(record: dict) -> bytes:
    try:
        return json.dumps(record, default=_json_default, allow_nan=False, separators=(",", ":")).encode()
    except ValueError:  # a NaN or infinity in a field (events are free-form): null it
        text = json.dumps(record, default=_json_default, separators=(",", ":"))
        cleaned = json.loads(text, parse_constant=lambda _name: None)
        return json.dumps(cleaned, separators=(",", ":")).encode()


def _dumps_partial(header: dict, channels: Sequence[tuple[str, str]], values: Sequence[float]) -> bytes:
    # The slow path, for a frame with a NaN or infinite value: leave it out.
    record = dict(header)
    record.update((name, float(v)) for (name, _), v in zip(channels, values) if math.isfinite(v))
    return json.dumps(record, separators=(",", ":")).encode()


_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class SessionRecorder:
    """Record one session's frames and events to an MCAP file.

    Not thread-safe: call it from one thread (see :class:`RecorderThread`).

    Parameters
    ----------
    path : str or os.PathLike
        File to create.  It must not exist: a recording is never overwritten.
    session_id, device_id : str
    device_kind : str
        ``"pneumatic"``, ...: names the JSON schemas and finds channel units.
    state_channels, command_channels : FrameSchema or sequence of str or ChannelSpec
        The channels of the state and command frames, in frame order.
    metadata : dict
        Anything else worth keeping with the recording (patient pseudonym,
        gains, trajectory, software version...); JSON-serialisable values.
    chunk_size_bytes : int
        Uncompressed size at which a chunk is written out.
    flush_interval_s : float
        Longest time between flushes of the file while frames come in: the
        most a crash loses (plus what is still queued in a RecorderThread).
    compression : {"zstd", "lz4", "none"}
        Per-chunk compression.
    fsync : bool
        Also ``os.fsync`` at every flush, so that a power loss (not only a
        crash of the process) loses at most ``flush_interval_s``.
    write_json : bool
        Write the JSON channels.  False keeps only the raw frames (the
        benchmark's baseline); the reader needs only the raw channels.
    sample_channels : FrameSchema or sequence of str or ChannelSpec, optional
        The channels of the device's ``samples`` frames in frame order (the
        device info's ``samples.channels``, with its ``units`` as
        :class:`ChannelSpec` units or else from the names' suffixes).  They
        name the JSON ``/samples`` entries; without them the entries are in
        index order only.

    Attributes
    ----------
    counts : dict of str to int
        Messages written per stream, ``flushes``, and ``json_skipped``: frames
        given no JSON message (a channel count other than the declared one, an
        EMG or samples block with a NaN sample, a samples block whose channel
        count is not that of ``sample_channels``); their raw bytes are
        recorded all the same.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        session_id: str,
        device_id: str,
        device_kind: str,
        state_channels: FrameSchema | Sequence[str | ChannelSpec],
        command_channels: FrameSchema | Sequence[str | ChannelSpec],
        metadata: dict,
        chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
        compression: str = "zstd",
        fsync: bool = True,
        write_json: bool = True,
        sample_channels: FrameSchema | Sequence[str | ChannelSpec] | None = None,
    ):
        if flush_interval_s <= 0:
            raise ValueError("flush_interval_s must be positive")
        self.path = os.fspath(path)
        self.session_id = session_id
        self.device_id = device_id
        self.device_kind = device_kind
        self.state_channels = channel_units(state_channels, STATE_SCHEMAS.get(device_kind))
        self.command_channels = channel_units(command_channels, COMMAND_SCHEMAS.get(device_kind))
        self.sample_channels = channel_units(sample_channels) if sample_channels is not None else ()
        self.flush_interval_s = float(flush_interval_s)
        self.fsync = fsync
        self.write_json = write_json
        self.counts = {"state": 0, "command": 0, "emg": 0, "samples": 0, "events": 0, "json_skipped": 0, "flushes": 0}
        self.closed = False
        self._n_state = len(self.state_channels)
        self._n_command = len(self.command_channels)
        self._state_template = _template(
            ("seq", "t_ns", "flags", "command_seq"), [n for n, _ in self.state_channels]
        )
        self._command_template = _template(
            ("seq", "t_ns", "session_tag", "state_seq", "flags"), [n for n, _ in self.command_channels]
        )
        # "xb": exclusive creation, so a second session can never clobber a recording.
        self._stream = open(self.path, "xb")
        try:
            self._writer = Writer(
                self._stream,
                chunk_size=chunk_size_bytes,
                compression=_COMPRESSION[compression],
                index_types=IndexType.ALL,  # message indexes too: some MCAP readers need them
            )
            self._writer.start(profile="", library=f"rehab-console recorder; {LIBRARY_IDENTIFIER}")
            # Channels first (mcap keeps their records for the first chunk), so that
            # the metadata, written at once ahead of any chunk, can list their ids:
            # a reader then decodes every chunk even if the first one is lost.
            self._register_channels()
            self._write_metadata(metadata)
            self._flush()  # header and metadata on disk before the first frame
        except BaseException:
            self._stream.close()
            raise
        self._next_flush = time.monotonic() + self.flush_interval_s
        self._dirty = False

    # -- set-up ----------------------------------------------------------------
    def _write_metadata(self, metadata: dict) -> None:
        def described(channels):
            return json.dumps([{"name": n, "unit": u} for n, u in channels])

        self._writer.add_metadata(
            "rehab.session",
            {
                "format": FORMAT_VERSION,
                "session_id": self.session_id,
                "device_id": self.device_id,
                "device_kind": self.device_kind,
                "state_channels": described(self.state_channels),
                "command_channels": described(self.command_channels),
                "sample_channels": described(self.sample_channels),
                "frame_schema_version": str(SCHEMA_VERSION),
                "raw_message_encoding": RAW_MESSAGE_ENCODING,
                "json_channels": "true" if self.write_json else "false",
                "channel_ids": json.dumps(self._channel_ids),
                "created_ns": str(time.time_ns()),
            },
        )
        # MCAP metadata values are strings; JSON text keeps the caller's types.
        self._writer.add_metadata(
            "rehab.metadata",
            {str(k): json.dumps(v, default=_json_default) for k, v in metadata.items()},
        )

    def _register_channels(self) -> None:
        w = self._writer
        kind = self.device_kind
        layout = "hardware/protocol/frames.py: 16-byte little-endian header, float64 channels"

        def raw(topic: str, frame_type: str, channels) -> int:
            meta = {"frame_type": frame_type, "frame_schema_version": str(SCHEMA_VERSION), "layout": layout}
            if channels is not None:
                meta["channels"] = json.dumps([{"name": n, "unit": u} for n, u in channels])
            # A named schema with the empty (self-describing) encoding and no data,
            # not schema id 0: Foxglove's reader of unindexed (crashed) files refuses
            # a whole file with a schema-less channel; this way it only reports
            # "unsupported encoding" for the raw topics and shows the JSON ones.
            schema_id = w.register_schema(f"{RAW_SCHEMA_PREFIX}{frame_type.capitalize()}", "", b"")
            return w.register_channel(topic, RAW_MESSAGE_ENCODING, schema_id, meta)

        self._raw_state = raw(TOPICS["raw_state"], "STATE", self.state_channels)
        self._raw_command = raw(TOPICS["raw_command"], "COMMAND", self.command_channels)
        self._raw_emg = raw(TOPICS["raw_emg"], "EMG", None)
        # The samples topic carries EMG-type frames: frame type EMG, its own channel.
        self._raw_samples = raw(TOPICS["raw_samples"], "EMG", self.sample_channels or None)
        if self.write_json:
            def jsonch(topic: str, name: str, schema: bytes) -> int:
                return w.register_channel(topic, "json", w.register_schema(name, "jsonschema", schema))

            self._json_state = jsonch(TOPICS["state"], f"rehab.{kind}.State", _state_schema(kind, self.state_channels))
            self._json_command = jsonch(
                TOPICS["command"], f"rehab.{kind}.Command", _command_schema(kind, self.command_channels)
            )
            self._json_emg = jsonch(TOPICS["emg"], "rehab.Emg", _emg_schema())
            self._json_samples = jsonch(TOPICS["samples"], "rehab.Samples", _samples_schema(self.sample_channels))
        # Events have no raw form: the JSON channel is their only record.
        self._events = w.register_channel(
            TOPICS["events"], "json", w.register_schema("rehab.Event", "jsonschema", _event_schema())
        )
        self._channel_ids = {
            TOPICS["raw_state"]: self._raw_state,
            TOPICS["raw_command"]: self._raw_command,
            TOPICS["raw_emg"]: self._raw_emg,
            TOPICS["raw_samples"]: self._raw_samples,
            TOPICS["events"]: self._events,
        }
        if self.write_json:
            self._channel_ids.update(
                {
                    TOPICS["state"]: self._json_state,
                    TOPICS["command"]: self._json_command,
                    TOPICS["emg"]: self._json_emg,
                    TOPICS["samples"]: self._json_samples,
                }
            )

    # -- frames ----------------------------------------------------------------
    def state(self, frame: StateFrame, raw: bytes, receive_time_ns: int) -> None:
        """Record a state frame.

        Parameters
        ----------
        frame : StateFrame
            The decoded frame.
        raw : bytes
            The frame's bytes as received (kept unchanged).
        receive_time_ns : int
            When it arrived, ``time.time_ns()``.
        """
        seq = frame.seq & _SEQ_MASK
        if self.write_json:
            data = self._state_json(frame)
            if data is not None:
                self._writer.add_message(self._json_state, receive_time_ns, data, frame.t_ns, seq)
        self._writer.add_message(self._raw_state, receive_time_ns, raw, frame.t_ns, seq)
        self.counts["state"] += 1
        self._dirty = True
        if time.monotonic() >= self._next_flush:
            self._flush()

    def _state_json(self, frame: StateFrame) -> bytes | None:
        values = frame.values
        if len(values) != self._n_state:
            self.counts["json_skipped"] += 1
            return None
        # One C-level sum tells whether every value is finite (an overflow to
        # inf only sends a finite frame down the slow path, which is still right).
        if not math.isfinite(sum(values)):
            header = {"seq": frame.seq, "t_ns": frame.t_ns, "flags": int(frame.flags), "command_seq": frame.command_seq}
            return _dumps_partial(header, self.state_channels, values)
        return (self._state_template % (frame.seq, frame.t_ns, frame.flags, frame.command_seq, *values)).encode()

    def command(self, frame: CommandFrame, raw: bytes, publish_time_ns: int) -> None:
        """Record a command frame.

        Parameters
        ----------
        frame : CommandFrame
        raw : bytes
            The bytes that were published (kept unchanged).
        publish_time_ns : int
            When it was published, ``time.time_ns()``.
        """
        seq = frame.seq & _SEQ_MASK
        if self.write_json:
            values = frame.values
            if len(values) != self._n_command:
                self.counts["json_skipped"] += 1
            else:
                if math.isfinite(sum(values)):
                    data = (
                        self._command_template
                        % (frame.seq, frame.t_ns, frame.session_tag, frame.state_seq, frame.flags, *values)
                    ).encode()
                else:
                    header = {
                        "seq": frame.seq, "t_ns": frame.t_ns, "session_tag": frame.session_tag,
                        "state_seq": frame.state_seq, "flags": int(frame.flags),
                    }
                    data = _dumps_partial(header, self.command_channels, values)
                self._writer.add_message(self._json_command, publish_time_ns, data, frame.t_ns, seq)
        self._writer.add_message(self._raw_command, publish_time_ns, raw, frame.t_ns, seq)
        self.counts["command"] += 1
        self._dirty = True
        if time.monotonic() >= self._next_flush:
            self._flush()

    def emg(self, frame: EmgFrame, raw: bytes, t_ns: int) -> None:
        """Record a block of EMG samples.

        Parameters
        ----------
        frame : EmgFrame
        raw : bytes
            The frame's bytes as received (kept unchanged).
        t_ns : int
            When it arrived, ``time.time_ns()``.
        """
        if self.write_json:
            record = {
                "seq": frame.seq,
                "t_ns": frame.t_ns,
                "sample_rate_hz": float(frame.sample_rate_hz),
                "channels": [{"samples_V": row} for row in frame.samples.tolist()],
            }
            try:
                data = json.dumps(record, allow_nan=False, separators=(",", ":")).encode()
            except ValueError:  # a NaN sample: no index-preserving JSON form; the raw frame has it
                data = None
                self.counts["json_skipped"] += 1
        else:
            data = None
        self._add_block("emg", self._json_emg, self._raw_emg, frame, raw, t_ns, data)

    def samples(self, frame: EmgFrame, raw: bytes, t_ns: int) -> None:
        """Record a block of the device's DAQ samples (its ``samples`` topic).

        Parameters
        ----------
        frame : EmgFrame
            The decoded block, ``(n_channels, n_samples)`` in the channels' units.
        raw : bytes
            The frame's bytes as received (kept unchanged).
        t_ns : int
            When it arrived, ``time.time_ns()``.
        """
        data = self._samples_json(frame) if self.write_json else None
        self._add_block("samples", self._json_samples, self._raw_samples, frame, raw, t_ns, data)

    def _add_block(self, kind: str, json_channel, raw_channel, frame: EmgFrame, raw: bytes, t_ns: int,
                   data: bytes | None) -> None:
        """Write a block frame (EMG or DAQ samples): its JSON form if any, its raw bytes, then count it."""
        seq = frame.seq & _SEQ_MASK
        if data is not None:
            self._writer.add_message(json_channel, t_ns, data, frame.t_ns, seq)
        self._writer.add_message(raw_channel, t_ns, raw, frame.t_ns, seq)
        self.counts[kind] += 1
        self._dirty = True
        if time.monotonic() >= self._next_flush:
            self._flush()

    def _samples_json(self, frame: EmgFrame) -> bytes | None:
        rows = frame.samples.tolist()
        named = self.sample_channels
        if named and len(rows) != len(named):
            self.counts["json_skipped"] += 1  # not the declared channels: names would lie
            return None
        if named:
            channels = [{"name": n, **({"unit": u} if u else {}), "samples": row} for (n, u), row in zip(named, rows)]
        else:
            channels = [{"samples": row} for row in rows]
        record = {"seq": frame.seq, "t_ns": frame.t_ns, "sample_rate_hz": float(frame.sample_rate_hz), "channels": channels}
        try:
            return json.dumps(record, allow_nan=False, separators=(",", ":")).encode()
        except ValueError:  # a NaN sample: no index-preserving JSON form; the raw frame has it
            self.counts["json_skipped"] += 1
            return None

    def event(self, kind: str, t_ns: int, **fields: Any) -> None:
        """Record an event and flush at once (events are rare and matter).

        Parameters
        ----------
        kind : str
            ``"start"``, ``"stop"``, ``"gain_change"``, ``"estop"``, ``"fault"``, ...
        t_ns : int
            When it happened, ``time.time_ns()``.
        **fields
            The event's details (new gains, reason, ...), JSON-serialisable.
        """
        data = _dumps_event({"kind": str(kind), "t_ns": int(t_ns), **fields})
        self._writer.add_message(self._events, int(t_ns), data, int(t_ns), self.counts["events"])
        self.counts["events"] += 1
        self._dirty = True
        self._flush()

    # -- durability ------------------------------------------------------------
    def _flush(self) -> None:
        self._writer.flush()  # ends the chunk in progress and flushes the stream
        if self.fsync:
            os.fsync(self._stream.fileno())
        self.counts["flushes"] += 1
        self._dirty = False
        self._next_flush = time.monotonic() + self.flush_interval_s

    def flush(self) -> None:
        """Write out the chunk in progress and flush the file now."""
        if not self.closed:
            self._flush()

    def flush_if_due(self) -> None:
        """Flush if something was written and ``flush_interval_s`` has passed."""
        if not self.closed and self._dirty and time.monotonic() >= self._next_flush:
            self._flush()

    def close(self) -> None:
        """Write the summary and footer and close the file (idempotent)."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.finish()
            self._stream.flush()
            if self.fsync:
                os.fsync(self._stream.fileno())
        finally:
            self._stream.close()

    def __enter__(self) -> SessionRecorder:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


_STOP = object()
_KINDS = ("state", "command", "emg", "samples", "event")


def _lower_own_priority() -> None:
    # A thread inherits its creator's policy: started from the worker's SCHED_FIFO
    # main thread, the recorder would compete with the loop.  Back to SCHED_OTHER
    # (lowering needs no privilege; pid 0 is the calling thread on Linux).
    if hasattr(os, "sched_getscheduler"):
        try:
            if os.sched_getscheduler(0) != os.SCHED_OTHER:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass


class RecorderThread:
    """Feed a :class:`SessionRecorder` from other threads without ever blocking them.

    Callers put ``(kind, args)`` on an unbounded :class:`queue.SimpleQueue`
    (an append under a short lock, no I/O); a daemon thread, started at
    construction and running with the normal scheduling policy, takes them
    off, writes them, and flushes the file when the stream goes idle.  A
    failing write (full disk...) is counted and logged once, never raised to
    the caller; ``on_error`` (if given) is told of the first one, so that the
    session can end: no therapy goes on unrecorded.

    Parameters
    ----------
    recorder : SessionRecorder
        Owned by the thread from now on: do not call it directly any more.
    name : str
        Thread name.
    on_error : callable, optional
        Called once, from the writing thread, with a description of the first
        failed write (e.g. ``"OSError: [Errno 28] No space left on device"``).

    Notes
    -----
    The writing itself holds the GIL (``mcap``'s writer is pure Python; ending
    a chunk is about half a millisecond).  A real-time thread of the same
    process waiting for the GIL gets it after at most the interpreter's switch
    interval, 5 ms by default: a process that runs a 1 kHz loop next to a
    recorder should shorten it to 0.2 ms, as the session worker and the device
    node do (:func:`hardware.realtime.shorten_gil_switch_interval`).  Items
    still queued when the process is killed are lost with it (normally a few
    frames: the thread keeps up at over ten times 1 kHz).

    Attributes
    ----------
    errors : int
        Items whose write raised.
    last_error : str or None
    dropped : int
        Items submitted after :meth:`stop`.
    """

    def __init__(self, recorder: SessionRecorder, *, name: str = "session-recorder",
                 on_error: Callable[[str], None] | None = None):
        self.recorder = recorder
        self.on_error = on_error
        self.errors = 0
        self.last_error: str | None = None
        self.dropped = 0
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, kind: str, *args: Any, **fields: Any) -> None:
        """Queue one call of the recorder; returns at once.

        Parameters
        ----------
        kind : {"state", "command", "emg", "samples", "event"}
            The :class:`SessionRecorder` method to call.
        *args, **fields
            Its arguments, e.g. ``submit("state", frame, raw, time.time_ns())``
            or ``submit("event", "gain_change", time.time_ns(), K_ad=...)``.
        """
        if self._stopping:
            self.dropped += 1
            return
        self._queue.put((kind, args, fields))

    @property
    def backlog(self) -> int:
        """Items queued and not yet written (approximate)."""
        return self._queue.qsize()

    def _run(self) -> None:
        _lower_own_priority()
        rec = self.recorder
        calls = {kind: getattr(rec, kind) for kind in _KINDS}
        get = self._queue.get
        idle_s = rec.flush_interval_s / 2
        while True:
            try:
                item = get(timeout=idle_s)
            except queue.Empty:
                self._guard(rec.flush_if_due)
                continue
            if item is _STOP:
                break
            kind, args, fields = item
            try:
                calls[kind](*args, **fields)
            except Exception as exc:  # noqa: BLE001 - counted and logged, the session goes on
                self._failed(exc)
        self._guard(rec.close)

    def _guard(self, call) -> None:
        try:
            call()
        except Exception as exc:  # noqa: BLE001
            self._failed(exc)

    def _failed(self, exc: Exception) -> None:
        self.errors += 1
        self.last_error = f"{type(exc).__name__}: {exc}"
        if self.errors == 1:
            log.exception("recording %s: write failed; further failures only counted", self.recorder.path)
            if self.on_error is not None:
                try:
                    self.on_error(self.last_error)
                except Exception:  # noqa: BLE001 - the writer thread must go on (and close the file)
                    log.exception("recording %s: on_error failed", self.recorder.path)

    def stop(self, timeout: float | None = 10.0) -> bool:
        """Write everything queued so far, close the file and end the thread.

        Returns
        -------
        bool
            True if the thread finished within ``timeout``.
        """
        if not self._stopping:
            self._stopping = True
            self._queue.put(_STOP)
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def status(self) -> dict:
        """JSON-ready counters: messages written, errors, backlog."""
        return {
            **self.recorder.counts,
            "errors": self.errors,
            "last_error": self.last_error,
            "dropped": self.dropped,
            "backlog": self.backlog,
        }
