"""Warm session workers (backend.session.worker_pool), over a real loopback Zenoh router.

No device answers here: each session stays ``starting`` until it is stopped,
which is enough to check the worker's protocol (a request for another session
is dropped, a stop ends this one, the worker says ``idle`` and runs the next
session on the Zenoh session it opened once).
"""

from __future__ import annotations

import time

import pytest
import zenoh

from backend.session.admittance import AdmittanceGains, InnerPdGains
from backend.session.pneumatic_law import PneumaticAdmittanceSpec
from backend.session.trajectory import Trajectory
from backend.session.worker import WorkerSpec
from backend.session.worker_pool import WorkerPool
from hardware.plants.pneumatic_cylinder import CylinderGeometry
from hardware.zenoh_config import make_config
from tests.conftest import free_port


@pytest.fixture
def router():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = zenoh.open(make_config(mode="router", listen=[endpoint]))
    yield endpoint
    session.close()


def _spec(session_id: str, endpoint: str, tmp_path) -> WorkerSpec:
    law = PneumaticAdmittanceSpec(
        gains=AdmittanceGains(15000.0, 15.0),
        inner_pd=InnerPdGains(8000.0, 40.0),
        x_c_limits_m=(-0.05, 0.05),
        max_force_N=500.0,
        trajectory=Trajectory(),
        geometry=CylinderGeometry(),
    )
    return WorkerSpec(
        session_id=session_id, site="pooltest", device_id="nobody", period_s=0.016, law=law, link_timeout_s=30.0,
        command_window_fraction=0.5, zenoh_connect=(endpoint,), recording_path=str(tmp_path / f"{session_id}.mcap"),
        device_info={"kind": "pneumatic"}, metadata={},
    )


def _next(conn, kind: str, timeout_s: float = 20.0) -> dict:
    """The worker's next message of type ``kind`` (statuses come every 0.25 s)."""
    deadline = time.monotonic() + timeout_s
    while conn.poll(max(0.0, deadline - time.monotonic())):
        message = conn.recv()
        if message.get("type") == kind:
            return message
    raise AssertionError(f"no {kind!r} from the worker within {timeout_s} s")


def test_a_warm_worker_runs_session_after_session_and_drops_requests_for_others(router, tmp_path):
    pool = WorkerPool((router,), spares=0)
    try:
        worker = pool.acquire()
        pid = worker.process.pid
        for session_id in ("s-1", "s-2"):
            worker.conn.send({"type": "session", "session_id": session_id, "spec": _spec(session_id, router, tmp_path)})
            assert _next(worker.conn, "status")["session_id"] == session_id
            # A late stop of another session (the worker's last one, say) must not end this one.
            worker.conn.send({"type": "stop", "session_id": "someone-else", "reason": "late"})
            time.sleep(0.6)  # more than two status intervals
            status = _next(worker.conn, "status")
            while worker.conn.poll(0):  # the latest status, after the late stop had its chance
                message = worker.conn.recv()
                status = message if message.get("type") == "status" else status
            assert status["state"] == "starting", status
            worker.conn.send({"type": "stop", "session_id": session_id, "reason": "done"})
            deadline = time.monotonic() + 20.0
            while status["state"] == "starting":
                assert time.monotonic() < deadline, "the stop did not end the session"
                status = _next(worker.conn, "status")
            assert (status["state"], status["stop_reason"], status["session_id"]) == ("stopped", "done", session_id)
            _next(worker.conn, "idle")
            pool.release(worker)
            worker = pool.acquire()
            assert worker.process.pid == pid  # the same process, its Zenoh session still open
        assert pool.started == 1
    finally:
        pool.release(worker)
        pool.close()
    assert not worker.alive()


def test_the_pool_keeps_a_spare_ready_and_replaces_a_dead_one(router):
    pool = WorkerPool((router,), spares=1)
    try:
        first = pool.acquire()  # none idle yet: started now, and a spare behind it
        deadline = time.monotonic() + 30.0
        while pool.idle() < 1:
            assert time.monotonic() < deadline, "no spare worker came up"
            time.sleep(0.05)
        assert pool.started == 2
        spare = pool._idle[0]
        spare.process.kill()
        spare.process.join(timeout=5.0)
        second = pool.acquire()  # the dead spare is dropped, a new one started
        assert second.alive() and second.process.pid not in (first.process.pid, spare.process.pid)
        first.close()
        second.close()
    finally:
        pool.close()
