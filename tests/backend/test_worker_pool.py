"""Warm session workers (backend.session.worker_pool), over a real loopback Zenoh router.

No device answers here: each session stays ``starting`` until it is stopped,
which is enough to check the worker's protocol (a request for another session
is dropped, a stop ends this one, the worker says ``idle`` and runs the next
session on the Zenoh session it opened once).
"""

from __future__ import annotations

import time

from backend.session.worker_pool import WorkerPool
from tests.backend.warm_workers import next_message, rig_spec, router  # noqa: F401  (router: a fixture)


def test_a_warm_worker_runs_session_after_session_and_drops_requests_for_others(router, tmp_path):
    pool = WorkerPool((router,), spares=0)
    try:
        worker = pool.acquire()
        pid = worker.process.pid
        for session_id in ("s-1", "s-2"):
            worker.conn.send({"type": "session", "session_id": session_id, "spec": rig_spec(session_id, router, tmp_path)})
            assert next_message(worker.conn, "status")["session_id"] == session_id
            # A late stop of another session (the worker's last one, say) must not end this one.
            worker.conn.send({"type": "stop", "session_id": "someone-else", "reason": "late"})
            time.sleep(0.6)  # more than two status intervals
            status = next_message(worker.conn, "status")
            while worker.conn.poll(0):  # the latest status, after the late stop had its chance
                message = worker.conn.recv()
                status = message if message.get("type") == "status" else status
            assert status["state"] == "starting", status
            worker.conn.send({"type": "stop", "session_id": session_id, "reason": "done"})
            deadline = time.monotonic() + 20.0
            while status["state"] == "starting":
                assert time.monotonic() < deadline, "the stop did not end the session"
                status = next_message(worker.conn, "status")
            assert (status["state"], status["stop_reason"], status["session_id"]) == ("stopped", "done", session_id)
            next_message(worker.conn, "idle")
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
