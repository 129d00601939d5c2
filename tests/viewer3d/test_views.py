"""The viewer3d routes in process: the URL the live page gets, viser's page behind the login,
and who the relay refuses, with which close code (no viewer process runs here)."""

from __future__ import annotations

import uuid

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from backend.app import create_app
from backend.config import Settings
from backend.session.models import SessionRecord
from backend.user.schemas import UserCreate
from backend.user.service import create_user
from tests.conftest import PASSWORD, USERS, free_port

pytest.importorskip("viser")

SUBPROTOCOL = "viser-v" + __import__("viser").__version__


@pytest.fixture
def app(tmp_path):
    settings = Settings(
        site=f"v{uuid.uuid4().hex[:8]}",
        zenoh_listen=[f"tcp/127.0.0.1:{free_port()}"],
        data_dir=tmp_path / "data",
        database_url=f"sqlite:///{tmp_path / 'rehab.db'}",
        viser_port=free_port(),
    )
    app = create_app(settings)
    with TestClient(app):
        with app.state.db.session() as db:
            for name, role in USERS.items():
                create_user(db, spec=UserCreate(username=name, password=PASSWORD, role=role))
            db.commit()
        yield app


def _client(app, name: str | None, base_url: str = "http://testserver") -> TestClient:
    client = TestClient(app, base_url=base_url)
    if name:
        r = client.post("/api/auth/login", json={"username": name, "password": PASSWORD})
        assert r.status_code == 200, r.text
    return client


@pytest.fixture
def session_id(app):
    """A (finished) cable session of a patient of ``therapist``'s."""
    therapist = _client(app, "therapist")
    patient = therapist.post(
        "/api/patients", json={"name": "Ada", "birth_date": "1960-02-03", "sex": "female", "height_m": 1.6, "mass_kg": 60}
    ).json()
    sid = str(uuid.uuid4())
    with app.state.db.session() as db:
        therapist_id = next(u["id"] for u in _client(app, "admin").get("/api/users").json() if u["username"] == "therapist")
        db.add(SessionRecord(id=sid, patient_id=patient["id"], therapist_id=therapist_id, device_id="cable-1",
                             device_kind="cable", mode="active-resistive", gains={}, trajectory={}, state="stopped"))
        db.commit()
    app.state.test_patient_id = patient["id"]
    return sid


def test_the_url_is_the_proxied_page_on_the_pages_origin(app):
    info = _client(app, "viewer").get("/api/viewer3d", params={"session_id": "s-1"}).json()
    port = info["port"]
    assert info["url"] == "/api/viewer3d/page/?websocket=ws://testserver/api/viewer3d/ws/s-1"
    assert info["direct_url"] == f"http://127.0.0.1:{port}/?websocket=ws://127.0.0.1:{port}/sessions/s-1"
    assert info["relays"] == {"open": 0, "opened": 0, "refused": 0, "too_slow": 0, "gui_dropped": 0}
    over_tls = _client(app, "viewer", base_url="https://clinic.example:8443").get("/api/viewer3d", params={"session_id": "s-1"})
    assert over_tls.json()["url"] == "/api/viewer3d/page/?websocket=wss://clinic.example:8443/api/viewer3d/ws/s-1"
    assert _client(app, "viewer").get("/api/viewer3d").json()["url"] == "/api/viewer3d/page/"


def test_the_page_needs_a_login_and_is_visers_client(app):
    assert _client(app, None).get("/api/viewer3d/page/").status_code == 401
    viewer = _client(app, "viewer")
    page = viewer.get("/api/viewer3d/page/", params={"websocket": "ws://testserver/api/viewer3d/ws/x"})
    assert page.status_code == 200 and page.headers["content-type"] == "text/html; charset=utf-8"
    assert page.headers["content-encoding"] == "gzip" and page.headers["cache-control"].startswith("private")
    assert b"<html" in page.content[:200].lower()  # httpx decoded it
    plain = viewer.get("/api/viewer3d/page/index.html", headers={"accept-encoding": "identity"})
    assert "content-encoding" not in plain.headers and plain.content == page.content
    assert viewer.get("/api/viewer3d/page/missing.js").status_code == 404
    assert viewer.get("/api/viewer3d/page/%2e%2e/_viser.py").status_code == 404
    assert "connect-src 'self'" in page.headers["content-security-policy"]


def test_the_page_connects_only_to_this_servers_relay(app):
    """viser's client runs what its websocket sends: never let a link point it elsewhere."""
    viewer = _client(app, "viewer")
    for foreign in ("wss://evil.example/x", "ws://testserver.evil.example/api/viewer3d/ws/x",
                    "ws://testserver/api/sessions/x/stream", "ws://testserver/api/viewer3d/ws/a/../../b"):
        r = viewer.get("/api/viewer3d/page/", params={"websocket": foreign})
        assert r.status_code == 400, foreign


def _close_of(client: TestClient, sid: str) -> tuple[int, str, str | None]:
    with pytest.raises(WebSocketDisconnect) as closed:
        with client.websocket_connect(f"/api/viewer3d/ws/{sid}", subprotocols=[SUBPROTOCOL]) as ws:
            accepted = ws.accepted_subprotocol
            ws.receive_bytes()
    return closed.value.code, closed.value.reason, accepted


def test_the_relay_refuses_with_a_code_and_a_reason(app, session_id):
    assert _close_of(_client(app, None), session_id) == (1008, "not logged in", SUBPROTOCOL)
    for who in ("therapist2", "viewer"):  # another therapist's patient, a patient not shared
        assert _close_of(_client(app, who), session_id)[:2] == (1008, "no such session for this user"), who
    assert _close_of(_client(app, "therapist"), "no-such-session")[:2] == (1008, "no such session for this user")
    assert _close_of(_client(app, "therapist"), "-bad-id")[:2] == (1008, "no such session for this user")
    # Those who may see it pass the check and are told the viewer is not running (none here).
    for who in ("therapist", "admin"):
        assert _close_of(_client(app, who), session_id)[:2] == (1013, "the 3-D viewer is not running"), who

    users = {u["username"]: u["id"] for u in _client(app, "admin").get("/api/users").json()}
    r = _client(app, "admin").put(
        f"/api/patients/{app.state.test_patient_id}/assignments",
        json={"therapist_ids": [users["therapist"]], "viewer_ids": [users["viewer"]]},
    )
    assert r.status_code == 200, r.text
    assert _close_of(_client(app, "viewer"), session_id)[:2] == (1013, "the 3-D viewer is not running")  # shared now

    relays = _client(app, "viewer").get("/api/viewer3d").json()["relays"]
    assert relays["refused"] == 8 and relays["opened"] == 0 and relays["open"] == 0


def test_the_relay_refuses_beyond_its_limit(app, session_id):
    import asyncio

    from backend.viewer3d.proxy import MAX_RELAYS
    from backend.viewer3d.views import _relay_slots

    slots = _relay_slots(app)
    for _ in range(MAX_RELAYS):  # as if that many views were open or being opened
        asyncio.run(slots.acquire())
    assert _close_of(_client(app, "therapist"), session_id)[:2] == (1013, "too many 3-D views open")
    assert _close_of(_client(app, None), session_id)[:2] == (1008, "not logged in")  # the login comes first
