"""A session's ``control`` queryable taking gain changes from another backend (issue 15, item 4).

* the worker's parsing of a control query (:func:`backend.session.worker.parse_control_request`);
* the worker's protocol, over a real loopback Zenoh router and a warm worker with
  no device (its session stays ``starting``): a gain change asked over Zenoh goes
  up the pipe for the web process to check and is answered with the web
  process's verdict, a malformed one is refused at once, one still waiting at
  the session's end is refused as not running;
* how the asking backend reads the answers (``SessionManager.change_gains_remote``).
"""

from __future__ import annotations

import json
import threading
import time

import pytest
import zenoh

from backend.session import service
from backend.session.errors import SessionError
from backend.session.service import SessionManager
from backend.session.worker import parse_control_request
from backend.session.worker_pool import WorkerPool
from hardware.protocol import keys
from hardware.zenoh_config import make_config
from tests.backend.warm_workers import next_message, rig_spec, router  # noqa: F401  (router: a fixture)

GAINS = {"K_ad_N_per_m": 8000.0, "C_ad_N_s_per_m": 20.0, "M_ad_kg": 0.0}


# -- parsing -------------------------------------------------------------------


def test_a_control_request_is_parsed_to_its_type_and_a_few_named_numbers():
    assert parse_control_request(None) == {"type": "status", "reason": ""}
    assert parse_control_request(b"") == {"type": "status", "reason": ""}
    assert parse_control_request(b'{"type": "estop", "reason": "' + b"x" * 500 + b'"}') == {"type": "estop", "reason": "x" * 200}
    payload = json.dumps({"type": "gains", "gains": {"K_ad_N_per_m": 8000, "C_ad_N_s_per_m": 20.5}}).encode()
    assert parse_control_request(payload) == {"type": "gains", "gains": {"K_ad_N_per_m": 8000.0, "C_ad_N_s_per_m": 20.5}}
    assert parse_control_request(b'{"type": "gains", "gains": {"delta": 0.3}}') == {"type": "gains", "gains": {"delta": 0.3}}


@pytest.mark.parametrize("payload", [
    b"[1, 2]",  # not an object
    b"not json",
    b'{"type": "reboot"}',
    b'{"type": "gains"}',  # no gains
    b'{"type": "gains", "gains": {}}',
    b'{"type": "gains", "gains": [8000]}',
    b'{"type": "gains", "gains": {"K_ad_N_per_m": "8000"}}',
    b'{"type": "gains", "gains": {"K_ad_N_per_m": true}}',
    b'{"type": "gains", "gains": {"K_ad_N_per_m": NaN}}',
    b'{"type": "gains", "gains": {"K_ad_N_per_m": Infinity}}',
    json.dumps({"type": "gains", "gains": {f"g{i}": 1.0 for i in range(9)}}).encode(),
    json.dumps({"type": "gains", "gains": {"K" * 41: 1.0}}).encode(),
])
def test_a_malformed_control_request_is_refused(payload):
    with pytest.raises(ValueError):
        parse_control_request(payload)


# -- the worker's protocol -----------------------------------------------------


class _Asker(threading.Thread):
    """A backend of the mesh asking the session's control queryable, in the background."""

    def __init__(self, zenoh_session, session_id: str, request: dict, timeout_s: float = 30.0):
        super().__init__(daemon=True)
        self.zenoh, self.request, self.timeout_s = zenoh_session, request, timeout_s
        self.key = keys.session_key_any_site(session_id, "control")
        self.answers: list[dict] = []
        self.start()

    def run(self) -> None:
        for reply in self.zenoh.get(self.key, payload=json.dumps(self.request).encode(), timeout=self.timeout_s):
            if reply.ok is not None:
                self.answers.append(json.loads(reply.ok.payload.to_bytes()))

    def answer(self, timeout_s: float = 30.0) -> dict:
        self.join(timeout_s)
        assert not self.is_alive(), "the query was not answered"
        assert len(self.answers) == 1, self.answers
        return self.answers[0]


def _wait_control(zenoh_session, session_id: str, timeout_s: float = 20.0) -> None:
    """Until the worker's control queryable answers (it is declared as the session starts)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        asker = _Asker(zenoh_session, session_id, {"type": "status"}, timeout_s=1.0)
        asker.join(5.0)
        if asker.answers:
            return
    raise AssertionError("the session's control queryable did not answer")


def test_a_gain_change_over_zenoh_is_answered_with_the_web_process_verdict(router, tmp_path):
    pool = WorkerPool((router,), spares=0)
    asking = zenoh.open(make_config(mode="peer", connect=[router]))
    worker = None
    try:
        worker = pool.acquire()
        session_id = "gains-1"
        worker.conn.send({"type": "session", "session_id": session_id, "spec": rig_spec(session_id, router, tmp_path)})
        _wait_control(asking, session_id)

        # Taken: the web process sends the checked gains, then its answer.
        asker = _Asker(asking, session_id, {"type": "gains", "gains": GAINS})
        request = next_message(worker.conn, "gains_request")
        assert (request["session_id"], request["gains"]) == (session_id, GAINS)
        worker.conn.send({"type": "gains", "session_id": session_id, "gains": GAINS})
        worker.conn.send({"type": "gains_answer", "session_id": session_id, "request_id": request["request_id"],
                          "answer": {"ok": True, "gains": GAINS}})
        answer = asker.answer()
        assert answer["ok"] and answer["gains"] == GAINS and answer["state"] == "starting", answer
        assert answer["device_id"] == "nobody" and answer["site"] == "pooltest"

        # Refused: the web process's status and message, as they are. And one at a time:
        # a second change waits until the first is answered.
        asker = _Asker(asking, session_id, {"type": "gains", "gains": {"K_ad_N_per_m": 100.0, "C_ad_N_s_per_m": 15.0}})
        request = next_message(worker.conn, "gains_request")
        second = _Asker(asking, session_id, {"type": "gains", "gains": GAINS})
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:  # statuses only, no second gains_request
            if worker.conn.poll(0.05):
                assert worker.conn.recv()["type"] == "status"
        # An answer for another session, or another request, answers nothing.
        worker.conn.send({"type": "gains_answer", "session_id": "someone-else", "request_id": request["request_id"],
                          "answer": {"ok": True}})
        worker.conn.send({"type": "gains_answer", "session_id": session_id, "request_id": request["request_id"] + 100,
                          "answer": {"ok": True}})
        worker.conn.send({"type": "gains_answer", "session_id": session_id, "request_id": request["request_id"],
                          "answer": {"ok": False, "status": 422, "error": "too soft", "nearest": None}})
        answer = asker.answer()
        assert (answer["ok"], answer["status"], answer["error"]) == (False, 422, "too soft"), answer
        request = next_message(worker.conn, "gains_request")  # now the second
        assert request["gains"] == GAINS
        worker.conn.send({"type": "gains_answer", "session_id": session_id, "request_id": request["request_id"],
                          "answer": {"ok": True, "gains": GAINS}})
        assert second.answer()["ok"]

        # Malformed: refused by the worker at once, nothing goes up the pipe.
        asker = _Asker(asking, session_id, {"type": "gains", "gains": {"K_ad_N_per_m": "soft"}})
        answer = asker.answer()
        assert not answer["ok"] and "finite number" in answer["error"], answer

        # Still waiting when the session ends: refused as not running.
        asker = _Asker(asking, session_id, {"type": "gains", "gains": GAINS})
        next_message(worker.conn, "gains_request")
        worker.conn.send({"type": "stop", "session_id": session_id, "reason": "done"})
        answer = asker.answer()
        assert (answer["ok"], answer["status"], answer["error"]) == (False, 409, "session is stopped, not running"), answer
        next_message(worker.conn, "idle")
    finally:
        asking.close()
        if worker is not None:
            pool.release(worker)
        pool.close()


# -- the asking backend --------------------------------------------------------


@pytest.fixture
def asking_manager(monkeypatch):
    """A SessionManager with only what ``change_gains_remote`` uses; the worker's answers are the test's."""
    manager = SessionManager.__new__(SessionManager)
    manager._zenoh = object()
    sent: list[dict] = []

    def answer_with(answer, status={"ok": True, "state": "running"}):  # noqa: B006  (read only)
        def ask(zenoh_session, key, request, *, timeout_s):
            sent.append({"key": key, "request": request})
            return status if request["type"] == "status" else answer
        monkeypatch.setattr(service, "ask_json", ask)

    return manager, answer_with, sent


def test_the_asking_backend_reads_the_running_backends_answer(asking_manager):
    manager, answer_with, sent = asking_manager
    answer_with({"ok": True, "state": "running", "gains": GAINS})
    assert manager.change_gains_remote(session_id="s-1", gains=GAINS)["gains"] == GAINS
    assert sent == [{"key": "rehab/*/sessions/s-1/control", "request": {"type": "status"}},
                    {"key": "rehab/*/sessions/s-1/control", "request": {"type": "gains", "gains": GAINS}}]

    answer_with({"ok": False, "status": 422, "error": "outside eq. 36", "nearest": {"assist_scale": 1.0, "delta": 0.3}})
    with pytest.raises(SessionError) as refused:
        manager.change_gains_remote(session_id="s-1", gains={"assist_scale": 1.5})
    assert (refused.value.status, refused.value.message, refused.value.nearest) == (
        422, "outside eq. 36", {"assist_scale": 1.0, "delta": 0.3})

    answer_with({"ok": False, "status": 409, "error": "session is starting, not running"})
    with pytest.raises(SessionError) as refused:
        manager.change_gains_remote(session_id="s-1", gains=GAINS)
    assert (refused.value.status, getattr(refused.value, "nearest", None)) == (409, None)

    answer_with({"ok": False, "error": "unknown request 'gains'"})  # a worker of an older backend
    with pytest.raises(SessionError) as refused:
        manager.change_gains_remote(session_id="s-1", gains=GAINS)
    assert refused.value.status == 409

    answer_with({"ok": False, "status": 200, "error": "?"})  # no status a refusal may take
    with pytest.raises(SessionError) as refused:
        manager.change_gains_remote(session_id="s-1", gains=GAINS)
    assert refused.value.status == 409


def test_no_worker_or_no_answer_is_a_503_and_no_worker_sends_no_gains(asking_manager):
    manager, answer_with, sent = asking_manager
    answer_with({"ok": True}, status=None)  # nobody runs it (a row left live by a backend that died)
    with pytest.raises(SessionError) as refused:
        manager.change_gains_remote(session_id="s-1", gains=GAINS)
    assert refused.value.status == 503 and "no backend of the mesh runs" in refused.value.message
    assert [s["request"]["type"] for s in sent] == ["status"]

    answer_with(None)  # a worker, but the gain change goes unanswered
    with pytest.raises(SessionError) as refused:
        manager.change_gains_remote(session_id="s-1", gains=GAINS, timeout_s=1.0)
    assert refused.value.status == 503 and "did not answer the gain change" in refused.value.message
