"""The viewer process over loopback Zenoh: started by the first cable session, fed with its
telemetry, serving the viser page, and gone with the backend."""

from __future__ import annotations

import socket
import time

import httpx
import pytest

from tests.viewer3d.conftest import start_cable_session

# viser is the view's dependency; a backend without it serves no 3-D view.
pytest.importorskip("viser")


def _wait(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"{what} not within {timeout_s} s")


def _port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_the_viewer_receives_the_cable_sessions_telemetry(backend, start_device):
    before = backend.client.get("/api/viewer3d")
    assert before.status_code == 200, before.text
    info = before.json()
    port = info["port"]
    assert info["available"] and info["running"] is False and info["direct_url"] == f"http://127.0.0.1:{port}/"  # lazily started
    assert backend.client.get("/api/viewer3d", params={"session_id": "a/b"}).status_code == 422

    start_device("cable-1", kind="cable")
    sid = start_cable_session(backend)

    def fed():
        info = backend.client.get("/api/viewer3d", params={"session_id": sid}).json()
        s = info["sessions"].get(sid)
        return info if info["running"] and s and s["frames"] >= 10 else None

    t0 = time.monotonic()
    info = _wait(fed, 30.0, "the viewer's first telemetry")
    started_s = time.monotonic() - t0
    assert info["port"] == port and info["direct_url"] == f"http://127.0.0.1:{port}/?websocket=ws://127.0.0.1:{port}/sessions/{sid}"
    period_s = backend.client.get("/api/devices/cable-1").json()["period_s"]
    first = info["sessions"][sid]
    time.sleep(2.0)
    later = backend.login("viewer").get("/api/viewer3d", params={"session_id": sid}).json()["sessions"][sid]
    frames_per_s = (later["frames"] - first["frames"]) / 2.0
    print(f"viewer up and fed {started_s:.1f} s after the session start; {frames_per_s:.1f} batches/s")
    assert later["frames"] > first["frames"]  # still coming (25 batches a second when the machine keeps up)
    assert later["rejected"] == 0 and later["subscribed"] and later["state"] == "running"
    assert later["redraws"] == 0  # nobody watches: nothing drawn

    page = httpx.get(f"http://127.0.0.1:{port}/", timeout=20.0)
    assert page.status_code == 200 and "<html" in page.text.lower()  # viser's client

    assert backend.client.post(f"/api/sessions/{sid}/stop").status_code == 200

    seen = {}

    def unsubscribed():
        seen.update(backend.client.get("/api/viewer3d").json()["sessions"].get(sid) or {})
        return dict(seen) if seen.get("state") in ("stopped", "estopped", "faulted") and not seen["subscribed"] else None

    try:
        done = _wait(unsubscribed, 10.0, "the viewer dropping the stopped session's subscription")
    except AssertionError as exc:
        raise AssertionError(f"{exc}: viewer {seen}, session {backend.client.get(f'/api/sessions/{sid}').json()['state']}") from None
    time.sleep(0.6)
    assert backend.client.get("/api/viewer3d").json()["sessions"][sid]["frames"] == done["frames"]
    # Every sample from its subscription to the session's end, none twice.
    expected = round((done["last_t_s"] - done["first_t_s"]) / period_s) + 1
    stats = backend.client.get(f"/api/sessions/{sid}").json()["stats"]
    print(f"viewer got {done['samples']} samples over t = {done['first_t_s']:.2f}..{done['last_t_s']:.2f} s "
          f"(expected {expected}); the loop sent {stats['commands']} commands")
    assert done["samples"] == expected
    assert done["last_t_s"] == pytest.approx((stats["commands"] - 1) * period_s, abs=2 * period_s)

    backend.close()  # the viewer process goes with the backend
    _wait(lambda: not _port_open(port), 10.0, "the viewer's port closing")
