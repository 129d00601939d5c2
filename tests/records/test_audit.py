"""Each audited action leaves exactly one entry; no entry or log line holds a
password, a token or a personal-data value."""

from __future__ import annotations

import logging

from sqlalchemy import select

from backend.audit.models import AuditEntry
from backend.audit.service import ACTIONS
from tests.conftest import PASSWORD

SECRET_NAME = "Zebedee Quixote-Nightingale"
SECRET_BIRTH = "1951-07-19"
SECRET_NOTE = "lives-alone-on-elm-street"


def _entries(api) -> list[AuditEntry]:
    with api.db().session() as db:
        return list(db.scalars(select(AuditEntry).order_by(AuditEntry.id)))


def _counts(api) -> dict[str, int]:
    counts: dict[str, int] = {}
    for e in _entries(api):
        counts[e.action] = counts.get(e.action, 0) + 1
    return counts


def test_each_action_leaves_exactly_one_entry_and_no_secrets(api, caplog):
    caplog.set_level(logging.DEBUG)
    admin, therapist = api.client("admin"), api.client("therapist")
    users = {u["username"]: u["id"] for u in admin.get("/api/users").json()}
    fresh = api.client(None)
    patient = therapist.post(
        "/api/patients",
        json={"name": SECRET_NAME, "birth_date": SECRET_BIRTH, "sex": "other", "height_m": 1.7, "mass_kg": 70, "notes": SECRET_NOTE},
    ).json()
    pid = patient["id"]
    limits = patient["limits"]
    segments = patient["anthropometrics"]["segments"]
    new_password = "another-secret-password"
    steps = [
        ("login", lambda: fresh.post("/api/auth/login", json={"username": "viewer", "password": PASSWORD})),
        ("logout", lambda: fresh.post("/api/auth/logout")),
        ("login.failed", lambda: fresh.post("/api/auth/login", json={"username": "viewer", "password": "guess-" + PASSWORD})),
        ("user.create", lambda: admin.post("/api/users", json={"username": "newbie", "password": new_password, "role": "viewer"})),
        ("user.update", lambda: admin.patch(f"/api/users/{users['viewer']}", json={"password": new_password})),
        ("patient.list", lambda: therapist.get("/api/patients", params={"q": SECRET_NAME[:7]})),
        ("patient.read", lambda: therapist.get(f"/api/patients/{pid}")),
        ("patient.create", lambda: therapist.post("/api/patients", json={"name": SECRET_NAME + " Jr", "birth_date": SECRET_BIRTH, "sex": "male", "height_m": 1.2, "mass_kg": 30})),
        ("patient.update", lambda: therapist.patch(f"/api/patients/{pid}", json={"notes": SECRET_NOTE + "!"})),
        ("patient.anthropometrics.update", lambda: therapist.put(f"/api/patients/{pid}/anthropometrics", json={"segments": segments})),
        ("patient.limits.update", lambda: therapist.put(f"/api/patients/{pid}/limits", json=limits)),
        ("patient.assignments.update", lambda: admin.put(f"/api/patients/{pid}/assignments", json={"therapist_ids": [users["therapist"]], "viewer_ids": []})),
        ("patient.timeline.read", lambda: therapist.get(f"/api/patients/{pid}/timeline")),
        ("audit.search", lambda: admin.get("/api/audit", params={"action": "login"})),
    ]
    for action, call in steps:
        before = _counts(api)
        response = call()
        assert response.status_code < 400 or action == "login.failed", (action, response.text)
        after = _counts(api)
        changed = {k: after.get(k, 0) - before.get(k, 0) for k in set(after) | set(before) if after.get(k, 0) != before.get(k, 0)}
        assert changed == {action: 1}, (action, changed)
    assert {a for a, _ in steps} <= set(ACTIONS)

    tokens = [c.cookies.get("rehab_session") for c in api.clients.values() if c.cookies.get("rehab_session")]
    secrets = [PASSWORD, new_password, SECRET_NAME, SECRET_NAME[:7], SECRET_BIRTH, SECRET_NOTE, *tokens]
    for entry in _entries(api):
        text = " ".join(str(getattr(entry, c.name)) for c in AuditEntry.__table__.columns)
        assert not any(s in text for s in secrets), text
    for rec in caplog.records:
        if rec.name.startswith(("httpx", "httpcore")):
            continue  # the test's own HTTP client, not the server
        line = rec.getMessage()
        assert not any(s in line for s in secrets), line


def test_the_api_has_no_route_that_changes_the_log(api):
    admin = api.client("admin")
    for method in ("PUT", "PATCH", "DELETE", "POST"):
        assert admin.request(method, "/api/audit").status_code in (404, 405)
        assert admin.request(method, "/api/audit/1").status_code in (404, 405)
