"""The relay with a real backend, a cable session and its viewer process: who is refused, what a
therapist receives through the backend, and the relay's end when the browser goes away."""

from __future__ import annotations

import time

import pytest

from tests.viewer3d.conftest import start_cable_session

viser = pytest.importorskip("viser")
import msgspec  # noqa: E402  (viser's dependencies: its wire format)
import websockets.exceptions  # noqa: E402
import zstandard  # noqa: E402
from websockets.sync.client import connect  # noqa: E402

SUBPROTOCOL = f"viser-v{viser.__version__}"


def _wait(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"{what} not within {timeout_s} s")


def _messages(frame: bytes) -> list[dict]:
    """The messages of one viser frame (see viser.infra._infra._message_producer)."""
    inner = int.from_bytes(frame[:8], "little")
    size = int.from_bytes(frame[8:16], "little")
    packed = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + size], max_output_size=inner)
    return msgspec.msgpack.decode(packed)["messages"]


def _open(ws_url: str, client=None):
    cookie = "; ".join(f"{k}={v}" for k, v in client.cookies.items()) if client is not None else None
    return connect(ws_url, subprotocols=[SUBPROTOCOL], additional_headers={"Cookie": cookie} if cookie else None,
                   open_timeout=10, max_size=None, proxy=None)


def _camera() -> bytes:
    """What viser's client sends first: the server counts a client connected (and draws for
    it) from its first camera message."""
    from viser import _messages as m

    camera = m.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.9, -3.7, 0.1), fov=1.0, near=0.01, far=100.0,
        image_height=400, image_width=600, look_at=(0.1, 0.0, -0.15), up_direction=(0.0, 0.0, 1.0),
    )
    return msgspec.msgpack.encode(camera.as_serializable_dict())


def _closed_with(ws_url: str, client=None) -> tuple[int, str]:
    with _open(ws_url, client) as ws:
        with pytest.raises(websockets.exceptions.ConnectionClosed):
            ws.recv(timeout=10)
        return ws.close_code, ws.close_reason


def test_the_relay_serves_those_who_may_see_the_session(backend, start_device):
    start_device("cable-1", kind="cable")
    sid = start_cable_session(backend)
    info = _wait(lambda: (i := backend.client.get("/api/viewer3d", params={"session_id": sid}).json())["running"] and i,
                 30.0, "the viewer process")
    host = backend.url.split("//")[1]
    ws_url = f"ws://{host}/api/viewer3d/ws/{sid}"
    assert info["url"] == f"/api/viewer3d/page/?websocket={ws_url}"
    assert f":{info['port']}" not in info["url"] and info["port"] != backend.http_port

    page = backend.login("viewer").get(info["url"])  # any role gets the page
    assert page.status_code == 200 and b"<html" in page.content[:200].lower()
    assert backend.anonymous().get(info["url"]).status_code == 401

    assert _closed_with(ws_url) == (1008, "not logged in")
    viewer = backend.login("viewer")
    assert _closed_with(ws_url, viewer) == (1008, "no such session for this user")  # not shared with them

    # The therapist watches through the backend: viser's scene, then its redraws.
    therapist = backend.login("therapist")
    t0 = time.monotonic()
    with _open(ws_url, therapist) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        ws.send(_camera())  # the browser-to-viewer direction
        types, nodes, frames, size = set(), set(), 0, 0
        while time.monotonic() - t0 < 2.0 or "/robot/leg/limbs" not in nodes:
            assert time.monotonic() - t0 < 30.0, f"no leg drawn through the relay: {sorted(types)}"
            frame = ws.recv(timeout=10)
            frames, size = frames + 1, size + len(frame)
            for m in _messages(frame):
                types.add(m["type"])
                if "name" in m:
                    nodes.add(m["name"])
        elapsed = time.monotonic() - t0
        status = backend.client.get("/api/viewer3d", params={"session_id": sid}).json()
        print(f"{frames} frames ({size / 1e3:.0f} kB) through the relay in {elapsed:.1f} s; "
              f"viewer: {status['viewers']} client(s), {status['sessions'][sid]['redraws']} redraws")
        assert {"/robot/leg/limbs", "/robot/cable1", "/robot/anchor1"} <= nodes
        assert "SceneNodeUpdateMessage" in types  # the live redraws, not only the first scene
        assert frames >= 10
        assert status["relays"]["open"] == 1 and status["viewers"] == 1
        assert status["sessions"][sid]["redraws"] > 0
    # The browser left (a clean close): the relay and the viewer's client go with it.
    gone = _wait(lambda: (s := backend.client.get("/api/viewer3d").json())["relays"]["open"] == 0 and s["viewers"] == 0 and s,
                 5.0, "the relay's end")
    assert gone["relays"]["opened"] == 1 and gone["relays"]["refused"] == 2

    # Shared with the viewer, the view opens for them too; a connection that just drops ends it as well.
    users = backend.user_ids
    r = backend.login("admin").put(f"/api/patients/{backend.patient_id}/assignments",
                                   json={"therapist_ids": [users["therapist"]], "viewer_ids": [users["viewer"]]})
    assert r.status_code == 200, r.text
    ws = _open(ws_url, viewer)
    ws.send(_camera())
    assert _messages(ws.recv(timeout=10))
    # The session dropdown stays where the relay is pinned: a GUI change does not pass.
    ws.send(msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": "any", "updates": {"value": "other"}}))
    _wait(lambda: backend.client.get("/api/viewer3d").json()["relays"]["gui_dropped"] == 1, 5.0, "the GUI change dropped")
    ws.socket.close()  # no close frame: a tab killed, a network gone
    _wait(lambda: (s := backend.client.get("/api/viewer3d").json())["relays"]["open"] == 0 and s["viewers"] == 0,
          5.0, "the dropped relay's end")
    assert backend.client.get(f"/api/sessions/{sid}").json()["state"] == "running"  # the session never noticed

    # Sharing withdrawn while watching: the relay's re-check closes the view (1008).
    from backend.viewer3d.proxy import RECHECK_S

    with _open(ws_url, viewer) as ws:
        ws.send(_camera())
        ws.recv(timeout=10)
        r = backend.login("admin").put(f"/api/patients/{backend.patient_id}/assignments",
                                       json={"therapist_ids": [users["therapist"]], "viewer_ids": []})
        assert r.status_code == 200, r.text
        t0 = time.monotonic()
        with pytest.raises(websockets.exceptions.ConnectionClosed):
            while True:  # bounded: a view that stays open fails here, not at the suite's timeout
                assert time.monotonic() - t0 < RECHECK_S + 10.0, "the view stayed open after the share was withdrawn"
                ws.recv(timeout=RECHECK_S + 5.0)
        print(f"the view closed {time.monotonic() - t0:.1f} s after the share was withdrawn")
        assert (ws.close_code, ws.close_reason) == (1008, "signed out, or no longer allowed to see this session")
    assert time.monotonic() - t0 <= RECHECK_S + 2.0
    backend.client.post(f"/api/sessions/{sid}/stop")

