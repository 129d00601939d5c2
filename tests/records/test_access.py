"""Every route of the app, asked by anonymous, viewer, therapist and admin.

The policy below is the specification.  The test enumerates the routes from
the app itself, so a new route without a line here fails the test instead of
escaping it; and it checks the route *declares* its roles (a ``require_role``
dependency), so authorization is never left to the body of a view.
"""

from __future__ import annotations

import re

import pytest
from fastapi.routing import APIRoute, APIWebSocketRoute, _iter_included_route_candidates
from starlette.websockets import WebSocketDisconnect


ALL = {"viewer", "therapist", "admin"}
CARERS = {"therapist", "admin"}
ADMIN = {"admin"}
PUBLIC = None  # no login needed

POLICY: dict[tuple[str, str], set[str] | None] = {
    ("GET", "/api/health"): PUBLIC,
    ("POST", "/api/auth/login"): PUBLIC,
    ("POST", "/api/auth/logout"): ALL,
    ("GET", "/api/auth/me"): ALL,
    ("GET", "/api/users"): ADMIN,
    ("POST", "/api/users"): ADMIN,
    ("PATCH", "/api/users/{user_id}"): ADMIN,
    ("GET", "/api/patients"): ALL,
    ("POST", "/api/patients"): CARERS,
    ("GET", "/api/patients/{patient_id}"): ALL,
    ("PATCH", "/api/patients/{patient_id}"): CARERS,
    ("PUT", "/api/patients/{patient_id}/anthropometrics"): CARERS,
    ("PUT", "/api/patients/{patient_id}/limits"): CARERS,
    ("PUT", "/api/patients/{patient_id}/assignments"): ADMIN,
    ("GET", "/api/patients/{patient_id}/timeline"): ALL,
    ("GET", "/api/patients/{patient_id}/progress"): ALL,
    ("POST", "/api/patients/{patient_id}/identifications"): CARERS,
    ("POST", "/api/patients/{patient_id}/identifications/rig-run"): CARERS,
    ("POST", "/api/patients/{patient_id}/identifications/device-run"): CARERS,
    ("POST", "/api/identifications/{identification_id}/confirm-pose"): CARERS,
    ("POST", "/api/identifications/{identification_id}/stop"): CARERS,
    ("GET", "/api/sessions/{session_id}/identification"): ALL,
    ("GET", "/api/patients/{patient_id}/identifications"): ALL,
    ("GET", "/api/identifications/{identification_id}"): ALL,
    ("POST", "/api/patients/{patient_id}/cable-calibrations"): CARERS,
    ("GET", "/api/patients/{patient_id}/cable-calibrations"): ALL,
    ("GET", "/api/patients/{patient_id}/cable-calibrations/{calibration_id}"): ALL,
    ("POST", "/api/patients/{patient_id}/emg-references"): CARERS,
    ("GET", "/api/patients/{patient_id}/emg-references"): ALL,
    ("GET", "/api/patients/{patient_id}/emg-references/{reference_id}"): ALL,
    ("GET", "/api/audit"): ADMIN,
    ("GET", "/api/devices"): ALL,
    ("GET", "/api/devices/{device_id}"): ALL,
    ("GET", "/api/viewer3d"): ALL,
    ("GET", "/api/viewer3d/page/{path}"): ALL,  # viser's page (the relay checks the session's patient)
    ("POST", "/api/devices/{device_id}/rearm"): CARERS,
    ("POST", "/api/sessions"): CARERS,
    ("GET", "/api/sessions"): ALL,
    ("GET", "/api/sessions/{session_id}"): ALL,
    ("POST", "/api/sessions/{session_id}/stop"): CARERS,
    ("PATCH", "/api/sessions/{session_id}/gains"): CARERS,
    ("POST", "/api/sessions/{session_id}/estop"): ALL,
    ("GET", "/api/sessions/{session_id}/recording/series"): ALL,
    ("GET", "/api/sessions/{session_id}/recording/events"): ALL,
    ("GET", "/api/sessions/{session_id}/recording/summary"): ALL,
    ("GET", "/api/sessions/{session_id}/export.csv"): ALL,
    ("GET", "/api/sessions/{session_id}/recording.mcap"): ALL,
    ("GET", "/api/sessions/{session_id}/clinical-summary"): ALL,
    ("GET", "/api/sessions/{session_id}/report.pdf"): ALL,
    ("GET", "/api/stability/rigs"): ALL,
    ("POST", "/api/stability/map"): ALL,
    ("POST", "/api/stability/check"): ALL,
    ("POST", "/api/stability/root-locus"): ALL,
    ("POST", "/api/assist/design"): ALL,
    ("GET", "/api/sessions/{session_id}/assist"): ALL,
    ("GET", "/api/sessions/{session_id}/emg/summary"): ALL,
    ("GET", "/api/sessions/{session_id}/emg/series"): ALL,
    ("GET", "/api/emg/compare"): ALL,
    ("GET", "/{path}"): PUBLIC,  # the SPA's files
}
WEBSOCKETS = {"/api/sessions/{session_id}/stream": ALL, "/api/viewer3d/ws/{session_id}": ALL}
DOCS = {"/openapi.json", "/docs", "/docs/oauth2-redirect", "/redoc"}


def _declared_roles(route: APIRoute) -> set[str] | None:
    """The roles of the route's require_role dependency, if it declares one."""
    found = None
    stack = list(route.dependant.dependencies)
    while stack:
        dep = stack.pop()
        roles = getattr(dep.call, "roles", None)
        if roles is not None:
            found = set(roles) if found is None else found & set(roles)
        stack.extend(dep.dependencies)
    return found


def _routes(app):
    # FastAPI >= 0.16x nests included routers; this yields the effective routes
    # (full path, router-level dependencies included), as the app serves them.
    for route in _iter_included_route_candidates(app.routes):
        if isinstance(route, APIRoute):
            for method in route.methods - {"HEAD"}:
                yield method, route.path_format.replace(":path", ""), route
        elif isinstance(route, APIWebSocketRoute):
            yield "WS", route.path, route


def test_every_route_has_a_policy_and_declares_it(api):
    missing, wrong, seen = [], [], 0
    for method, path, route in _routes(api.app):
        if method == "WS":
            if path not in WEBSOCKETS:
                missing.append(("WS", path))
            continue
        if path in DOCS:
            continue
        key = (method, path)
        if key not in POLICY:
            missing.append(key)
            continue
        seen += 1
        declared = _declared_roles(route)
        if declared != POLICY[key]:
            wrong.append((key, declared, POLICY[key]))
    assert seen >= 25, f"only {seen} routes found: is the route walk still right?"
    assert not missing, f"routes without an access policy in this test: {missing}"
    assert not wrong, f"routes whose declared roles differ from the policy: {wrong}"


def _fill(path: str, ids: dict) -> str:
    return re.sub(r"\{(\w+)\}", lambda m: str(ids[m.group(1)]), path)


@pytest.fixture
def world(api):
    """A patient of ``therapist`` shared with ``viewer``; ``therapist2`` has none."""
    therapist = api.client("therapist")
    patient = therapist.post(
        "/api/patients", json={"name": "Ada", "birth_date": "1960-02-03", "sex": "female", "height_m": 1.6, "mass_kg": 60}
    ).json()
    users = {u["username"]: u["id"] for u in api.client("admin").get("/api/users").json()}
    r = api.client("admin").put(
        f"/api/patients/{patient['id']}/assignments",
        json={"therapist_ids": [users["therapist"]], "viewer_ids": [users["viewer"]]},
    )
    assert r.status_code == 200, r.text
    return {"patient_id": patient["id"], "user_id": users["viewer"], "device_id": "no-rig",
            "session_id": "00000000-0000-0000-0000-000000000000", "identification_id": 999999, "calibration_id": 999999,
            "reference_id": 999999, "path": "index.html"}


@pytest.mark.parametrize("who", [None, "viewer", "therapist", "admin"])
def test_each_role_gets_exactly_its_routes(api, world, who):
    client = api.client(who)
    for method, path, route in _routes(api.app):
        if method == "WS" or path in DOCS or (method, path) == ("POST", "/api/auth/logout"):
            continue
        allowed = POLICY[(method, path)]
        url = _fill(path, world)
        response = client.request(method, url, json={} if method in ("POST", "PUT", "PATCH") else None)
        if allowed is PUBLIC:
            assert response.status_code not in (401, 403), (who, method, url, response.status_code)
        elif who is None:
            assert response.status_code == 401, (who, method, url, response.status_code)
        elif who in allowed:
            assert response.status_code not in (401, 403), (who, method, url, response.status_code, response.text)
        else:
            assert response.status_code == 403, (who, method, url, response.status_code)


def test_websocket_stream_needs_a_login(api, world):
    with pytest.raises(WebSocketDisconnect) as closed:
        with api.client(None).websocket_connect(f"/api/sessions/{world['session_id']}/stream") as ws:
            ws.receive_text()
    assert closed.value.code == 4401


def test_another_therapists_patient_is_not_found(api, world):
    pid = world["patient_id"]
    other = api.client("therapist2")
    assert other.get(f"/api/patients/{pid}").status_code == 404
    assert other.get(f"/api/patients/{pid}/timeline").status_code == 404
    assert other.put(f"/api/patients/{pid}/limits", json=_limits()).status_code == 404
    assert all(p["id"] != pid for p in other.get("/api/patients").json())
    r = other.post("/api/sessions", json=_session_body(pid))
    assert r.status_code == 404 and r.json()["detail"] == "unknown patient"


def test_a_viewer_reads_but_cannot_treat(api, world):
    pid = world["patient_id"]
    viewer = api.client("viewer")
    assert viewer.get(f"/api/patients/{pid}").status_code == 200
    assert viewer.put(f"/api/patients/{pid}/limits", json=_limits()).status_code == 403
    assert viewer.post("/api/sessions", json=_session_body(pid)).status_code == 403
    # and nothing changed
    assert api.client("therapist").get(f"/api/patients/{pid}").json()["limits"]["max_interaction_force_N"] == 300.0


def _limits() -> dict:
    return {
        "rom_deg": {"hip": [-10, 100], "knee": [0, 120], "ankle": [-30, 15]},
        "max_interaction_force_N": 200,
        "max_joint_torque_Nm": 40,
        "pain_threshold": 4,
        "stroke_m": [-0.08, 0.08],
    }


def _session_body(pid: int) -> dict:
    return {
        "patient_id": pid,
        "device_id": "rig-1",
        "mode": "passive",
        "gains": {"K_ad_N_per_m": 15000, "C_ad_N_s_per_m": 15, "M_ad_kg": 0},
        "trajectory": {"kind": "hold", "amplitude_m": 0, "frequency_hz": 0},
    }
