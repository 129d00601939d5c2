"""A device run's record read from its session's recording (:func:`backend.identification.device_run.record_from_recording`).

Synthetic recordings written by the recorder itself: 16 ms state frames, force commands answering
some of them, 1 kHz sample blocks of force and foot displacement (the rig's ``/raw/samples``). The
record is the span from ``PRE_S`` before the first answered state frame to the last one; a block lost
inside it refuses the record, one lost outside it does not; a repeated or reordered block changes
nothing.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.identification.device_run import PRE_S, DeviceRunError, record_from_recording
from backend.identification.records import parse_configuration
from backend.recording.writer import SessionRecorder
from hardware.protocol.frames import CommandFlags, CommandFrame, EmgFrame, StateFlags, StateFrame, encode
from hardware.protocol.schemas import PNEUMATIC_COMMAND, PNEUMATIC_STATE, ChannelSpec

T0_NS = 1_700_000_000_000_000_000
RATE_HZ = 1000.0
BLOCK = 16  # samples per block: one per 16 ms state frame, as the rig sends them
PERIOD_NS = 16_000_000
N_STATES = 200  # 3.2 s
FIRST_FORCE, LAST_FORCE = 40, 160  # state frames the force commands answer: 0.64-2.56 s
CHANNELS = (ChannelSpec("force_N", "N", -math.inf, math.inf), ChannelSpec("displacement_m", "m", -math.inf, math.inf))
CONFIG = parse_configuration("2")
#: A state frame's device time after its block's last sample: the span's ends fall between samples.
STATE_LAG_NS = 500_000


def _signals():
    t_s = np.arange(N_STATES * BLOCK) / RATE_HZ
    force = 40.0 * np.sin(2 * np.pi * 1.3 * t_s)
    disp = 0.005 * np.sin(2 * np.pi * 1.3 * t_s - 0.4)
    return np.vstack([force, disp]).astype(np.float32)


def _write(path, *, lost=(), repeat=(), swap=(), forces=True, samples=True):
    """A recording; ``lost`` blocks never arrive, ``repeat`` ones arrive twice, each ``swap`` pair arrives swapped."""
    both = _signals()
    blocks = []
    for j in range(N_STATES):
        frame = EmgFrame(j + 1, T0_NS + j * PERIOD_NS + (BLOCK - 1) * 1_000_000, RATE_HZ, both[:, j * BLOCK:(j + 1) * BLOCK])
        if j not in lost:
            blocks.append(frame)
            if j in repeat:
                blocks.append(frame)
    for a, b in swap:
        ia, ib = next(i for i, f in enumerate(blocks) if f.seq == a + 1), next(i for i, f in enumerate(blocks) if f.seq == b + 1)
        blocks[ia], blocks[ib] = blocks[ib], blocks[ia]
    with SessionRecorder(path, session_id="sess-r", device_id="rig-1", device_kind="pneumatic",
                         state_channels=PNEUMATIC_STATE.names, command_channels=PNEUMATIC_COMMAND.names,
                         metadata={"mode": "identification"}, fsync=False, sample_channels=CHANNELS) as rec:
        for k in range(N_STATES):
            t_ns = T0_NS + k * PERIOD_NS + (BLOCK - 1) * 1_000_000 + STATE_LAG_NS
            state = StateFrame(k, t_ns, int(StateFlags.NONE), 0, (0.0, 0.0, 1.0, 3e5, 3e5, 0.0))
            rec.state(state, encode(state), t_ns + 50_000)
            if samples and blocks:
                frame = blocks.pop(0)
                rec.samples(frame, encode(frame), t_ns + 60_000)
                if blocks and blocks[0].seq == frame.seq:  # a repeated block arrives right after itself
                    frame = blocks.pop(0)
                    rec.samples(frame, encode(frame), t_ns + 70_000)
            force = forces and FIRST_FORCE <= k <= LAST_FORCE
            flags = int(CommandFlags.FORCE) if force else 0
            command = CommandFrame(k, t_ns + 100_000, 7, k, flags, (float(k), 0.0))
            rec.command(command, encode(command), t_ns + 100_000)
    return path


def _expected():
    """The samples of the span: PRE_S before the first answered state frame's t_ns to the last one's."""
    both = _signals()
    t_ns = T0_NS + np.arange(N_STATES * BLOCK) * 1_000_000  # sample i's time (a block's t_ns is its last sample's)
    start = T0_NS + FIRST_FORCE * PERIOD_NS + (BLOCK - 1) * 1_000_000 + STATE_LAG_NS - PRE_S * 1e9
    end = T0_NS + LAST_FORCE * PERIOD_NS + (BLOCK - 1) * 1_000_000 + STATE_LAG_NS
    inside = (t_ns >= start) & (t_ns <= end)
    return both[:, inside]


def test_the_record_is_the_excitation_span_of_the_samples(tmp_path):
    record = record_from_recording(str(_write(tmp_path / "r.mcap")), CONFIG)
    want = _expected()
    assert record.configuration == CONFIG and record.source == "device session sess-r"
    assert record.n_samples == want.shape[1] == round(((LAST_FORCE - FIRST_FORCE) * 0.016 + PRE_S) * RATE_HZ)
    np.testing.assert_array_equal(record.force_N, want[0])
    np.testing.assert_array_equal(record.displacement_m, want[1])
    np.testing.assert_allclose(record.t_s, np.arange(want.shape[1]) / RATE_HZ)


def test_a_repeated_or_reordered_block_changes_nothing(tmp_path):
    plain = record_from_recording(str(_write(tmp_path / "a.mcap")), CONFIG)
    shuffled = record_from_recording(str(_write(tmp_path / "b.mcap", repeat={60, 120}, swap=[(80, 81)])), CONFIG)
    np.testing.assert_array_equal(plain.force_N, shuffled.force_N)
    np.testing.assert_array_equal(plain.displacement_m, shuffled.displacement_m)


def test_a_block_lost_outside_the_span_is_no_gap_but_one_inside_refuses_the_record(tmp_path):
    outside = record_from_recording(str(_write(tmp_path / "o.mcap", lost={5, 190})), CONFIG)
    assert outside.n_samples == _expected().shape[1]
    with pytest.raises(DeviceRunError, match=r"configuration 2: 2 block\(s\) of device samples were lost"):
        record_from_recording(str(_write(tmp_path / "i.mcap", lost={90, 100})), CONFIG)


def test_a_recording_without_force_commands_samples_or_a_readable_file_is_refused(tmp_path):
    with pytest.raises(DeviceRunError, match="no force command"):
        record_from_recording(str(_write(tmp_path / "f.mcap", forces=False)), CONFIG)
    with pytest.raises(DeviceRunError, match="no device samples"):
        record_from_recording(str(_write(tmp_path / "s.mcap", samples=False)), CONFIG)
    (tmp_path / "junk.mcap").write_bytes(b"not a recording")
    with pytest.raises(DeviceRunError, match="unreadable recording"):
        record_from_recording(str(tmp_path / "junk.mcap"), CONFIG)
    with pytest.raises(DeviceRunError, match="unreadable recording"):
        record_from_recording(str(tmp_path / "missing.mcap"), CONFIG)
