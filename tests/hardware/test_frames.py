"""Binary frames and the receiver's checks."""

import math
import struct

import numpy as np
import pytest

from hardware.protocol.frames import (
    CommandFrame,
    EmgFrame,
    EstopAction,
    EstopFrame,
    FrameDecodeError,
    StateFlags,
    StateFrame,
    TelemetryFrame,
    decode,
    encode,
)
from hardware.protocol.schemas import PNEUMATIC_COMMAND, PNEUMATIC_STATE
from hardware.protocol.validate import FrameValidator

NOW_NS = 1_700_000_000_000_000_000


def state(seq=1, t_ns=NOW_NS, values=(0.01, 0.0, 5.0, 3e5, 3e5, 100.0)):
    return StateFrame(seq, t_ns, StateFlags.SAFE_STATE | StateFlags.ESTOP_LATCHED, 9, values)


def validator(schema=PNEUMATIC_STATE, kind=StateFrame, max_age_s=0.05):
    return FrameValidator(schema, kind, max_age_s=max_age_s, clock_ns=lambda: NOW_NS)


def test_every_frame_type_round_trips():
    frames = [
        state(),
        CommandFrame(7, NOW_NS, 0xDEADBEEF, 6, 0, (12.5, -0.02)),
        EstopFrame(3, NOW_NS, EstopAction.TRIGGER, 42),
        EstopFrame(4, NOW_NS, EstopAction.REARM, 0),
    ]
    for f in frames:
        assert decode(encode(f)) == f
    emg = EmgFrame(1, NOW_NS, 1000.0, np.arange(6, dtype=np.float32).reshape(3, 2))
    back = decode(encode(emg))
    assert back.sample_rate_hz == 1000.0 and np.array_equal(back.samples, emg.samples)
    batch = TelemetryFrame(2, NOW_NS, np.random.default_rng(0).normal(size=(40, 7)))
    back = decode(encode(batch))
    assert back.seq == 2 and np.array_equal(back.samples, batch.samples)


def test_state_frame_is_compact():
    # 16 header + 8 (flags, count, command seq) + 6 doubles
    assert len(encode(state())) == 16 + 8 + 6 * 8


@pytest.mark.parametrize(
    "mutate",
    [
        lambda b: b[:10],  # truncated header
        lambda b: b"XX" + b[2:],  # bad magic
        lambda b: b[:2] + bytes([99]) + b[3:],  # other schema version
        lambda b: b[:3] + bytes([77]) + b[4:],  # unknown frame type
        lambda b: b[:-3],  # truncated values
        lambda b: b + b"\0",  # trailing byte
    ],
)
def test_malformed_payloads_raise(mutate):
    with pytest.raises(FrameDecodeError):
        decode(mutate(encode(state())))


def test_validator_accepts_good_and_counts_each_reject():
    v = validator()
    assert v.accept(encode(state(seq=1))) is not None
    assert v.accept(b"garbage") is None
    assert v.accept(encode(state(seq=2, values=(math.nan, 0, 0, 3e5, 3e5, 0)))) is None
    assert v.accept(encode(state(seq=3, values=(0.0, math.inf, 0, 3e5, 3e5, 0)))) is None
    assert v.accept(encode(state(seq=4, values=(0.5, 0, 0, 3e5, 3e5, 0)))) is None  # 0.5 m beyond the stroke
    assert v.accept(encode(state(seq=5, t_ns=NOW_NS - 60_000_000))) is None  # 60 ms old
    assert v.accept(encode(state(seq=6, t_ns=NOW_NS + 60_000_000))) is None  # from the future
    assert v.accept(encode(state(seq=1))) is None  # replayed
    c = v.counters
    assert (c.accepted, c.decode, c.nan, c.range, c.stale, c.reordered) == (1, 1, 2, 1, 2, 1)
    assert c.rejected == 7


def test_gap_is_counted_and_newest_frame_kept():
    v = validator()
    v.accept(encode(state(seq=10)))
    assert v.accept(encode(state(seq=14))) is not None
    assert v.counters.gap == 3
    assert v.accept(encode(state(seq=12))) is None  # late: older than what we have
    assert v.counters.reordered == 1


def test_sequence_wraps_at_32_bits():
    v = validator()
    v.accept(encode(state(seq=0xFFFFFFFF)))
    assert v.accept(encode(state(seq=0))) is not None
    assert v.counters.gap == 0


def test_wrong_channel_count_or_type_is_a_decode_reject():
    v = validator(PNEUMATIC_COMMAND, CommandFrame)
    assert v.accept(encode(CommandFrame(1, NOW_NS, 1, 1, 0, (1.0,)))) is None
    assert v.accept(encode(state())) is None
    assert v.counters.decode == 2


def test_header_layout_is_little_endian():
    raw = encode(state(seq=0x01020304))
    assert raw[:2] == b"RC" and raw[2] == 1 and raw[3] == 1
    assert struct.unpack_from("<I", raw, 4)[0] == 0x01020304
