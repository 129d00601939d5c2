"""The live EMG relay: same envelope as the pipeline, display decimation, gaps and bad frames."""

from __future__ import annotations

import numpy as np

from backend.emg.live import EmgRelay
from backend.emg.pipeline import process
from hardware.protocol.frames import EmgFrame, StateFrame, encode
from hardware.sim.emg import EmgConfig, EmgGenerator


def _blocks(n_blocks: int, block: int = 20, seed: int = 0, activation: float = 0.5):
    gen = EmgGenerator(EmgConfig(seed=seed))
    return [gen.generate(np.full((3, block), activation)) * 1e-3 for _ in range(n_blocks)]


def test_envelope_and_raw_follow_the_pipeline():
    blocks = _blocks(150)  # 3 s
    relay = EmgRelay(raw_decimation=4, envelope_decimation=10)
    for seq, b in enumerate(blocks, start=1):
        relay.ingest(encode(EmgFrame(seq, 0, 1000.0, b)))
    msg, cursors = relay.message_since((0, 0))
    raw = np.concatenate(blocks, axis=1)
    batch = process(raw)
    env = np.array([msg["envelope"][c] for c in relay.channels])
    assert env.shape == (3, 300) and np.allclose(env, batch.envelope[:, ::10])
    assert msg["envelope"]["t_s"][:2] == [0.0, 0.01]
    shown = np.array([msg["raw"][c] for c in relay.channels])
    assert shown.shape == (3, 750)
    # the largest-magnitude sample of each bucket of 4: the peaks survive
    assert np.allclose(np.abs(shown), np.abs(raw).reshape(3, -1, 4).max(axis=2))
    assert msg["frames"] == 150 and msg["gaps"] == 0 and msg["unit"] == "V"
    # nothing new: no message; a viewer joining late gets at most the backlog
    assert relay.message_since(cursors)[0] is None
    late, _ = relay.message_since(relay.cursors(backlog_s=1.0))
    assert len(late["envelope"]["t_s"]) == 100


def test_gaps_restart_the_filters_and_are_counted():
    blocks = _blocks(60)
    relay = EmgRelay(envelope_decimation=10)
    for seq, b in enumerate(blocks, start=1):
        if seq not in (20, 21, 22):
            relay.ingest(encode(EmgFrame(seq, 0, 1000.0, b)))
    relay.ingest(encode(EmgFrame(30, 0, 1000.0, blocks[0])))  # an old block again
    msg, _ = relay.message_since((0, 0))
    assert (msg["gaps"], msg["missing_samples"], relay.stream.gaps) == (1, 60, 1)
    t = np.array(msg["envelope"]["t_s"])
    assert np.isclose(np.diff(t).max(), 0.07)  # 60 samples missing: 70 ms between two kept ones
    assert msg["rejected"] == 1


def test_bad_frames_are_rejected_not_raised():
    relay = EmgRelay()
    relay.ingest(b"garbage")
    relay.ingest(encode(StateFrame(1, 0, 0, 0, (0.0,))))
    relay.ingest(encode(EmgFrame(1, 0, 2000.0, np.zeros((3, 20)))))  # another rate
    relay.ingest(encode(EmgFrame(1, 0, 1000.0, np.zeros((2, 20)))))  # another channel count
    bad = np.zeros((3, 20))
    bad[1, 3] = np.nan
    relay.ingest(encode(EmgFrame(1, 0, 1000.0, bad)))
    assert relay.rejected == 5 and relay.frames == 0
    assert relay.message_since((0, 0))[0] is None


def test_for_device_reads_the_announced_channels_and_rate():
    info = {"emg": {"channels": ["a", "b"], "sample_rate_hz": 2000.0, "unit": "V"}}
    relay = EmgRelay.for_device(info)
    assert relay.channels == ("a", "b") and relay.fs_hz == 2000.0


def test_the_relay_listens_on_zenoh_without_a_callback():
    import time

    import zenoh

    from hardware.zenoh_config import make_config

    session = zenoh.open(make_config(mode="peer", connect=[]))
    try:
        relay = EmgRelay()
        relay.start(session, "t/emg")
        for seq, b in enumerate(_blocks(10), start=1):
            session.put("t/emg", encode(EmgFrame(seq, 0, 1000.0, b)))
        deadline = time.monotonic() + 5.0
        while relay.frames < 10 and time.monotonic() < deadline:
            time.sleep(0.01)
        relay.stop()
        assert relay.frames == 10 and relay.gaps == 0
        session.put("t/emg", encode(EmgFrame(11, 0, 1000.0, _blocks(1)[0])))
        time.sleep(0.1)
        assert relay.frames == 10  # stopped
    finally:
        session.close()
