"""Two backends of one site on one PostgreSQL, over one Zenoh mesh (issue 15, item 4).

* the device arbitrates: two backends racing to start a session on it get one 201 and one 409;
* a backend stops or e-stops a session that the other one runs (its worker's ``control``
  queryable), and the device latches;
* a therapist on one backend changes the gains of a session the other one runs: the running
  backend checks them as its own (the same region, the same refusal) and the law takes only
  those it let through;
* a device run (identification) started on one backend shows its progress, is confirmed and
  is stopped through the other (the run's control queryable, backend.identification.remote);
* a viewer on one backend watches live a session the other one runs (its telemetry and
  status relayed over Zenoh, backend.session.remote_stream), until it ends, and sees a
  gain change made through either backend;
* a backend that starts while the other runs a session or an identification leaves them
  alone (its start-up marks only its own orphaned sessions and interrupted identifications).
"""

from __future__ import annotations

import threading
import time
import uuid

import pytest
from websockets.exceptions import WebSocketException

from hardware.node.cli import DEFAULT_PERIODS_S
from hardware.node.plant import make_plant
from hardware.node.runtime import DeviceNode
from hardware.profiles import load_rig_profile
from hardware.zenoh_config import make_config
from tests.conftest import Backend
from tests.integration.helpers import start_session
from tests.integration.stream_watcher import StreamWatcher


@pytest.fixture(scope="module")
def two_backends(postgres_server):
    """Started once for the module (two backends take tens of seconds on a busy machine);
    each test leaves the device free and gets a fresh one (``rig``)."""
    site = f"t{uuid.uuid4().hex[:10]}"
    url = postgres_server.create_database()
    a = Backend(site, database_url=url)
    b = None
    try:
        # b is a router of the same site meshed with a's: the device is reached through it.
        b = Backend(site, database_url=url, user_ids=a.user_ids, extra_env={"REHAB_ZENOH_CONNECT": a.zenoh_endpoint})
        yield a, b
    finally:
        if b is not None:
            b.close()
        a.close()


def _rig(backend: Backend) -> DeviceNode:
    """A simulated rig attached to ``backend``'s router, started."""
    plant = make_plant("pneumatic", period_s=DEFAULT_PERIODS_S["pneumatic"], profile=load_rig_profile("seed-002"))
    node = DeviceNode(plant, device_id="rig-1", site=backend.site,
                      zenoh_config=make_config(mode="peer", connect=[backend.zenoh_endpoint]))
    node.start()
    return node


@pytest.fixture
def rig(two_backends):
    """A simulated rig on backend a's router, seen online by both backends."""
    a, b = two_backends
    node = _rig(a)
    try:
        a.wait_device("rig-1", timeout_s=30.0)
        b.wait_device("rig-1", timeout_s=30.0)
        yield node
    finally:
        node.stop()


def test_two_backends_racing_for_one_device_get_one_201_and_one_409(two_backends, rig):
    a, b = two_backends
    answers: dict[str, object] = {}
    go = threading.Barrier(2)

    def start(name: str, backend: Backend) -> None:
        go.wait()
        answers[name] = backend.client.post("/api/sessions", json={
            "patient_id": backend.patient_id, "device_id": "rig-1", "mode": "active-assisted",
            "gains": {"K_ad_N_per_m": 15000.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0},
            "trajectory": {"kind": "hold"},
        })

    threads = [threading.Thread(target=start, args=(n, x)) for n, x in (("a", a), ("b", b))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    codes = sorted(answers[n].status_code for n in ("a", "b"))
    assert codes == [201, 409], {n: (r.status_code, r.text[:200]) for n, r in answers.items()}
    refused = next(r for r in answers.values() if r.status_code == 409)
    print(f"refused start: {refused.json()['detail']}")
    assert "rig-1" in refused.json()["detail"]
    winner_name = next(n for n, r in answers.items() if r.status_code == 201)
    winner = {"a": a, "b": b}[winner_name]
    winner.client.post(f"/api/sessions/{answers[winner_name].json()['id']}/stop")


def test_a_backend_estops_a_session_the_other_runs_and_the_device_latches(two_backends, rig):
    a, b = two_backends
    session = start_session(a)
    assert b.client.get(f"/api/sessions/{session['id']}").json()["state"] == "running"  # the shared records
    sent = time.monotonic()
    r = b.client.post(f"/api/sessions/{session['id']}/estop")
    assert r.status_code == 200, r.text
    deadline = time.monotonic() + 10.0
    while not rig.status.estop_latched:
        assert time.monotonic() < deadline, "the device did not latch its e-stop"
        time.sleep(0.005)
    latched_s = time.monotonic() - sent
    print(f"e-stop through the other backend: device latched {latched_s * 1e3:.0f} ms after the request was sent")
    final = a.client.get(f"/api/sessions/{session['id']}").json()
    assert final["state"] == "estopped", final
    assert b.client.get(f"/api/sessions/{session['id']}").json()["state"] == "estopped"
    # Audited where it was asked for, with who asked.
    admin = b.login("admin")
    entries = admin.get("/api/audit", params={"action": "session.estop"}).json()
    assert any(e["target_id"] == session["id"] for e in entries["entries"])


def test_a_stop_through_the_other_backend_ends_the_session_and_an_unknown_one_is_a_404(two_backends, rig):
    a, b = two_backends
    session = start_session(a)
    r = b.client.post(f"/api/sessions/{session['id']}/stop")
    assert r.status_code == 200, r.text
    assert r.json()["state"] == "stopped", r.json()
    assert b.client.post("/api/sessions/00000000-0000-0000-0000-000000000000/stop").status_code == 404


def test_gains_changed_through_the_other_backend_are_checked_by_the_running_one(two_backends, rig):
    a, b = two_backends
    session = start_session(a, K_ad=15000.0, C_ad=15.0)
    url = f"/api/sessions/{session['id']}/gains"
    inside = {"K_ad_N_per_m": 8000.0, "C_ad_N_s_per_m": 20.0, "M_ad_kg": 0.0}
    watcher = StreamWatcher(b.url, b.client, session["id"])  # b's live stream of a's session
    try:
        sent = time.monotonic()
        r = b.client.patch(url, json=inside)
        assert r.status_code == 200, r.text
        print(f"gain change through the other backend: answered in {(time.monotonic() - sent) * 1e3:.0f} ms")
        assert r.json()["state"] == "running" and r.json()["gains"] == inside, r.json()
        assert r.json()["stats"]["frames"] > 0  # the running worker's status, not only the row
        live_on_a = a.client.get(f"/api/sessions/{session['id']}").json()  # a's live session
        row_on_b = b.client.get(f"/api/sessions/{session['id']}").json()  # b reads the shared row
        assert live_on_a["gains"] == inside and row_on_b["gains"] == inside, (live_on_a, row_on_b)
        # The stream shows the new gains too, not those it opened with.
        deadline = time.monotonic() + 10.0
        while not any(s["gains"] == inside for s in watcher.sessions()) and time.monotonic() < deadline:
            time.sleep(0.1)
        streamed = [s["gains"] for s in watcher.sessions()]
        assert streamed[0] != inside and inside in streamed, streamed
        print(f"b's stream showed the new gains {time.monotonic() - sent:.2f} s after the change was sent")
    finally:
        watcher.close()

    # Outside the robust region: refused with the running backend's own message, nothing changes.
    outside = {"K_ad_N_per_m": 100.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0}
    r = b.client.patch(url, json=outside)
    assert r.status_code == 422, r.text
    refused = r.json()["detail"][0]["msg"]
    assert "Nearest stable gains" in refused, refused
    local = a.client.patch(url, json=outside)
    assert local.status_code == 422 and local.json()["detail"][0]["msg"] == refused, local.text
    for backend in (a, b):
        read = backend.client.get(f"/api/sessions/{session['id']}").json()
        assert read["state"] == "running" and read["gains"] == inside, read

    # Audited once, where the therapist asked (the refusals are not changes).
    admin = b.login("admin")
    entries = admin.get("/api/audit", params={"action": "session.gains.update"}).json()["entries"]
    assert [e["target_id"] for e in entries].count(session["id"]) == 1, entries
    assert b.client.patch("/api/sessions/00000000-0000-0000-0000-000000000000/gains", json=inside).status_code == 404

    r = a.client.post(f"/api/sessions/{session['id']}/stop")
    assert r.status_code == 200, r.text
    r = b.client.patch(url, json=inside)
    assert r.status_code == 409 and "not running" in r.json()["detail"], r.text
    # The law took the change let through, and only that one (the recording's events, on a).
    deadline = time.monotonic() + 20.0
    while True:
        r = a.client.get(f"/api/sessions/{session['id']}/recording/events")
        changes = [e for e in r.json() if e["kind"] == "gain_change"] if r.status_code == 200 else []
        if changes or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert len(changes) == 1 and changes[0]["detail"]["K_ad_N_per_m"] == 8000.0, (r.status_code, changes)


def test_a_device_run_is_confirmed_and_stopped_through_the_other_backend(two_backends, rig):
    a, b = two_backends
    r = a.client.post(f"/api/patients/{a.patient_id}/identifications/device-run",
                      json={"device_id": "rig-1", "configurations": [1, 2], "duration_s": 5.0, "confirm_pose": True})
    assert r.status_code == 202, r.text
    run_id = r.json()["id"]
    stop_url, confirm_url = f"/api/identifications/{run_id}/stop", f"/api/identifications/{run_id}/confirm-pose"

    def progress_on_a(ready, timeout_s: float = 60.0) -> dict:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            row = a.client.get(f"/api/identifications/{run_id}", headers={"X-Rehab-Background": "1"}).json()
            assert row["status"] == "running", row
            if row["progress"] and ready(row["progress"]):
                return row["progress"]
            time.sleep(0.1)
        raise AssertionError(f"no such progress of run {run_id} within {timeout_s} s")

    progress_on_a(lambda p: p["stage"] == "confirm-pose")
    # The therapist's next requests reach b (behind one origin): b asks a, which runs the run,
    # for its progress too (what the page polls).
    on_b = b.client.get(f"/api/identifications/{run_id}", headers={"X-Rehab-Background": "1"}).json()
    assert on_b["status"] == "running" and on_b["progress"]["stage"] == "confirm-pose", on_b
    confirmed = b.client.post(confirm_url)
    assert confirmed.status_code == 200, confirmed.text
    again = b.client.post(confirm_url)
    assert again.status_code == 409 and "not waiting" in again.json()["detail"], again.text
    session_id = progress_on_a(lambda p: p["stage"] == "exciting" and p["fraction"] > 0.1)["session_id"]
    on_b = b.client.get(f"/api/identifications/{run_id}", headers={"X-Rehab-Background": "1"}).json()
    assert on_b["progress"]["session_id"] == session_id and on_b["progress"]["records"] == 2, on_b
    # The history list, read on b, carries the run's progress too.
    listed = b.client.get(f"/api/patients/{a.patient_id}/identifications").json()
    [listed_run] = [r for r in listed if r["id"] == run_id]
    assert listed_run["status"] == "running" and listed_run["progress"]["session_id"] == session_id, listed_run
    sent = time.monotonic()
    stopped = b.client.post(stop_url)
    assert stopped.status_code == 200, stopped.text
    print(f"device run stopped through the other backend: answered in {time.monotonic() - sent:.2f} s")
    done = stopped.json()
    assert done["status"] == "failed", done
    assert done["error"].startswith("stopped by therapist during configuration 1 (record 1 of 2)"), done["error"]
    assert b.client.post(stop_url).status_code == 409  # nothing left to stop, on either backend
    assert a.client.post(stop_url).status_code == 409
    session = b.client.get(f"/api/sessions/{session_id}").json()
    assert session["state"] == "stopped" and session["stop_reason"] == "stopped by therapist", session
    # Audited where the therapist asked, once each.
    admin = b.login("admin")
    for action in ("patient.identification.confirm_pose", "patient.identification.stop"):
        entries = admin.get("/api/audit", params={"action": action}).json()["entries"]
        assert [e["target_id"] for e in entries].count(str(run_id)) == 1, (action, entries)


WATCH_S = 4.0
RIG_PERIOD_S = DEFAULT_PERIODS_S["pneumatic"]


def test_a_viewer_on_the_other_backend_watches_a_session_live_until_it_stops(two_backends, rig):
    a, b = two_backends
    admin = b.login("admin")
    # The patient shared with the viewer (kept its therapist).
    r = admin.put(f"/api/patients/{a.patient_id}/assignments",
                  json={"therapist_ids": [a.user_ids["therapist"]], "viewer_ids": [a.user_ids["viewer"]]})
    assert r.status_code == 200, r.text
    viewer = b.login("viewer")
    session = start_session(a, trajectory={"kind": "sine", "amplitude_m": 0.02, "frequency_hz": 0.5})
    # Someone the patient is not shared with gets no stream from b either.
    with pytest.raises(WebSocketException):
        StreamWatcher(b.url, b.login("therapist2"), session["id"]).join(5.0)
    watcher = StreamWatcher(b.url, viewer, session["id"])
    try:
        time.sleep(WATCH_S)
        stop_sent = time.monotonic()
        r = a.client.post(f"/api/sessions/{session['id']}/stop")
        assert r.status_code == 200, r.text
        assert watcher.join(15.0), "the stream did not close after the session ended"
    finally:
        watcher.close()
    arrivals, batches = watcher.telemetry(until=stop_sent)
    assert len(arrivals) >= 2, watcher.messages[:5]
    assert set(batches[0]) == {"t_s", "x_d_m", "x_c_m", "x_m", "force_N"}  # the pneumatic law's viewer channels
    t_s = [t for batch in batches for t in batch["t_s"]]
    span_s = arrivals[-1] - arrivals[0]
    rate_hz, messages_hz = len(t_s) / span_s, (len(arrivals) - 1) / span_s
    print(f"remote stream on b: {len(t_s)} samples in {span_s:.2f} s ({rate_hz:.1f}/s, the rig's {1 / RIG_PERIOD_S:.1f}/s),"
          f" {messages_hz:.1f} telemetry messages/s")
    assert all(later > earlier for earlier, later in zip(t_s, t_s[1:])), "samples out of order or repeated"
    assert rate_hz >= 0.6 / RIG_PERIOD_S, rate_hz  # every sample (a busy VM misses a few periods)
    assert messages_hz >= 10.0, messages_hz  # the worker publishes every 40 ms
    statuses = watcher.sessions()
    running = [s for s in statuses if s["state"] == "running"]
    assert running and running[-1]["stats"]["frames"] > 0 and running[-1]["period_s"] == pytest.approx(RIG_PERIOD_S)
    assert running[-1]["id"] == session["id"] and running[-1]["device_id"] == "rig-1"
    assert statuses[-1]["state"] == "stopped", statuses[-1]  # the end, then the socket closes
    assert watcher.close_code == 1000, watcher.close_code


def _running_identification(database_url: str, patient_id: int, user_id: int, backend_node: str | None) -> int:
    """A ``running`` identification row as a backend writes it when a fit or a device run starts."""
    from backend.database.core import Database
    from backend.identification.models import Identification

    db = Database(database_url)
    try:
        with db.session() as s:
            row = Identification(patient_id=patient_id, created_by=user_id, source="rig", status="running",
                                 configurations=["1"], backend_node=backend_node)
            s.add(row)
            s.commit()
            return row.id
    finally:
        db.dispose()


def test_a_backend_starting_beside_a_running_session_leaves_it_running(site, postgres_server):
    url = postgres_server.create_database()
    a = Backend(site, database_url=url)
    node = _rig(a)
    b = None
    try:
        a.wait_device("rig-1", timeout_s=30.0)
        session = start_session(a)
        # And an identification a runs (its row as a's start writes it), beside one from before nodes.
        a_node = (a.data_dir / "node-id").read_text().strip()
        ours = _running_identification(url, a.patient_id, a.user_ids["therapist"], a_node)
        legacy = _running_identification(url, a.patient_id, a.user_ids["therapist"], None)
        b = Backend(site, database_url=url, user_ids=a.user_ids, extra_env={"REHAB_ZENOH_CONNECT": a.zenoh_endpoint})
        time.sleep(1.0)
        assert a.client.get(f"/api/sessions/{session['id']}").json()["state"] == "running"
        assert a.client.get(f"/api/identifications/{ours}").json()["status"] == "running"
        interrupted = a.client.get(f"/api/identifications/{legacy}").json()  # b's start takes it as its own
        assert interrupted["status"] == "failed" and interrupted["error"].startswith("interrupted"), interrupted
        a.client.post(f"/api/sessions/{session['id']}/stop")
    finally:
        if b is not None:
            b.close()
        node.stop()
        a.close()
