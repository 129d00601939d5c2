"""Sessions belong to a patient and a therapist, are audited, and the backend's
log holds no secrets."""

from __future__ import annotations

import time

from tests.conftest import PASSWORD
from tests.integration.helpers import start_session


def _count(admin, action: str) -> int:
    return admin.get("/api/audit", params={"action": action, "limit": 1}).json()["total"]


def test_session_actions_are_audited_once_and_logs_hold_no_secrets(backend, start_device):
    start_device()
    admin = backend.login("admin")
    s = start_session(backend)
    assert s["patient_id"] == backend.patient_id and s["therapist_id"] == backend.user_ids["therapist"]
    assert _count(admin, "session.start") == 1
    backend.client.post(f"/api/sessions/{s['id']}/stop")
    assert _count(admin, "session.stop") == 1
    s2 = start_session(backend)
    backend.login("viewer").post(f"/api/sessions/{s2['id']}/estop")  # not shared with this viewer: 404
    assert _count(admin, "session.estop") == 0
    backend.client.post(f"/api/sessions/{s2['id']}/estop")
    assert _count(admin, "session.estop") == 1
    assert backend.client.post("/api/devices/rig-1/rearm").status_code == 200
    assert _count(admin, "device.rearm") == 1
    # the finished sessions are in the database and the patient's timeline
    time.sleep(0.3)
    timeline = backend.client.get(f"/api/patients/{backend.patient_id}/timeline").json()
    assert [t["session_id"] for t in timeline if t["kind"] == "session"] == [s2["id"], s["id"]]
    assert backend.client.get(f"/api/sessions/{s['id']}").json()["state"] == "stopped"
    log = backend.log_text()
    for secret in (PASSWORD, "Test Patient", "1970-05-01", *[c.cookies.get("rehab_session") for c in (backend.client, admin)]):
        assert secret not in log, secret
    assert "GET /api/sessions/{session_id}" in log  # the access log is there, as route templates


def test_a_sessions_stroke_is_the_patients_narrowed_to_the_device(backend, start_device):
    start_device()
    limits = backend.client.get(f"/api/patients/{backend.patient_id}").json()["limits"]
    r = backend.client.put(f"/api/patients/{backend.patient_id}/limits", json={**limits, "stroke_m": [-0.02, 0.03]})
    assert r.status_code == 200
    body = {
        "patient_id": backend.patient_id,
        "device_id": "rig-1",
        "mode": "active-assisted",
        "gains": {"K_ad_N_per_m": 15000.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0},
        "trajectory": {"kind": "sine", "amplitude_m": 0.05, "frequency_hz": 0.2},
    }
    r = backend.client.post("/api/sessions", json=body)
    assert r.status_code == 422 and "stroke range" in r.json()["detail"]
    assert backend.client.get("/api/devices/rig-1").json()["busy_session_id"] is None
