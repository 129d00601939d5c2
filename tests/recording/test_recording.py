"""Session recordings: bit-for-bit raw frames, JSON channels, crash safety, series, CSV, summary."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections import Counter
from pathlib import Path

import jsonschema_rs
import numpy as np
import pytest
from mcap.reader import make_reader

from backend.recording import (
    RAW_MESSAGE_ENCODING,
    RAW_SCHEMA_PREFIX,
    TOPICS,
    RecorderThread,
    SessionRecorder,
    open_recording,
    to_csv,
)
from hardware.protocol.frames import CommandFrame, EmgFrame, StateFlags, StateFrame, encode
from hardware.protocol.schemas import PNEUMATIC_COMMAND, PNEUMATIC_STATE

ROOT = Path(__file__).resolve().parents[2]
T0_NS = 1_700_000_000_000_000_000
PERIOD_NS = 1_000_000
N_STATES = 4000
SEQ_BASE = 2**32 - 1500  # the device's sequence number wraps mid-session
LOST = {101, 102, 103, 2000}  # period indices whose state frame never arrived
NO_COMMAND_EVERY = 500  # every 500th state frame got no command
SPIKE_INDEX = 1234  # period index of a one-sample force spike
SPIKE_N = 900.0


class Session:
    """A synthetic pneumatic session: what the worker would have seen and sent."""

    def __init__(self, n: int = N_STATES):
        rng = np.random.default_rng(7)
        self.states: list[tuple[StateFrame, bytes, int]] = []
        self.commands: list[tuple[CommandFrame, bytes, int]] = []
        self.emg: list[tuple[EmgFrame, bytes, int]] = []
        k = np.arange(n + len(LOST))
        keep = np.array([i not in LOST for i in k])
        t_s = k * PERIOD_NS * 1e-9
        x = 0.05 * np.sin(2 * np.pi * 0.5 * t_s) + rng.normal(0, 2e-4, len(k))
        force = 10 * np.sin(2 * np.pi * 0.3 * t_s) + rng.normal(0, 0.5, len(k))
        force[SPIKE_INDEX] = SPIKE_N
        values = np.column_stack(
            [x, np.gradient(x, 1e-3), force, 3e5 + 1e4 * x, 3.2e5 - 1e4 * x, 100 + 50 * np.sin(t_s)]
        )
        x_c = x + rng.normal(0, 1e-3, len(k))
        u_c = 120 + 30 * np.cos(t_s)
        command_seq = 0
        for i in k[keep]:
            seq = int((SEQ_BASE + i) % 2**32)
            t_ns = T0_NS + int(i) * PERIOD_NS
            state = StateFrame(seq, t_ns, int(StateFlags.COMMAND_ACTIVE), command_seq, tuple(values[i].tolist()))
            self.states.append((state, encode(state), t_ns + 80_000))
            if i % NO_COMMAND_EVERY == 0:
                continue
            command_seq += 1
            command = CommandFrame(command_seq, t_ns + 150_000, 0xC0FFEE, seq, 0, (float(u_c[i]), float(x_c[i])))
            self.commands.append((command, encode(command), t_ns + 150_000))
        for j in range(5):
            samples = rng.normal(0, 1e-4, (2, 20)).astype(np.float32)
            frame = EmgFrame(j + 1, T0_NS + j * 20 * PERIOD_NS, 1000.0, samples)
            self.emg.append((frame, encode(frame), frame.t_ns + 50_000))
        self.events = [
            ("start", T0_NS, {"reason": "operator"}),
            ("gain_change", T0_NS + 1_000_000_000, {"K_ad_m_per_N": 2.5e-4, "by": "therapist"}),
            ("gain_change", T0_NS + 2_000_000_000, {"K_ad_m_per_N": 3.0e-4, "by": "therapist"}),
            ("stop", T0_NS + n * PERIOD_NS, {"reason": "done"}),
        ]

    def write(self, path: Path) -> Path:
        with SessionRecorder(
            path,
            session_id="sess-1",
            device_id="rig-1",
            device_kind="pneumatic",
            state_channels=PNEUMATIC_STATE.names,
            command_channels=PNEUMATIC_COMMAND.names,
            metadata={"patient": "P-007", "gains": {"K_ad_m_per_N": 2.5e-4}, "period_s": 0.001},
            fsync=False,
        ) as rec:
            kind, t_ns, fields = self.events[0]
            rec.event(kind, t_ns, **fields)
            commands = iter(self.commands)
            pending = next(commands, None)
            for n, (state, raw, t_recv) in enumerate(self.states):
                rec.state(state, raw, t_recv)
                if pending is not None and pending[0].state_seq == state.seq:
                    rec.command(*pending)
                    pending = next(commands, None)
                if n % 800 == 0 and n // 800 < len(self.emg):
                    rec.emg(*self.emg[n // 800])
                if n in (1000, 2000):
                    kind, t_ns, fields = self.events[n // 1000]
                    rec.event(kind, t_ns, **fields)
            kind, t_ns, fields = self.events[-1]
            rec.event(kind, t_ns, **fields)
        return path


@pytest.fixture(scope="module")
def session() -> Session:
    return Session()


@pytest.fixture(scope="module")
def recording_path(session, tmp_path_factory) -> Path:
    return session.write(tmp_path_factory.mktemp("rec") / "session.mcap")


def test_raw_frames_read_back_bit_for_bit(session, recording_path):
    rec = open_recording(recording_path)
    assert not rec.truncated
    for kind, written in (("state", session.states), ("command", session.commands), ("emg", session.emg)):
        read = list(rec.frames(kind))
        assert [raw for _, raw in read] == [raw for _, raw, _ in written], kind
        for (frame, raw), (original, _, _) in zip(read, written):
            assert encode(frame) == raw
            if kind != "emg":
                assert frame == original
            else:
                np.testing.assert_array_equal(frame.samples, original.samples)
    assert rec.metadata == {"patient": "P-007", "gains": {"K_ad_m_per_N": 2.5e-4}, "period_s": 0.001}
    assert (rec.session_id, rec.device_id, rec.device_kind) == ("sess-1", "rig-1", "pneumatic")
    assert rec.state_channels == PNEUMATIC_STATE.names
    assert rec.units["p1_Pa"] == "Pa" and rec.units["x_c_m"] == "m"
    assert [(e["kind"], e["t_ns"]) for e in rec.events()] == [(k, t) for k, t, _ in session.events]
    assert rec.events()[1]["K_ad_m_per_N"] == 2.5e-4


def test_json_channels_are_valid_against_their_schemas(session, recording_path):
    originals = {
        TOPICS["state"]: [s for s, _, _ in session.states],
        TOPICS["command"]: [c for c, _, _ in session.commands],
    }
    seen = Counter()
    with open(recording_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        for topic, name in ((TOPICS["raw_state"], "State"), (TOPICS["raw_command"], "Command"), (TOPICS["raw_emg"], "Emg")):
            assert channels[topic].message_encoding == RAW_MESSAGE_ENCODING
            raw_schema = summary.schemas[channels[topic].schema_id]  # never id 0: see the writer
            assert (raw_schema.name, raw_schema.encoding, raw_schema.data) == (RAW_SCHEMA_PREFIX + name, "", b"")
        validators = {}
        for topic in (TOPICS["state"], TOPICS["command"], TOPICS["emg"], TOPICS["events"]):
            channel = channels[topic]
            schema_record = summary.schemas[channel.schema_id]
            assert channel.message_encoding == "json"
            assert schema_record.encoding == "jsonschema"
            schema = json.loads(schema_record.data)
            assert jsonschema_rs.meta.is_valid(schema), topic
            _assert_foxglove_can_parse(schema, topic)
            validators[topic] = jsonschema_rs.validator_for(schema)
            if topic == TOPICS["state"]:
                assert {n: schema["properties"][n]["unit"] for n in PNEUMATIC_STATE.names} == {
                    c.name: c.unit for c in PNEUMATIC_STATE.channels
                }
                assert {"seq", "t_ns", "flags", "command_seq"} <= set(schema["required"])
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.message_encoding != "json":
                continue
            obj = json.loads(message.data)
            validators[channel.topic].validate(obj)
            if channel.topic == TOPICS["emg"]:
                frame = session.emg[seen[channel.topic]][0]
                assert [c["samples_V"] for c in obj["channels"]] == frame.samples.tolist()
            if channel.topic in originals:
                frame = originals[channel.topic][seen[channel.topic]]
                names = PNEUMATIC_STATE.names if channel.topic == TOPICS["state"] else PNEUMATIC_COMMAND.names
                assert obj["seq"] == frame.seq and obj["t_ns"] == frame.t_ns
                assert tuple(obj[n] for n in names) == frame.values  # floats survive JSON exactly
            seen[channel.topic] += 1
    assert seen[TOPICS["state"]] == len(session.states)
    assert seen[TOPICS["command"]] == len(session.commands)
    assert seen[TOPICS["emg"]] == len(session.emg)
    assert seen[TOPICS["events"]] == len(session.events)


def _assert_foxglove_can_parse(schema: dict, where: str) -> None:
    """What Foxglove's JSON Schema parser accepts: one type per field, no arrays of arrays."""
    assert schema["type"] == "object", where
    for name, field in schema["properties"].items():
        path = f"{where}.{name}"
        assert field["type"] in ("boolean", "string", "number", "integer", "object", "array"), path
        if field["type"] == "object":
            _assert_foxglove_can_parse(field, path)
        elif field["type"] == "array":
            items = field["items"]
            assert items["type"] in ("boolean", "string", "number", "integer", "object"), path
            if items["type"] == "object":
                _assert_foxglove_can_parse(items, path)


def test_non_finite_values_are_left_out_of_the_json(tmp_path):
    path = tmp_path / "nan.mcap"
    frame = StateFrame(1, T0_NS, 0, 0, (0.01, math.nan, math.inf, 3e5, 3e5, -math.inf))
    with SessionRecorder(
        path, session_id="s", device_id="d", device_kind="pneumatic",
        state_channels=PNEUMATIC_STATE, command_channels=PNEUMATIC_COMMAND, metadata={}, fsync=False,
    ) as rec:
        rec.state(frame, encode(frame), T0_NS)
        rec.event("fault", T0_NS, value=math.nan)
    with open(path, "rb") as f:
        messages = {c.topic: (s, m) for s, c, m in make_reader(f).iter_messages()}
    schema, message = messages[TOPICS["state"]]
    obj = json.loads(message.data)  # strict JSON: no NaN tokens
    jsonschema_rs.validator_for(json.loads(schema.data)).validate(obj)
    assert obj["x_m"] == 0.01 and obj["p1_Pa"] == 3e5
    assert not {"v_m_per_s", "force_N", "u_applied_N"} & set(obj)
    assert json.loads(messages[TOPICS["events"]][1].data)["value"] is None
    (read, raw), = open_recording(path).frames("state")
    assert raw == encode(frame) and math.isnan(read.values[1])


_CHILD = textwrap.dedent(
    """
    import sys, time
    from backend.recording.writer import RecorderThread, SessionRecorder
    from hardware.protocol.frames import CommandFrame, StateFrame, encode
    from hardware.protocol.schemas import PNEUMATIC_COMMAND, PNEUMATIC_STATE

    rec = SessionRecorder(sys.argv[1], session_id="killed", device_id="rig-1", device_kind="pneumatic",
                          state_channels=PNEUMATIC_STATE, command_channels=PNEUMATIC_COMMAND, metadata={})
    thread = RecorderThread(rec)
    thread.submit("event", "start", time.time_ns())
    print(time.time_ns(), flush=True)
    t0, seq = time.perf_counter(), 0
    while True:
        due = int((time.perf_counter() - t0) * 1000)  # 1 kHz, catching up after a late wake
        while seq < due:
            seq += 1
            s = StateFrame(seq, time.time_ns(), 8, seq - 1, (seq * 1e-6, -seq * 1e-3, 1.5, 3e5, 3e5, float(seq)))
            thread.submit("state", s, encode(s), time.time_ns())
            c = CommandFrame(seq, time.time_ns(), 7, seq, 0, (float(seq), seq * 1e-6))
            thread.submit("command", c, encode(c), time.time_ns())
            if seq % 50 == 0:  # what has been handed to the recorder by now
                print(seq, s.t_ns, flush=True)
        time.sleep(0.0005)
    """
)


def test_recording_of_a_killed_writer_is_readable_and_misses_at_most_a_second(tmp_path):
    path = tmp_path / "killed.mcap"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    child = subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(path)], cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True
    )
    progress: list[tuple[int, int]] = []  # (seq, t_ns) the child had submitted

    def follow() -> None:
        for line in child.stdout:
            seq, t_ns = map(int, line.split())
            progress.append((seq, t_ns))

    try:
        int(child.stdout.readline())  # the recorder is open
        follower = threading.Thread(target=follow, daemon=True)
        follower.start()
        time.sleep(2.5)
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=10)
        follower.join(timeout=5)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        child.stdout.close()
    # Judged against what the child verifiably submitted before it died, not
    # against the wall clock, so a child starved by a loaded machine does not fail it.
    submitted_seq, submitted_t_ns = progress[-1]
    assert submitted_seq > 1500  # it ran at about 1 kHz for most of the 2.5 s
    rec = open_recording(path)
    assert rec.truncated and rec.truncation_reason
    states = list(rec.frames("state"))
    seqs = [frame.seq for frame, _ in states]
    assert seqs == list(range(1, len(states) + 1))  # a prefix, nothing missing in between
    assert len(states) >= submitted_seq - 1000, (len(states), submitted_seq)  # at most 1 s of frames lost
    assert states[-1][0].t_ns >= submitted_t_ns - 1_000_000_000
    for frame, raw in states:
        s = frame.seq
        assert frame.values == (s * 1e-6, -s * 1e-3, 1.5, 3e5, 3e5, float(s))
        assert raw == encode(frame)
    summary = rec.summary()
    assert summary["frames"] == len(states) and summary["lost_frames"] == 0
    assert summary["commands"] >= len(states) - 1
    assert summary["events"] == {"start": 1}


def test_an_open_recording_is_never_more_than_a_second_behind(tmp_path):
    # Read the file while it is written, every 50 ms for 1.3 s of 1 kHz frames:
    # what a crash at that moment would leave must never lag a second behind.
    path = tmp_path / "growing.mcap"
    rec = SessionRecorder(
        path, session_id="s", device_id="d", device_kind="pneumatic",
        state_channels=PNEUMATIC_STATE, command_channels=PNEUMATIC_COMMAND, metadata={},
    )
    written, worst_lag = 0, 0
    t0 = next_check = time.perf_counter()
    while (now := time.perf_counter()) - t0 < 1.3:
        while written < int((now - t0) * 1000):
            written += 1
            frame = StateFrame(written, time.time_ns(), 0, 0, (0.0, 0.0, 0.0, 1e5, 1e5, float(written)))
            rec.state(frame, encode(frame), time.time_ns())
        if now >= next_check:
            on_disk = sum(1 for _ in open_recording(path).frames("state"))
            worst_lag = max(worst_lag, written - on_disk)
            next_check = now + 0.05
        time.sleep(0.0005)
    rec.close()
    assert written > 1000
    assert worst_lag <= 1000, worst_lag


def test_any_cut_of_a_file_reads_as_a_prefix(recording_path, tmp_path):
    data = recording_path.read_bytes()
    full = [raw for _, raw in open_recording(recording_path).frames("state")]
    rng = np.random.default_rng(3)
    cuts = sorted(rng.integers(600, len(data) - 1, 12).tolist()) + [len(data) - 5]
    previous = 0
    for cut in cuts:
        cut_path = tmp_path / f"cut{cut}.mcap"
        cut_path.write_bytes(data[:cut])
        rec = open_recording(cut_path)
        got = [raw for _, raw in rec.frames("state")]
        assert rec.truncated
        assert got == full[: len(got)]
        assert len(got) >= previous  # a longer file never reads fewer frames
        previous = len(got)
        rec.summary()  # must not raise either
    assert previous == len(full)  # cut inside the footer: every frame is there


def test_a_damaged_chunk_costs_only_its_own_frames(recording_path, tmp_path):
    data = bytearray(recording_path.read_bytes())
    chunks, offset = [], 8  # after the magic: walk the records (opcode u8, length u64)
    while offset < len(data) - 8:
        if data[offset] == 0x06:
            chunks.append(offset)
        offset += 9 + int.from_bytes(data[offset + 1 : offset + 9], "little")
    # The first chunk holds mcap's only channel records (and the start event);
    # a later one holds frames.  Flip a byte inside the compressed data of each.
    for chunk in (chunks[0], chunks[5]):
        data[chunk + 9 + 60] ^= 0xFF
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    full = [raw for _, raw in open_recording(recording_path).frames("state")]
    rec = open_recording(damaged)
    got = [raw for _, raw in rec.frames("state")]
    assert rec.truncated and "chunk" in rec.truncation_reason
    lost = len(full) - len(got)
    assert 0 < lost < 200  # one chunk's frames, not the session's
    start = next(i for i, (a, b) in enumerate(zip(full, got)) if a != b)
    assert got == full[:start] + full[start + lost :]  # exactly one contiguous run is missing
    assert [e["kind"] for e in rec.events()] == ["gain_change", "gain_change", "stop"]  # "start" was in chunk 0


def test_series_decimation_keeps_a_single_sample_spike(session, recording_path):
    rec = open_recording(recording_path)
    out = rec.series(["force_N", "x_c_m"], max_points=100)
    assert out["decimated"] and out["n_samples"] == len(session.states)
    force = out["channels"]["force_N"]
    assert len(out["t_s"]) == len(force["min"]) == len(force["max"]) == len(force["mean"]) == 100
    assert force["unit"] == "N"
    assert np.max(force["max"]) == SPIKE_N  # the one 900 N sample, among ~40 per bucket
    spike_bucket = int(np.argmax(force["max"]))
    # ...and it sits where it happened: the bucket spans the spike's time
    spike_t_s = (SPIKE_INDEX * PERIOD_NS) * 1e-9
    assert abs(out["t_s"][spike_bucket] - spike_t_s) < 0.03
    assert np.all(force["min"] <= force["mean"]) and np.all(force["mean"] <= force["max"])
    # the mean of a bucket with the spike is pulled up, but nowhere near the spike
    assert force["mean"][spike_bucket] < SPIKE_N / 10
    x_c = out["channels"]["x_c_m"]
    assert not np.any(np.isnan(x_c["mean"]))  # frames without a command are skipped, not NaN

    window = rec.series(["force_N", "x_c_m"], t0_s=0.45, t1_s=0.51, max_points=2000)
    assert not window["decimated"]
    n = window["n_samples"]
    assert n == 61 == len(window["t_s"])  # 450..510 ms, both ends, no frame lost there
    w = window["channels"]["force_N"]
    np.testing.assert_array_equal(w["min"], w["max"])
    np.testing.assert_array_equal(w["min"], w["mean"])
    expected = [s.values[2] for s, _, _ in session.states if 450 <= (s.t_ns - T0_NS) // PERIOD_NS <= 510]
    np.testing.assert_array_equal(w["mean"], expected)
    assert np.isnan(window["channels"]["x_c_m"]["mean"][50])  # period 500: no command
    with pytest.raises(KeyError):
        rec.series(["no_such_channel"])


def test_csv_has_unit_header_and_one_row_per_state_frame(session, recording_path):
    rec = open_recording(recording_path)
    buf = io.StringIO(newline="")
    assert to_csv(rec, buf) == len(session.states)
    rows = list(csv.reader(io.StringIO(buf.getvalue())))
    assert rows[0] == [
        "t_s [s]", "seq", "flags",
        "x_m [m]", "v_m_per_s [m/s]", "force_N [N]", "p1_Pa [Pa]", "p2_Pa [Pa]", "u_applied_N [N]",
        "u_c_N [N]", "x_c_m [m]",
    ]
    assert len(rows) == 1 + len(session.states)
    commands = {c.state_seq: c for c, _, _ in session.commands}
    for row, (state, _, _) in zip(rows[1:], session.states):
        assert float(row[0]) == pytest.approx((state.t_ns - T0_NS) * 1e-9, abs=1e-12)
        assert int(row[1]) == state.seq and int(row[2]) == state.flags
        assert tuple(float(v) for v in row[3:9]) == state.values  # exact: repr round-trips
        command = commands.get(state.seq)
        if command is None:
            assert row[9:] == ["", ""]
        else:
            assert (float(row[9]), float(row[10])) == command.values

    some = io.StringIO(newline="")
    to_csv(rec, some, channels=["x_c_m", "force_N"])
    first = some.getvalue().splitlines()[0]
    assert first == "t_s [s],seq,flags,x_c_m [m],force_N [N]"


def test_summary_matches_numpy(session, recording_path):
    summary = open_recording(recording_path).summary()
    states = np.array([s.values for s, _, _ in session.states])
    commands = np.array([c.values for c, _, _ in session.commands])
    t_ns = np.array([s.t_ns for s, _, _ in session.states])
    assert summary["frames"] == len(session.states) == N_STATES
    assert summary["lost_frames"] == len(LOST)  # counted across the u32 wrap too
    assert summary["repeated_or_reordered_frames"] == 0
    assert summary["commands"] == len(session.commands)
    assert summary["commands_unmatched"] == 0
    assert summary["emg_frames"] == len(session.emg)
    assert summary["duration_s"] == pytest.approx((t_ns[-1] - t_ns[0]) * 1e-9, abs=1e-9)
    assert summary["truncated"] is False
    for i, spec in enumerate(PNEUMATIC_STATE.channels):
        stats = summary["channels"][spec.name]
        col = states[:, i]
        assert stats["unit"] == spec.unit
        assert stats["min"] == col.min() and stats["max"] == col.max()
        assert stats["mean"] == pytest.approx(col.mean(), rel=1e-12, abs=1e-15)
        assert stats["rms"] == pytest.approx(np.sqrt(np.mean(col**2)), rel=1e-12)
    for i, spec in enumerate(PNEUMATIC_COMMAND.channels):
        stats = summary["channels"][spec.name]
        assert stats["unit"] == spec.unit
        assert stats["mean"] == pytest.approx(commands[:, i].mean(), rel=1e-12)
        assert stats["rms"] == pytest.approx(np.sqrt(np.mean(commands[:, i] ** 2)), rel=1e-12)
    x_by_seq = {s.seq: s.values[0] for s, _, _ in session.states}
    err = np.array([x_by_seq[c.state_seq] - c.values[1] for c, _, _ in session.commands])
    rms = np.sqrt(np.mean(err**2))
    assert summary["tracking_error_samples"] == len(session.commands)
    assert summary["tracking_error_rms_m"] == pytest.approx(rms, rel=1e-12)
    assert summary["tracking_error_rms_mm"] == pytest.approx(rms * 1e3, rel=1e-12)
    assert 0.0008 < summary["tracking_error_rms_m"] < 0.0012  # the 1 mm error the session was made with
    assert summary["peak_interaction_force_N"] == SPIKE_N == np.max(np.abs(states[:, 2]))
    assert summary["events"] == {"start": 1, "gain_change": 2, "stop": 1}
    json.dumps(summary)  # JSON-ready


def test_recorder_thread_survives_a_bad_item_and_closes_the_file(tmp_path):
    path = tmp_path / "thread.mcap"
    rec = SessionRecorder(
        path, session_id="s", device_id="d", device_kind="pneumatic",
        state_channels=PNEUMATIC_STATE, command_channels=PNEUMATIC_COMMAND, metadata={}, fsync=False,
    )
    thread = RecorderThread(rec)
    good = StateFrame(1, T0_NS, 0, 0, (0.0, 0.0, 0.0, 1e5, 1e5, 0.0))
    thread.submit("state", None, b"", T0_NS)  # a bug in the caller: counted, not raised
    thread.submit("state", good, encode(good), T0_NS)
    assert thread.stop(timeout=10)
    thread.submit("state", good, encode(good), T0_NS)
    assert (thread.errors, thread.dropped) == (1, 1)
    loaded = open_recording(path)
    assert not loaded.truncated
    assert [f for f, _ in loaded.frames("state")] == [good]


def test_a_recording_is_never_overwritten(recording_path):
    size = recording_path.stat().st_size
    with pytest.raises(FileExistsError):
        SessionRecorder(
            recording_path, session_id="x", device_id="d", device_kind="pneumatic",
            state_channels=PNEUMATIC_STATE, command_channels=PNEUMATIC_COMMAND, metadata={},
        )
    assert recording_path.stat().st_size == size
