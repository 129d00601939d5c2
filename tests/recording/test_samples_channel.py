"""A device's DAQ sample blocks (its ``samples`` topic): recorded apart from EMG, read back as one stream, gaps counted."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import jsonschema_rs
import numpy as np
import pytest
from mcap.reader import make_reader

from backend.recording.process import RecorderProcess, sample_channel_specs
from backend.recording.reader import RecordingError, SampleStream, open_recording, sample_stream
from backend.recording.writer import RAW_MESSAGE_ENCODING, RAW_SCHEMA_PREFIX, TOPICS, RecorderThread, SessionRecorder
from hardware.protocol import keys
from hardware.protocol.frames import EmgFrame, StateFlags, StateFrame, encode
from hardware.protocol.schemas import PNEUMATIC_COMMAND, PNEUMATIC_STATE, ChannelSpec
from tests.recording.test_recording import _assert_foxglove_can_parse

T0_NS = 1_700_000_000_000_000_000
RATE_HZ = 1000.0
BLOCK = 50  # samples per block: 50 ms at 1 kHz
N_BLOCKS = 40
LOST_BLOCK = 17  # block index (0-based) that never arrived
SAMPLE_CHANNELS = (ChannelSpec("force_N", "N", -math.inf, math.inf), ChannelSpec("displacement_m", "m", -math.inf, math.inf))


def _blocks(n_blocks: int = N_BLOCKS, seq0: int = 1, lost: set[int] = frozenset({LOST_BLOCK})):
    """Sample blocks of a 2-channel 1 kHz DAQ: force and displacement, as the rig sends them."""
    rng = np.random.default_rng(3)
    t_s = np.arange(n_blocks * BLOCK) / RATE_HZ
    force = 40.0 * np.sin(2 * np.pi * 1.3 * t_s) + rng.normal(0, 0.5, t_s.size)
    disp = 0.01 * np.sin(2 * np.pi * 1.3 * t_s - 0.4) + rng.normal(0, 5e-5, t_s.size)
    both = np.vstack([force, disp]).astype(np.float32)  # the wire's float32
    out = []
    for j in range(n_blocks):
        if j in lost:
            continue
        frame = EmgFrame((seq0 + j) % 2**32, T0_NS + (j + 1) * BLOCK * 1_000_000, RATE_HZ, both[:, j * BLOCK:(j + 1) * BLOCK])
        out.append((j, frame, encode(frame), frame.t_ns + 40_000))
    return both, out


def _emg_frames(n: int = 3):
    rng = np.random.default_rng(5)
    out = []
    for j in range(n):
        frame = EmgFrame(100 + j, T0_NS + j * 20_000_000, 2000.0, rng.normal(0, 1e-4, (4, 40)).astype(np.float32))
        out.append((frame, encode(frame), frame.t_ns + 30_000))
    return out


def _write(path: Path, blocks, emg=(), *, sample_channels=SAMPLE_CHANNELS, n_states: int = 300) -> Path:
    with SessionRecorder(
        path,
        session_id="sess-s",
        device_id="rig-1",
        device_kind="pneumatic",
        state_channels=PNEUMATIC_STATE.names,
        command_channels=PNEUMATIC_COMMAND.names,
        metadata={"mode": "identification"},
        fsync=False,
        sample_channels=sample_channels,
    ) as rec:
        blocks, emg = list(blocks), list(emg)
        for k in range(n_states):
            t_ns = T0_NS + k * 1_000_000
            state = StateFrame(k, t_ns, int(StateFlags.NONE), 0, (0.001 * k, 0.0, 1.0, 3e5, 3e5, 0.0))
            rec.state(state, encode(state), t_ns + 50_000)
            # Interleave: a samples block every 5 states, an EMG block every 100.
            if k % 5 == 0 and blocks:
                _, frame, raw, t_recv = blocks.pop(0)
                rec.samples(frame, raw, t_recv)
            if k % 100 == 0 and emg:
                rec.emg(*emg.pop(0))
        for _, frame, raw, t_recv in blocks:
            rec.samples(frame, raw, t_recv)
        for item in emg:
            rec.emg(*item)
    return path


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    both, blocks = _blocks()
    emg = _emg_frames()
    path = _write(tmp_path_factory.mktemp("samples") / "session.mcap", blocks, emg)
    return path, both, blocks, emg


def test_sample_stream_joins_the_blocks_and_counts_the_lost_one(written):
    path, both, blocks, _ = written
    stream = sample_stream(path)
    assert isinstance(stream, SampleStream)
    assert stream.blocks == N_BLOCKS - 1 and stream.gaps == 1 and stream.duplicates == 0
    assert stream.sample_rate_hz == RATE_HZ
    assert stream.channels == ("force_N", "displacement_m") and stream.units == ("N", "m")
    assert stream.samples.dtype == np.float64 and stream.samples.shape == (2, (N_BLOCKS - 1) * BLOCK)
    # The lost block is left out, not bridged: every sample is the one sent, in order.
    kept = [j for j, *_ in blocks]
    expected = np.concatenate([both[:, j * BLOCK:(j + 1) * BLOCK] for j in kept], axis=1).astype(np.float64)
    np.testing.assert_array_equal(stream.samples, expected)
    np.testing.assert_array_equal(stream.channel("displacement_m"), expected[1])
    assert stream.seq.tolist() == [1 + j for j in kept]
    assert stream.t_ns.tolist() == [f.t_ns for _, f, _, _ in blocks]
    assert stream.block_start.tolist() == [BLOCK * i for i in range(len(kept))]
    # The record of an identification fit: the longest stretch without a gap.
    run = stream.longest_run()
    assert run.gaps == 0 and run.blocks == N_BLOCKS - 1 - LOST_BLOCK
    assert run.seq[0] == 1 + LOST_BLOCK + 1
    np.testing.assert_array_equal(run.samples, both[:, (LOST_BLOCK + 1) * BLOCK:].astype(np.float64))
    assert run.block_start[0] == 0 and run.n_samples == run.blocks * BLOCK
    assert open_recording(path).sample_stream().gaps == 1  # the same through the Recording
    with pytest.raises(KeyError, match="no sample channel"):
        stream.channel("x_m")


def test_samples_and_emg_frames_stay_on_their_own_channels(written):
    path, _, blocks, emg = written
    rec = open_recording(path)
    assert not rec.truncated
    read = list(rec.frames("samples"))
    assert [raw for _, raw in read] == [raw for _, _, raw, _ in blocks]  # bit for bit
    assert [raw for _, raw in rec.frames("emg")] == [raw for _, raw, _ in emg]  # EMG in /raw/emg only
    assert rec.sample_channels == ("force_N", "displacement_m") and rec.sample_units == ("N", "m")
    summary = rec.summary()
    assert summary["samples_frames"] == len(blocks) and summary["emg_frames"] == len(emg)
    assert summary["frames"] == 300 and summary["undecodable_frames"] == 0
    # The EMG blocks' 4 channels at 2 kHz never reach the sample stream.
    assert sample_stream(rec).samples.shape[0] == 2


def test_samples_json_channel_names_the_channels_and_matches_its_schema(written):
    path, _, blocks, _ = written
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        raw = channels[TOPICS["raw_samples"]]
        assert raw.message_encoding == RAW_MESSAGE_ENCODING
        assert summary.schemas[raw.schema_id].name == RAW_SCHEMA_PREFIX + "Emg"
        assert raw.metadata["frame_type"] == "EMG"
        assert json.loads(raw.metadata["channels"]) == [{"name": "force_N", "unit": "N"}, {"name": "displacement_m", "unit": "m"}]
        schema = json.loads(summary.schemas[channels[TOPICS["samples"]].schema_id].data)
        assert jsonschema_rs.meta.is_valid(schema)
        _assert_foxglove_can_parse(schema, TOPICS["samples"])
        assert "[0] force_N in N; [1] displacement_m in m" in schema["properties"]["channels"]["description"]
        validator = jsonschema_rs.validator_for(schema)
        seen = 0
        for _schema, channel, message in reader.iter_messages(topics=[TOPICS["samples"]], log_time_order=False):
            obj = json.loads(message.data)
            validator.validate(obj)
            frame = blocks[seen][1]
            assert obj["seq"] == frame.seq and obj["sample_rate_hz"] == RATE_HZ
            assert [c["name"] for c in obj["channels"]] == ["force_N", "displacement_m"]
            assert [c["unit"] for c in obj["channels"]] == ["N", "m"]
            assert [c["samples"] for c in obj["channels"]] == frame.samples.tolist()
            assert message.sequence == frame.seq and message.publish_time == frame.t_ns
            seen += 1
        assert seen == len(blocks)
        emg_topics = {channel.topic for _s, channel, _m in reader.iter_messages(topics=[TOPICS["emg"], TOPICS["raw_emg"]])}
        assert emg_topics == {TOPICS["emg"], TOPICS["raw_emg"]}


def test_without_channel_names_the_json_is_in_index_order(tmp_path):
    _, blocks = _blocks(n_blocks=4, lost=set())
    path = _write(tmp_path / "s.mcap", blocks, sample_channels=None, n_states=10)
    with open(path, "rb") as f:
        reader = make_reader(f)
        objs = [json.loads(m.data) for _s, _c, m in reader.iter_messages(topics=[TOPICS["samples"]])]
    assert len(objs) == 4 and all(set(c) == {"samples"} for o in objs for c in o["channels"])
    stream = sample_stream(path)
    assert stream.channels == () and stream.gaps == 0 and stream.blocks == 4 and stream.samples.shape == (2, 4 * BLOCK)


def test_seq_wrap_is_not_a_gap_and_a_repeated_block_is_dropped(tmp_path):
    _, blocks = _blocks(n_blocks=6, seq0=2**32 - 3, lost=set())
    blocks = blocks[:3] + [blocks[2]] + blocks[3:]  # block 2 arrives twice
    stream = sample_stream(_write(tmp_path / "w.mcap", blocks, n_states=5))
    assert stream.gaps == 0 and stream.duplicates == 1 and stream.blocks == 6
    assert np.all(np.diff(stream.seq) == 1) and stream.seq[0] == 2**32 - 3
    assert stream.longest_run() is stream


def test_a_recording_without_samples_gives_an_empty_stream(tmp_path):
    stream = sample_stream(_write(tmp_path / "e.mcap", [], _emg_frames(2), n_states=20))
    assert stream.blocks == 0 and stream.gaps == 0 and stream.samples.shape == (2, 0)
    assert math.isnan(stream.sample_rate_hz)


def test_blocks_at_another_rate_are_not_one_stream(tmp_path):
    _, blocks = _blocks(n_blocks=3, lost=set())
    odd = EmgFrame(4, T0_NS + 10**9, 500.0, np.zeros((2, 10), np.float32))
    blocks.append((3, odd, encode(odd), odd.t_ns))
    with pytest.raises(RecordingError, match="500 Hz"):
        sample_stream(_write(tmp_path / "r.mcap", blocks, n_states=5))


def test_recorder_thread_takes_samples(tmp_path):
    _, blocks = _blocks(n_blocks=5, lost={2})
    rec = SessionRecorder(
        tmp_path / "t.mcap", session_id="s", device_id="rig-1", device_kind="pneumatic",
        state_channels=PNEUMATIC_STATE.names, command_channels=PNEUMATIC_COMMAND.names, metadata={}, fsync=False,
        sample_channels=SAMPLE_CHANNELS,
    )
    thread = RecorderThread(rec)
    for _, frame, raw, t_recv in blocks:
        thread.submit("samples", frame, raw, t_recv)
    assert thread.stop()
    assert thread.errors == 0 and rec.counts["samples"] == 4 and rec.counts["emg"] == 0
    stream = sample_stream(tmp_path / "t.mcap")
    assert stream.blocks == 4 and stream.gaps == 1


def test_sample_channel_specs_from_the_device_info():
    specs = sample_channel_specs({"channels": ["force_N", "displacement_m"], "units": ["N", "m"], "sample_rate_hz": 1000.0})
    assert [(c.name, c.unit) for c in specs] == [("force_N", "N"), ("displacement_m", "m")]
    # Units missing: from the names' suffixes, as for any channel no schema describes.
    assert [c.unit for c in sample_channel_specs({"channels": ["force_N", "displacement_m"]})] == ["N", "m"]
    assert sample_channel_specs(None) == () and sample_channel_specs({}) == ()


def test_recorder_process_tells_samples_from_emg_by_key(tmp_path):
    """The recorder process over Zenoh: same frame type on two keys, two streams."""
    import zenoh

    from hardware.zenoh_config import make_config
    from tests.conftest import free_port

    site, device_id = "test-samples", "rig-9"
    try:
        samples_key = keys.device_key(site, device_id, "samples")
    except ValueError:
        pytest.skip("hardware.protocol.keys has no 'samples' device topic yet")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(make_config(mode="router", listen=[endpoint]))
    try:
        path = tmp_path / "p.mcap"
        recorder = RecorderProcess(
            path=str(path), session_id="sess-p", site=site, device_id=device_id, device_kind="pneumatic",
            metadata={}, zenoh_connect=[endpoint],
            samples_info={"channels": ["force_N", "displacement_m"], "units": ["N", "m"], "sample_rate_hz": RATE_HZ},
        )
        recorder.start()
        _, blocks = _blocks(n_blocks=6, lost={3})
        emg = _emg_frames(2)
        samples_pub = router.declare_publisher(samples_key)
        emg_pub = router.declare_publisher(keys.device_key(site, device_id, "emg"))
        state_pub = router.declare_publisher(keys.device_key(site, device_id, "state"))
        for k, (_, frame, raw, _) in enumerate(blocks):
            samples_pub.put(raw)
            state = StateFrame(k, frame.t_ns, 0, 0, (0.0,) * 6)
            state_pub.put(encode(state))
        for _, raw, _ in emg:
            emg_pub.put(raw)
        samples_pub.put(encode(StateFrame(99, T0_NS, 0, 0, (0.0,) * 6)))  # a state frame on the samples key: not a block
        time.sleep(0.5)
        recorder.stop()
    finally:
        router.close()
    rec = open_recording(path)
    assert [raw for _, raw in rec.frames("samples")] == [raw for _, _, raw, _ in blocks]
    assert [raw for _, raw in rec.frames("emg")] == [raw for _, raw, _ in emg]
    assert rec.summary()["frames"] == len(blocks)  # the stray state frame was not recorded as state either
    stream = sample_stream(rec)
    assert stream.gaps == 1 and stream.channels == ("force_N", "displacement_m")
