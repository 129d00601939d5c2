"""Bad input gets a clear error and changes nothing."""

from __future__ import annotations

import json
import time

import zenoh

from hardware.protocol import keys
from hardware.protocol.frames import StateFlags, StateFrame, encode
from hardware.zenoh_config import make_config
from tests.integration.helpers import start_session

GOOD = {
    "device_id": "rig-1",
    "mode": "active-assisted",
    "gains": {"K_ad_N_per_m": 15000.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0},
    "trajectory": {"kind": "hold", "amplitude_m": 0.0, "frequency_hz": 0.0},
}


def good(backend) -> dict:
    return {**GOOD, "patient_id": backend.patient_id}


def _post_raw(backend, text: str):
    return backend.client.post("/api/sessions", content=text, headers={"content-type": "application/json"})


def test_health(backend):
    assert backend.anonymous().get("/api/health").json() == {"status": "ok"}


def test_bad_requests_are_refused_and_change_nothing(backend, start_device):
    start_device()
    r = backend.client.post("/api/sessions", json=dict(good(backend), device_id="no-such-rig"))
    assert r.status_code == 404 and "no-such-rig" in r.json()["detail"]
    nan_body = json.dumps(good(backend)).replace("15000.0", "NaN")
    assert "NaN" in nan_body
    r = _post_raw(backend, nan_body)
    assert r.status_code == 422 and "K_ad_N_per_m" in json.dumps(r.json()["detail"])
    r = _post_raw(backend, json.dumps(good(backend)).replace("15000.0", "Infinity"))
    assert r.status_code == 422
    r = backend.client.post("/api/sessions", json={**good(backend), "gains": {**GOOD["gains"], "C_ad_N_s_per_m": -1}})
    assert r.status_code == 422 and "C_ad_N_s_per_m" in json.dumps(r.json()["detail"])
    r = backend.client.post("/api/sessions", json={**good(backend), "mode": "turbo"})
    assert r.status_code == 422
    assert backend.client.get("/api/sessions").json() == []
    assert backend.client.get("/api/devices").json()[0]["busy_session_id"] is None
    assert backend.client.get("/api/sessions/nope").status_code == 404


def test_second_session_on_a_busy_device_is_409(backend, start_device):
    start_device()
    first = start_session(backend)
    r = backend.client.post("/api/sessions", json=good(backend))
    assert r.status_code == 409 and first["id"] in r.json()["detail"]
    assert backend.client.get(f"/api/sessions/{first['id']}").json()["state"] == "running"
    assert len(backend.client.get("/api/sessions").json()) == 1
    backend.client.post(f"/api/sessions/{first['id']}/stop")


def test_a_state_frame_with_nan_is_dropped_and_counted(backend, start_device):
    start_device()
    s = start_session(backend)
    rogue = zenoh.open(make_config(mode="peer", connect=[backend.zenoh_endpoint]))
    try:
        time.sleep(1.0)  # let the rogue peer join the routing
        key = keys.device_key(backend.site, "rig-1", "state")
        bad = StateFrame(10**6, time.time_ns(), StateFlags.NONE, 0, (float("nan"), 0.0, 0.0, 3e5, 3e5, 0.0))
        for _ in range(3):
            rogue.put(key, encode(bad))
        time.sleep(0.5)
        read = backend.client.get(f"/api/sessions/{s['id']}").json()
        assert read["stats"]["rejected"]["nan"] == 3
        assert read["state"] == "running"  # the loop went on with the real frames
    finally:
        rogue.close()
        backend.client.post(f"/api/sessions/{s['id']}/stop")
