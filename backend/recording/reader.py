"""Read session recordings back: frames bit for bit, events, plot series, summaries, CSV.

Everything here is computed from the ``rehab-frame-v1`` raw channels (the
record of truth, see :mod:`backend.recording.writer`) and the ``/events``
channel; the JSON channels are for external viewers.

Files whose writer was killed have no summary, index or footer.  They are read
sequentially, chunk by chunk, up to the last complete chunk: a truncated or
corrupt chunk is skipped (its CRC or decompression fails) and the end of the
data ends the recording, with :attr:`Recording.truncated` set and the reason in
:attr:`Recording.truncation_reason`.

Time axis: ``t_s`` is the state frame's ``t_ns`` (the device's clock) minus
that of the first state frame of the recording, in seconds.

Commands are paired with state frames by ``state_seq`` (the command answers
that state frame); a command whose state frame is not in the recording is
paired by time with the last state frame received at or before it was
published, if that one has no command yet.

A device's DAQ sample blocks (its ``samples`` topic, ``/raw/samples``) come
back as one array with :func:`sample_stream`, lost blocks counted.
"""

from __future__ import annotations

import csv
import json
import math
import os
import struct
import zlib
from array import array
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from io import BytesIO
from typing import IO, Any

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Metadata

from backend.recording.writer import FORMAT_VERSION, RAW_MESSAGE_ENCODING, TOPICS
from hardware.protocol.frames import (
    SCHEMA_VERSION,
    CommandFrame,
    EmgFrame,
    FrameDecodeError,
    FrameType,
    StateFrame,
    decode,
)

__all__ = ["Recording", "RecordingError", "SampleStream", "open_recording", "sample_stream", "to_csv"]

_SEQ_MOD = 1 << 32
_KIND_TOPICS = {
    "state": TOPICS["raw_state"],
    "command": TOPICS["raw_command"],
    "emg": TOPICS["raw_emg"],
    "samples": TOPICS["raw_samples"],
}
# "emg" and "samples" frames are both EmgFrame: the topic tells them apart.
_KIND_TYPES = {"state": StateFrame, "command": CommandFrame, "emg": EmgFrame, "samples": EmgFrame}
# Record lengths beyond this are garbage from a torn write, not a real record.
_RECORD_SIZE_LIMIT = 1 << 30


class RecordingError(ValueError):
    """The file is not a readable session recording."""


@dataclass
class _Scan:
    """What a sequential pass over the file found besides the messages."""

    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = False  # footer and closing magic read
    truncation_reason: str | None = None
    bad_chunks: int = 0
    orphan_messages: int = 0  # messages whose channel record was lost


_MAGIC = b"\x89MCAP0\r\n"
_RECORD = struct.Struct("<BQ")  # opcode, content length
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_MESSAGE_HEADER = _MESSAGE.size
_PARSED = (Opcode.CHUNK, Opcode.CHANNEL, Opcode.METADATA, Opcode.FOOTER)


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame  # only files written with compression="lz4" need it

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise RecordingError(f"unsupported chunk compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size or (chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc):
        raise RecordingError("chunk CRC or size mismatch")
    return data


def _scan(
    path: str,
    topics: set[str],
    scan: _Scan,
    *,
    channel_ids: dict[str, int] | None = None,
    stop_at_first_chunk: bool = False,
) -> Iterator[tuple[str, int, bytes]]:
    """Yield ``(topic, log_time_ns, data)`` of the messages on ``topics``, in file order.

    A lean sequential walk over the MCAP records (the layout of the MCAP spec,
    version 0), parsing only chunks, channels, metadata and the footer, with
    :mod:`mcap`'s record classes for those.  It is several times faster than
    :class:`mcap.stream_reader.StreamReader`, which builds an object for every
    message and index entry, and it treats a short read anywhere as the end
    of what the writer got to disk.  ``channel_ids`` (topic -> id, from the
    session metadata) stands in for channel records lost with a damaged first
    chunk; a channel record read from the file takes precedence.
    """
    channel_ids = channel_ids or {}
    wanted = {i: topic for topic, i in channel_ids.items() if topic in topics}  # id -> topic asked for
    known = set(channel_ids.values())

    def channel(content: bytes) -> None:
        try:
            record = Channel.read(ReadDataStream(BytesIO(content)))
        except Exception:  # noqa: BLE001 - a damaged summary record: the metadata's ids stand in
            return
        known.add(record.id)
        if record.topic in topics:
            wanted[record.id] = record.topic
        else:
            wanted.pop(record.id, None)

    with open(path, "rb") as f:
        if f.read(len(_MAGIC)) != _MAGIC:
            raise RecordingError(f"{path}: not an MCAP file")
        while True:
            head = f.read(_RECORD.size)
            if len(head) < _RECORD.size:
                scan.truncation_reason = scan.truncation_reason or "file ends without a footer"
                return
            opcode, length = _RECORD.unpack(head)
            if length > _RECORD_SIZE_LIMIT:
                scan.truncation_reason = "torn record header"
                return
            if opcode not in _PARSED:
                f.seek(length, os.SEEK_CUR)  # indexes, statistics, schemas: not needed
                continue
            content = f.read(length)
            if len(content) < length:
                scan.truncation_reason = scan.truncation_reason or "file ends inside a record"
                return
            if opcode == Opcode.FOOTER:
                scan.complete = f.read(len(_MAGIC)) == _MAGIC
                if not scan.complete:
                    scan.truncation_reason = "file ends inside the closing magic"
                return
            if opcode == Opcode.METADATA:
                try:
                    record = Metadata.read(ReadDataStream(BytesIO(content)))
                except Exception:  # noqa: BLE001 - damaged: without it the file is refused as not ours
                    continue
                scan.metadata[record.name] = dict(record.metadata)
                continue
            if opcode == Opcode.CHANNEL:  # outside chunks: the summary's repeated channels
                channel(content)
                continue
            if stop_at_first_chunk:
                return
            try:
                data = _decompress(Chunk.read(ReadDataStream(BytesIO(content))))
            except Exception as exc:  # noqa: BLE001 - zstd, lz4, CRC, struct: a damaged chunk
                scan.bad_chunks += 1
                scan.truncation_reason = f"unreadable chunk ({type(exc).__name__}: {exc})"
                continue
            offset, end = 0, len(data)
            while offset + _RECORD.size <= end:
                opcode, length = _RECORD.unpack_from(data, offset)
                body = offset + _RECORD.size
                offset = body + length
                if opcode == Opcode.MESSAGE:
                    channel_id, _seq, log_time, _publish = _MESSAGE.unpack_from(data, body)
                    topic = wanted.get(channel_id)
                    if topic is not None:
                        yield topic, log_time, data[body + _MESSAGE_HEADER : offset]
                    elif channel_id not in known:
                        scan.orphan_messages += 1
                elif opcode == Opcode.CHANNEL:
                    channel(data[body:offset])


def _unwrap_u32(raw: np.ndarray, reference: int | None = None) -> np.ndarray:
    """Unwrap u32 sequence numbers into int64, the first one nearest ``reference``."""
    raw = raw.astype(np.int64)
    if len(raw) == 0:
        return raw
    step = np.diff(raw)
    step = (step + _SEQ_MOD // 2) % _SEQ_MOD - _SEQ_MOD // 2  # each step in [-2**31, 2**31)
    first = int(raw[0])
    if reference is not None:
        first += round((reference - first) / _SEQ_MOD) * _SEQ_MOD
    return first + np.concatenate(([0], np.cumsum(step)))


@dataclass
class _Tables:
    """Every state and command frame of a recording as columns."""

    state_seq_u32: np.ndarray
    state_seq: np.ndarray  # unwrapped
    state_t_ns: np.ndarray
    state_log_ns: np.ndarray
    state_flags: np.ndarray
    state_command_seq: np.ndarray
    state_values: np.ndarray  # (n_state, n_state_channels)
    command_seq: np.ndarray
    command_t_ns: np.ndarray
    command_log_ns: np.ndarray
    command_state_seq: np.ndarray
    command_values: np.ndarray  # (n_command, n_command_channels)
    matched_command: np.ndarray  # (n_state, n_command_channels), NaN where no command
    commands_unmatched: int
    emg_frames: int
    samples_frames: int
    undecodable: int
    events: list[dict]

    @property
    def t_s(self) -> np.ndarray:
        if len(self.state_t_ns) == 0:
            return np.zeros(0)
        return (self.state_t_ns - self.state_t_ns[0]) * 1e-9


class Recording:
    """A session recording opened for reading (see :func:`open_recording`).

    Attributes
    ----------
    path : str
    session_id, device_id, device_kind : str
    state_channels, command_channels : tuple of str
        Channel names in frame order.
    units : dict of str to str
        Unit of every state and command channel.
    sample_channels, sample_units : tuple of str
        Names and units of the ``samples`` frames' channels in frame order
        (empty when the recorder was not given them, and in older recordings).
    metadata : dict
        The caller's metadata given to the recorder, values decoded from JSON.
    session : dict of str to str
        The ``rehab.session`` metadata record as written.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)
        head = _Scan()
        for _ in _scan(self.path, set(), head, stop_at_first_chunk=True):
            pass
        session = head.metadata.get("rehab.session")
        if session is None or session.get("format") != FORMAT_VERSION:
            raise RecordingError(f"{self.path}: not a {FORMAT_VERSION} session recording")
        if session.get("raw_message_encoding") != RAW_MESSAGE_ENCODING:
            raise RecordingError(f"{self.path}: raw encoding {session.get('raw_message_encoding')!r} not supported")
        self.session = session
        self.session_id = session["session_id"]
        self.device_id = session["device_id"]
        self.device_kind = session["device_kind"]
        state = json.loads(session["state_channels"])
        command = json.loads(session["command_channels"])
        self.state_channels = tuple(c["name"] for c in state)
        self.command_channels = tuple(c["name"] for c in command)
        self.units = {c["name"]: c["unit"] for c in (*state, *command)}
        # Kept apart from ``units``: a sample channel may share a state channel's name (force_N).
        samples = json.loads(session.get("sample_channels", "[]"))
        self.sample_channels = tuple(c["name"] for c in samples)
        self.sample_units = tuple(c["unit"] for c in samples)
        self.metadata = {k: json.loads(v) for k, v in head.metadata.get("rehab.metadata", {}).items()}
        self._channel_ids = {str(k): int(v) for k, v in json.loads(session.get("channel_ids", "{}")).items()}
        self._scan_info = _Scan()

    # -- raw access --------------------------------------------------------------
    def frames(self, kind: str) -> Iterator[tuple[StateFrame | CommandFrame | EmgFrame, bytes]]:
        """Yield every recorded frame of one kind, in file order, with its bytes.

        Parameters
        ----------
        kind : {"state", "command", "emg", "samples"}
            ``"samples"``: the device's DAQ sample blocks (``/raw/samples``),
            EmgFrame like ``"emg"``'s but never mixed with them.

        Yields
        ------
        frame : StateFrame, CommandFrame or EmgFrame
            Decoded from ``raw``.
        raw : bytes
            The frame exactly as it was received or published.

        Notes
        -----
        Streams the file: nothing is kept in memory between frames.  Bytes that
        do not decode as a frame of this kind are skipped (counted in
        :meth:`summary` as ``undecodable_frames``).
        """
        if kind not in _KIND_TOPICS:
            raise ValueError(f"kind must be one of {sorted(_KIND_TOPICS)}, not {kind!r}")
        expected = _KIND_TYPES[kind]
        for _topic, _log_time, raw in _scan(self.path, {_KIND_TOPICS[kind]}, _Scan(), channel_ids=self._channel_ids):
            try:
                frame = decode(raw)
            except FrameDecodeError:
                continue
            if isinstance(frame, expected):
                yield frame, raw

    def sample_stream(self) -> SampleStream:
        """The DAQ sample blocks joined into one array: :func:`sample_stream` of this recording."""
        return sample_stream(self)

    def events(self) -> list[dict]:
        """Every recorded event, ordered by ``t_ns``.

        Returns
        -------
        list of dict
            ``{"kind": str, "t_ns": int, **fields}`` as given to
            :meth:`SessionRecorder.event`.
        """
        return [dict(e) for e in self._tables.events]

    @property
    def truncated(self) -> bool:
        """True when the file has no footer (its writer did not close it) or a bad chunk."""
        self._tables  # noqa: B018 - the full pass finds out
        return not self._scan_info.complete or self._scan_info.bad_chunks > 0

    @property
    def truncation_reason(self) -> str | None:
        self._tables  # noqa: B018
        return self._scan_info.truncation_reason if self.truncated else None

    # -- tables --------------------------------------------------------------------
    @cached_property
    def _tables(self) -> _Tables:
        n_s, n_c = len(self.state_channels), len(self.command_channels)
        # Frames go straight into one buffer per stream (and log times into an
        # int64 array): a 30-minute session is millions of frames, and a list of
        # bytes objects would cost more than twice the data in object headers.
        streams = {
            TOPICS["raw_state"]: (_STATE_LAYOUT, n_s, bytearray(), array("q")),
            TOPICS["raw_command"]: (_COMMAND_LAYOUT, n_c, bytearray(), array("q")),
        }
        sizes = {topic: layout.size(n) for topic, (layout, n, _, _) in streams.items()}
        events: list[dict] = []
        emg = samples = undecodable = 0
        topics = {TOPICS["raw_state"], TOPICS["raw_command"], TOPICS["raw_emg"], TOPICS["raw_samples"], TOPICS["events"]}
        for topic, log_time, data in _scan(self.path, topics, self._scan_info, channel_ids=self._channel_ids):
            if topic == TOPICS["events"]:
                try:
                    events.append(json.loads(data))
                except ValueError:
                    undecodable += 1
            elif topic == TOPICS["raw_emg"]:
                emg += 1
            elif topic == TOPICS["raw_samples"]:
                samples += 1
            elif len(data) == sizes[topic]:
                _, _, buffer, logs = streams[topic]
                buffer += data
                logs.append(log_time)
            else:  # another channel count or not a frame: not this session's layout
                undecodable += 1
        s, bad_s = _columns(*streams[TOPICS["raw_state"]])
        c, bad_c = _columns(*streams[TOPICS["raw_command"]])
        undecodable += bad_s + bad_c
        s_seq, s_t, s_log, s_flags, s_cseq, s_vals = (
            s["seq"], s["t_ns"], s["log_ns"], s["flags"], s["command_seq"], s["values"]
        )
        c_seq, c_t, c_log, c_sseq, c_vals = c["seq"], c["t_ns"], c["log_ns"], c["state_seq"], c["values"]
        events.sort(key=lambda e: e.get("t_ns", 0))

        state_seq_u32 = s_seq
        state_seq = _unwrap_u32(state_seq_u32)
        state_values = s_vals
        state_log = s_log
        command_values = c_vals
        command_log = c_log
        command_state_seq = _unwrap_u32(c_sseq, int(state_seq[0]) if len(state_seq) else None)
        matched, unmatched = _match_commands(state_seq, state_log, command_state_seq, command_log, command_values)
        return _Tables(
            state_seq_u32=state_seq_u32,
            state_seq=state_seq,
            state_t_ns=s_t,
            state_log_ns=state_log,
            state_flags=s_flags,
            state_command_seq=s_cseq,
            state_values=state_values,
            command_seq=_unwrap_u32(c_seq),
            command_t_ns=c_t,
            command_log_ns=command_log,
            command_state_seq=command_state_seq,
            command_values=command_values,
            matched_command=matched,
            commands_unmatched=unmatched,
            emg_frames=emg,
            samples_frames=samples,
            undecodable=undecodable,
            events=events,
        )

    def arrays(self) -> dict[str, dict[str, np.ndarray]]:
        """Every state and command frame as full-resolution columns, for analyses.

        Returns
        -------
        dict
            ``{"state": {"seq", "t_ns", "flags", <state channel>, ...},
            "command": {"seq", "state_seq", "t_ns", <command channel>, ...}}``,
            one row per frame in file order.  ``seq`` and ``state_seq`` are
            unwrapped past 2**32 (a command's ``state_seq`` on the scale of the
            state frames' ``seq``, so the two compare directly).  Read-only
            views of the loaded tables: copy before changing them.
        """
        tb = self._tables

        def frozen(a: np.ndarray) -> np.ndarray:
            view = a.view()
            view.flags.writeable = False
            return view

        state = {"seq": tb.state_seq, "t_ns": tb.state_t_ns, "flags": tb.state_flags}
        state.update({name: tb.state_values[:, i] for i, name in enumerate(self.state_channels)})
        command = {"seq": tb.command_seq, "state_seq": tb.command_state_seq, "t_ns": tb.command_t_ns}
        command.update({name: tb.command_values[:, i] for i, name in enumerate(self.command_channels)})
        return {"state": {k: frozen(v) for k, v in state.items()}, "command": {k: frozen(v) for k, v in command.items()}}

    def _column(self, name: str) -> np.ndarray:
        tables = self._tables
        if name in self.state_channels:
            return tables.state_values[:, self.state_channels.index(name)]
        if name in self.command_channels:
            return tables.matched_command[:, self.command_channels.index(name)]
        raise KeyError(
            f"no channel {name!r}; state: {', '.join(self.state_channels)}; "
            f"command: {', '.join(self.command_channels)}"
        )

    # -- views -----------------------------------------------------------------------
    def series(
        self,
        channels: Sequence[str],
        t0_s: float | None = None,
        t1_s: float | None = None,
        max_points: int = 2000,
    ) -> dict:
        """Channels over time for a plot, decimated by min/max buckets.

        Parameters
        ----------
        channels : sequence of str
            State and/or command channel names (command values are those of
            the command answering each state frame).
        t0_s, t1_s : float, optional
            Window, in seconds since the first state frame, both ends included.
        max_points : int
            At most this many points per channel.

        Returns
        -------
        dict
            ``{"t_s": ndarray, "n_samples": int, "decimated": bool,
            "channels": {name: {"unit": str, "min": ndarray, "max": ndarray,
            "mean": ndarray}}}``, every array of the same length.  When the
            window has more than ``max_points`` state frames, they are cut into
            ``max_points`` consecutive buckets of (almost) equal count, and
            ``t_s`` is each bucket's mean time; ``min`` and ``max`` keep the
            extremes, so a one-sample spike survives any decimation.
            Otherwise every sample is returned with ``min == max == mean``.
            NaN (a state frame without a command) is ignored in a bucket, and
            is NaN where the whole bucket has none.
        """
        if max_points < 1:
            raise ValueError("max_points must be at least 1")
        columns = [self._column(name) for name in channels]  # KeyError first, before any work
        t = self._tables.t_s
        keep = np.ones(len(t), dtype=bool)
        if t0_s is not None:
            keep &= t >= t0_s
        if t1_s is not None:
            keep &= t <= t1_s
        t = t[keep]
        columns = [c[keep] for c in columns]
        n = len(t)
        out: dict[str, Any] = {"t_s": t, "n_samples": n, "decimated": n > max_points, "channels": {}}
        if n <= max_points:
            for name, col in zip(channels, columns):
                out["channels"][name] = {"unit": self.units[name], "min": col.copy(), "max": col.copy(), "mean": col.copy()}
            return out
        starts = np.linspace(0, n, max_points + 1).astype(np.int64)[:-1]  # distinct since n > max_points
        counts = np.diff(np.append(starts, n))
        out["t_s"] = np.add.reduceat(t, starts) / counts
        with np.errstate(invalid="ignore"):
            for name, col in zip(channels, columns):
                finite = ~np.isnan(col)
                sums = np.add.reduceat(np.where(finite, col, 0.0), starts)
                n_finite = np.add.reduceat(finite.astype(np.int64), starts)
                out["channels"][name] = {
                    "unit": self.units[name],
                    # fmin/fmax skip NaN, unlike minimum/maximum
                    "min": np.fmin.reduceat(col, starts),
                    "max": np.fmax.reduceat(col, starts),
                    "mean": np.where(n_finite > 0, sums / np.maximum(n_finite, 1), np.nan),
                }
        return out

    def summary(self) -> dict:
        """Numbers of a session for its record (JSON-ready).

        Returns
        -------
        dict
            ``session_id``, ``device_id``, ``device_kind``; ``truncated`` and
            ``truncation_reason``; ``start_ns`` (first state frame's ``t_ns``);
            ``duration_s`` (first to last state frame); ``frames`` (state
            frames recorded), ``lost_frames`` (missing in sequence gaps),
            ``repeated_or_reordered_frames``; ``commands``,
            ``commands_unmatched``; ``emg_frames``; ``samples_frames``
            (blocks on ``/raw/samples``); ``undecodable_frames``;
            ``channels``: per state and command channel ``{"unit", "min",
            "max", "mean", "rms", "samples"}`` over its finite values (command
            channels over every command frame); ``tracking_error_rms_m`` and
            ``tracking_error_rms_mm`` (x_m of each state frame against x_c_m of
            the command answering it, pneumatic rig; None elsewhere),
            ``tracking_error_samples``; ``peak_interaction_force_N`` (largest
            ``|force_N|``); ``events``: count by kind.
        """
        tb = self._tables
        n = len(tb.state_seq)
        steps = np.diff(tb.state_seq)
        channels: dict[str, dict] = {}
        for i, name in enumerate(self.state_channels):
            channels[name] = _stats(tb.state_values[:, i], self.units[name])
        for i, name in enumerate(self.command_channels):
            channels[name] = _stats(tb.command_values[:, i], self.units[name])

        tracking_rms_m = None
        tracking_n = 0
        if "x_m" in self.state_channels and "x_c_m" in self.command_channels:
            err = self._column("x_m") - self._column("x_c_m")
            err = err[np.isfinite(err)]
            tracking_n = int(len(err))
            if tracking_n:
                tracking_rms_m = float(np.sqrt(np.mean(err * err)))
        peak_force = None
        if "force_N" in self.state_channels:
            force = self._column("force_N")
            force = force[np.isfinite(force)]
            if len(force):
                peak_force = float(np.max(np.abs(force)))
        return {
            "session_id": self.session_id,
            "device_id": self.device_id,
            "device_kind": self.device_kind,
            "truncated": self.truncated,
            "truncation_reason": self.truncation_reason,
            "start_ns": int(tb.state_t_ns[0]) if n else None,
            "duration_s": float((tb.state_t_ns[-1] - tb.state_t_ns[0]) * 1e-9) if n else 0.0,
            "frames": n,
            "lost_frames": int(np.sum(steps[steps > 1] - 1)),
            "repeated_or_reordered_frames": int(np.sum(steps <= 0)),
            "commands": int(len(tb.command_seq)),
            "commands_unmatched": tb.commands_unmatched,
            "emg_frames": tb.emg_frames,
            "samples_frames": tb.samples_frames,
            "undecodable_frames": tb.undecodable,
            "channels": channels,
            "tracking_error_rms_m": tracking_rms_m,
            "tracking_error_rms_mm": None if tracking_rms_m is None else tracking_rms_m * 1e3,
            "tracking_error_samples": tracking_n,
            "peak_interaction_force_N": peak_force,
            "events": dict(Counter(str(e.get("kind")) for e in tb.events)),
        }


def _stats(values: np.ndarray, unit: str) -> dict:
    values = values[np.isfinite(values)]
    if len(values) == 0:
        return {"unit": unit, "min": None, "max": None, "mean": None, "rms": None, "samples": 0}
    return {
        "unit": unit,
        "min": float(np.min(values)),
        "max": float(np.max(values)),
        "mean": float(np.mean(values)),
        "rms": float(np.sqrt(np.mean(values * values))),
        "samples": int(len(values)),
    }


@dataclass(frozen=True)
class _Layout:
    """Where a frame type's fields are, as :func:`hardware.protocol.frames.encode` packs them."""

    frame_type: FrameType
    fields: tuple[tuple[str, str, int], ...]  # name, numpy type, byte offset
    values_offset: int
    frame_class: type

    def size(self, n: int) -> int:
        """Bytes of a frame with ``n`` float64 channels."""
        return self.values_offset + 8 * n


# Header "<2sBBIQ": magic 0, schema 2, type 3, seq 4, t_ns 8; then the body.
_HEADER_FIELDS = (("magic", "S2", 0), ("version", "u1", 2), ("type", "u1", 3), ("seq", "<u4", 4), ("t_ns", "<u8", 8))
_STATE_LAYOUT = _Layout(
    FrameType.STATE,
    _HEADER_FIELDS + (("flags", "<u2", 16), ("n", "<u2", 18), ("command_seq", "<u4", 20)),
    24,
    StateFrame,
)
_COMMAND_LAYOUT = _Layout(
    FrameType.COMMAND,
    _HEADER_FIELDS + (("session_tag", "<u4", 16), ("state_seq", "<u4", 20), ("flags", "<u2", 24), ("n", "<u2", 26)),
    28,
    CommandFrame,
)


def _columns(layout: _Layout, n: int, buffer: bytearray, log_ns: array) -> tuple[dict[str, np.ndarray], int]:
    """Decode a buffer of same-size frames into columns, and count the rows that are not frames.

    One ``np.frombuffer`` over all frames instead of a ``decode`` call per
    frame.  The first and last rows are checked against
    :func:`hardware.protocol.frames.decode`, so a change of the frame layout
    fails loudly instead of reading garbage.
    """
    size = layout.size(n)
    dtype = np.dtype(
        {
            "names": [f[0] for f in layout.fields] + ["values"],
            "formats": [f[1] for f in layout.fields] + [("<f8", (n,))],
            "offsets": [f[2] for f in layout.fields] + [layout.values_offset],
            "itemsize": size,
        }
    )
    table = np.frombuffer(buffer, dtype=dtype)
    ok = (
        (table["magic"] == b"RC")
        & (table["version"] == SCHEMA_VERSION)
        & (table["type"] == layout.frame_type)
        & (table["n"] == n)
    )
    index = np.flatnonzero(ok)
    for i in (index[0], index[-1]) if len(index) else ():
        frame = decode(bytes(buffer[i * size : (i + 1) * size]))
        if not (
            isinstance(frame, layout.frame_class)
            and frame.seq == int(table["seq"][i])
            and frame.t_ns == int(table["t_ns"][i])
            and frame.values == tuple(table["values"][i].tolist())
        ):
            raise RuntimeError("recording reader's frame layout no longer matches hardware.protocol.frames")
    table = table[index]
    columns = {name: table[name].astype(np.int64) for name, _, _ in layout.fields if name != "magic"}
    columns["values"] = np.array(table["values"], dtype=np.float64).reshape(-1, n)
    columns["log_ns"] = np.frombuffer(log_ns, dtype=np.int64)[index] if len(log_ns) else np.zeros(0, np.int64)
    return columns, int(len(ok) - len(index))


def _match_commands(
    state_seq: np.ndarray,
    state_log_ns: np.ndarray,
    command_state_seq: np.ndarray,
    command_log_ns: np.ndarray,
    command_values: np.ndarray,
) -> tuple[np.ndarray, int]:
    """Command values aligned to state rows (NaN where none), and the count left unpaired."""
    n_state = len(state_seq)
    matched = np.full((n_state, command_values.shape[1]), np.nan)
    if n_state == 0 or len(command_state_seq) == 0:
        return matched, int(len(command_state_seq))
    unique_seq, first_row = np.unique(state_seq, return_index=True)
    pos = np.clip(np.searchsorted(unique_seq, command_state_seq), 0, len(unique_seq) - 1)
    by_seq = unique_seq[pos] == command_state_seq
    rows = np.where(by_seq, first_row[pos], -1)
    # The state frame a command answers may be missing from the recording (the
    # queue was cut by a crash, or the frame was recorded elsewhere): fall back
    # to the last state frame received before the command left, if still free.
    lost = np.flatnonzero(~by_seq)
    if len(lost):
        taken = np.zeros(n_state, dtype=bool)
        taken[rows[by_seq]] = True
        order = np.argsort(state_log_ns, kind="stable")
        sorted_log = state_log_ns[order]
        for i in lost:
            k = int(np.searchsorted(sorted_log, command_log_ns[i], side="right")) - 1
            if k >= 0 and not taken[order[k]]:
                rows[i] = order[k]
                taken[order[k]] = True
    ok = rows >= 0
    matched[rows[ok]] = command_values[ok]
    return matched, int(np.count_nonzero(~ok))


def open_recording(path: str | os.PathLike) -> Recording:
    """Open a session recording, complete or cut short by a crash.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Recording
        Only the metadata is read here; frames are read on first use.

    Raises
    ------
    RecordingError
        The file is not a session recording of this format.
    """
    return Recording(path)


@dataclass(frozen=True)
class SampleStream:
    """A recording's DAQ sample blocks (the device's ``samples`` topic) as one array.

    Blocks are in sequence-number order (duplicates dropped) and joined end to
    end, so that ``samples[:, k]`` is the ``k``-th sample received.  A lost
    block is *not* bridged: it is counted in ``gaps``, and the join then
    jumps at that block boundary (``block_start``/``seq`` say where; see
    :meth:`longest_run`).  Anything that treats the array as evenly sampled
    (an identification fit, a spectrum) must refuse a stream with
    ``gaps > 0`` or take :meth:`longest_run`.

    Attributes
    ----------
    samples : ndarray of float64, shape (n_channels, n_samples)
        The channels in frame order, in their units (float32 on the wire,
        widened here).
    sample_rate_hz : float
        The blocks' sampling rate (NaN when there are no blocks).
    t_ns : ndarray of int64, shape (blocks,)
        Each block's frame ``t_ns``: the sender's wall clock when it made the
        block (about its last sample, not its first), ns since the Unix epoch.
    seq : ndarray of int64, shape (blocks,)
        Each block's sequence number, unwrapped past 2**32.
    block_start : ndarray of int64, shape (blocks,)
        Index in ``samples`` of each block's first sample.
    gaps : int
        Blocks missing between the first and the last one recorded (missing
        sequence numbers; blocks before the first or after the last recorded
        one are not counted).
    blocks : int
        Blocks in the stream.
    duplicates : int
        Blocks dropped because their sequence number was already in the stream.
    channels, units : tuple of str
        Channel names and units in frame order, as the recorder was given them
        (empty when it was not, or when their count is not the blocks').
    """

    samples: np.ndarray
    sample_rate_hz: float
    t_ns: np.ndarray
    seq: np.ndarray
    block_start: np.ndarray
    gaps: int
    blocks: int
    duplicates: int = 0
    channels: tuple[str, ...] = ()
    units: tuple[str, ...] = ()

    @property
    def n_samples(self) -> int:
        """Samples per channel."""
        return int(self.samples.shape[1])

    def channel(self, name: str) -> np.ndarray:
        """One channel's samples by name (raises ``KeyError`` when not named)."""
        if name not in self.channels:
            raise KeyError(f"no sample channel {name!r}; channels: {', '.join(self.channels) or 'not named'}")
        return self.samples[self.channels.index(name)]

    def longest_run(self) -> SampleStream:
        """The longest stretch of consecutive blocks (most samples; the first on a tie), ``gaps == 0``.

        Returns
        -------
        SampleStream
            The whole stream when it has no gap.
        """
        if self.gaps == 0:
            return self
        breaks = np.flatnonzero(np.diff(self.seq) != 1) + 1  # first block of each run after the first
        starts = np.concatenate(([0], breaks))
        stops = np.concatenate((breaks, [self.blocks]))
        edges = np.append(self.block_start, self.n_samples)  # block j is samples edges[j]:edges[j + 1]
        lengths = edges[stops] - edges[starts]
        i = int(np.argmax(lengths))  # argmax takes the first of equal maxima
        a, b = int(starts[i]), int(stops[i])
        s0, s1 = int(edges[a]), int(edges[b])
        return SampleStream(
            samples=self.samples[:, s0:s1],
            sample_rate_hz=self.sample_rate_hz,
            t_ns=self.t_ns[a:b],
            seq=self.seq[a:b],
            block_start=self.block_start[a:b] - s0,
            gaps=0,
            blocks=b - a,
            duplicates=0,
            channels=self.channels,
            units=self.units,
        )


def sample_stream(recording: str | os.PathLike | Recording) -> SampleStream:
    """Every DAQ sample block of a recording (``/raw/samples``) joined into one array.

    Parameters
    ----------
    recording : str, os.PathLike or Recording
        The recording's path, or the recording opened.

    Returns
    -------
    SampleStream
        All blocks in sequence order, lost blocks counted in ``gaps`` and not
        bridged (see :class:`SampleStream`); an empty stream (``blocks == 0``,
        ``samples`` of shape ``(len(channels), 0)``, NaN rate) when the
        recording has none.

    Raises
    ------
    RecordingError
        If the file is not a session recording, or its blocks change channel
        count or sampling rate (they are then not one stream).

    Examples
    --------
    >>> stream = sample_stream("session.mcap")  # doctest: +SKIP
    >>> if stream.gaps:  # doctest: +SKIP
    ...     raise ValueError(f"{stream.gaps} sample blocks lost")
    >>> force_N = stream.channel("force_N")  # doctest: +SKIP
    """
    rec = recording if isinstance(recording, Recording) else open_recording(recording)
    seq_u32: list[int] = []
    t_ns: list[int] = []
    blocks: list[np.ndarray] = []
    rate = n_channels = None
    for frame, _raw in rec.frames("samples"):
        shape = frame.samples.shape
        if n_channels is None:
            n_channels, rate = shape[0], float(frame.sample_rate_hz)
        elif shape[0] != n_channels or float(frame.sample_rate_hz) != rate:
            raise RecordingError(
                f"{rec.path}: samples block {frame.seq} has {shape[0]} channels at {frame.sample_rate_hz:g} Hz, "
                f"the first had {n_channels} at {rate:g} Hz"
            )
        seq_u32.append(frame.seq)
        t_ns.append(frame.t_ns)
        blocks.append(frame.samples)
    named = rec.sample_channels if n_channels is None or len(rec.sample_channels) == n_channels else ()
    units = rec.sample_units if named else ()
    if not blocks:
        empty = np.zeros(0, dtype=np.int64)
        return SampleStream(np.zeros((len(named), 0)), math.nan, empty, empty, empty, 0, 0, 0, named, units)
    seq = _unwrap_u32(np.array(seq_u32, dtype=np.int64))
    order = np.argsort(seq, kind="stable")  # file order is arrival order; seq is the sender's
    first = np.concatenate(([True], np.diff(seq[order]) != 0))
    duplicates = int(np.count_nonzero(~first))
    order = order[first]
    seq = seq[order]
    lengths = np.array([blocks[i].shape[1] for i in order], dtype=np.int64)
    samples = np.concatenate([blocks[i] for i in order], axis=1).astype(np.float64)
    return SampleStream(
        samples=samples,
        sample_rate_hz=rate,
        t_ns=np.array(t_ns, dtype=np.int64)[order],
        seq=seq,
        block_start=np.concatenate(([0], np.cumsum(lengths)[:-1])).astype(np.int64),
        gaps=int(np.sum(np.diff(seq) - 1)),
        blocks=int(len(order)),
        duplicates=duplicates,
        channels=named,
        units=units,
    )


def _cell(values: list) -> list:
    # csv writes repr(float), so floats round-trip; NaN becomes an empty cell.
    return [None if isinstance(v, float) and math.isnan(v) else v for v in values]


def to_csv(recording: Recording, file_obj: IO[str], channels: Sequence[str] | None = None, *, block_rows: int = 10000) -> int:
    """Write one CSV row per state frame, streaming.

    Parameters
    ----------
    recording : Recording
    file_obj : text file
        Opened with ``newline=""``, as :mod:`csv` wants.
    channels : sequence of str, optional
        State and command channels to write, in this order; default every state
        channel then every command channel.
    block_rows : int
        Rows formatted per write.

    Returns
    -------
    int
        Rows written (the header not counted).

    Notes
    -----
    Columns: ``t_s [s]`` (since the first state frame), ``seq``, ``flags``,
    then ``<channel> [<unit>]``.  Command columns hold the command answering
    that state frame, empty where there was none.
    """
    names = list(recording.state_channels + recording.command_channels) if channels is None else list(channels)
    columns = [recording._column(name) for name in names]
    tables = recording._tables
    writer = csv.writer(file_obj)
    writer.writerow(["t_s [s]", "seq", "flags", *(f"{name} [{recording.units[name]}]" for name in names)])
    t_s = tables.t_s
    n = len(t_s)
    for start in range(0, n, block_rows):
        stop = min(start + block_rows, n)
        block = [
            t_s[start:stop].tolist(),
            tables.state_seq_u32[start:stop].tolist(),
            tables.state_flags[start:stop].tolist(),
            *(_cell(c[start:stop].tolist()) for c in columns),
        ]
        writer.writerows(zip(*block))
    return n
