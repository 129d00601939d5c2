"""Warm recorders (backend.recording.process.RecorderPool), over a real loopback Zenoh router.

One recorder process records session after session on the Zenoh session it
opened once; each recording holds its own session's frames only, a file it
cannot make is a clear error before the session, and the recorder stays usable.
"""

from __future__ import annotations

import time

import pytest
import zenoh

from backend.recording.process import RecorderPool, RecorderProcess
from backend.recording.reader import open_recording
from hardware.protocol import keys
from hardware.protocol.frames import StateFrame, encode
from hardware.zenoh_config import make_config
from tests.conftest import free_port

SITE, DEVICE = "warmrec", "rig-8"


@pytest.fixture
def router():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = zenoh.open(make_config(mode="router", listen=[endpoint]))
    yield endpoint, session
    session.close()


def _recorder(pool: RecorderPool, endpoint: str, path, session_id: str) -> RecorderProcess:
    return RecorderProcess(path=str(path), session_id=session_id, site=SITE, device_id=DEVICE, device_kind="pneumatic",
                           metadata={"note": session_id}, zenoh_connect=[endpoint], pool=pool)


def _publish_states(router_session, first_seq: int, n: int) -> None:
    publisher = router_session.declare_publisher(keys.device_key(SITE, DEVICE, "state"))
    for k in range(first_seq, first_seq + n):
        publisher.put(encode(StateFrame(k, time.time_ns(), 0, 0, (0.0,) * 6)))
        time.sleep(0.005)
    time.sleep(0.3)  # let the last frames reach the recorder before its stop
    publisher.undeclare()


def test_one_warm_recorder_records_session_after_session(router, tmp_path):
    endpoint, router_session = router
    pool = RecorderPool((endpoint,), spares=0, max_idle=1)
    try:
        first = _recorder(pool, endpoint, tmp_path / "a.mcap", "sess-a")
        first.start()
        _publish_states(router_session, 1, 20)
        first.stop()
        assert pool.idle() == 1 and pool.started == 1  # back in the pool, its file closed
        rec_a = open_recording(tmp_path / "a.mcap")
        assert [f.seq for f, _ in rec_a.frames("state")] == list(range(1, 21))

        second = _recorder(pool, endpoint, tmp_path / "b.mcap", "sess-b")
        second.start()
        assert pool.started == 1  # the same process, no new Zenoh session
        _publish_states(router_session, 100, 10)
        second.stop()
        second.stop()  # idempotent
        rec_b = open_recording(tmp_path / "b.mcap")
        assert [f.seq for f, _ in rec_b.frames("state")] == list(range(100, 110))
        assert not rec_a.truncated and not rec_b.truncated
    finally:
        pool.close()


def test_a_recording_it_cannot_make_is_an_error_and_the_recorder_stays_usable(router, tmp_path):
    endpoint, router_session = router
    pool = RecorderPool((endpoint,), spares=0, max_idle=1)
    try:
        bad = _recorder(pool, endpoint, tmp_path / "no-such-folder" / "x.mcap", "sess-x")
        with pytest.raises(RuntimeError, match="the session recorder did not start: .*no-such-folder"):
            bad.start()
        assert pool.idle() == 1  # refused cleanly: still warm
        good = _recorder(pool, endpoint, tmp_path / "c.mcap", "sess-c")
        good.start()
        assert pool.started == 1
        _publish_states(router_session, 1, 5)
        good.stop()
        assert len(list(open_recording(tmp_path / "c.mcap").frames("state"))) == 5
    finally:
        pool.close()


def test_without_a_pool_a_recorder_is_its_own_process_and_ends_with_its_session(router, tmp_path):
    endpoint, router_session = router
    recorder = RecorderProcess(path=str(tmp_path / "d.mcap"), session_id="sess-d", site=SITE, device_id=DEVICE,
                               device_kind="pneumatic", metadata={}, zenoh_connect=[endpoint])
    recorder.start()
    process = recorder._child.process
    _publish_states(router_session, 1, 5)
    recorder.stop()
    process.join(timeout=5.0)
    assert not process.is_alive()
    assert len(list(open_recording(tmp_path / "d.mcap").frames("state"))) == 5
