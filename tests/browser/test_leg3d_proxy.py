"""End to end in headless Chromium: a viewer the patient is shared with opens a cable session's
live page and sees the 3-D view through the backend (viser's page and its websocket on the
page's own origin): the viser canvas draws the leg, and no request goes to the viewer's port."""

from __future__ import annotations

import io
import os
import shutil
import time
from pathlib import Path

import pytest

from tests.viewer3d.conftest import backend, cable_device_process, start_cable_session  # noqa: F401  (fixtures)

pytest.importorskip("viser")
playwright = pytest.importorskip("playwright.sync_api")

CHROMIUM = "/usr/bin/chromium"
# SwiftShader: WebGL without a GPU (viser draws with three.js).
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking"]

pytestmark = pytest.mark.browser

SCREENSHOT_TIMEOUT_MS = 90_000


@pytest.fixture
def context():
    if not Path(CHROMIUM).exists():
        pytest.fail("Debian's chromium is missing: `make test` installs it (apt-get install chromium)")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        context = browser.new_context(viewport={"width": 1400, "height": 1000})
        yield context
        context.close()
        browser.close()


def _distinct_colours(png: bytes) -> int:
    from PIL import Image

    image = Image.open(io.BytesIO(png)).convert("RGB").resize((200, 150))
    return len(set(image.getdata()))


def test_a_shared_viewer_watches_the_leg_through_the_backend(backend, cable_device_process, context, tmp_path):  # noqa: F811
    ids = backend.user_ids
    r = backend.login("admin").put(f"/api/patients/{backend.patient_id}/assignments",
                                   json={"therapist_ids": [ids["therapist"]], "viewer_ids": [ids["viewer"]]})
    assert r.status_code == 200, r.text
    sid = start_cable_session(backend)
    viewer = backend.login("viewer")
    host = backend.url.split("//")[1].split(":")[0]
    context.add_cookies([{"name": k, "value": v, "domain": host, "path": "/"} for k, v in viewer.cookies.items()])

    requests, sockets = [], []
    context.on("request", lambda req: requests.append(req.url))  # every frame's, the iframe's included
    page = context.new_page()
    page.on("websocket", lambda ws: sockets.append(ws.url))
    page.goto(backend.url + f"/session/{sid}")

    iframe = page.get_by_test_id("leg-3d-view")
    playwright.expect(iframe).to_be_visible(timeout=40_000)  # the viewer process starts with the session
    port = backend.client.get("/api/viewer3d").json()["port"]
    ws_url = f"ws://127.0.0.1:{backend.http_port}/api/viewer3d/ws/{sid}"
    assert iframe.get_attribute("src") == f"/api/viewer3d/page/?websocket={ws_url}"

    view = page.frame_locator('[data-testid="leg-3d-view"]')
    playwright.expect(view.locator("canvas").first).to_be_visible(timeout=40_000)
    try:  # the panel names the session and shows its newest sample: the scene is live
        playwright.expect(view.locator("body")).to_contain_text("tensions [N]", timeout=40_000)
        playwright.expect(view.locator("body")).to_contain_text(f"cable-1 · {sid[:8]}")
    except AssertionError:
        state = backend.client.get(f"/api/sessions/{sid}").json()
        raise AssertionError(f"session {state['state']} {state['stop_reason']}; "
                             f"viewer {backend.client.get('/api/viewer3d').json()}") from None
    status = backend.client.get("/api/viewer3d", params={"session_id": sid}).json()
    first = status["sessions"][sid]["redraws"]
    t0 = time.monotonic()
    page.wait_for_timeout(2000)
    status = backend.client.get("/api/viewer3d", params={"session_id": sid}).json()
    redraw_hz = (status["sessions"][sid]["redraws"] - first) / (time.monotonic() - t0)
    print(f"{redraw_hz:.1f} redraws/s through the relay; relays {status['relays']}; {len(requests)} requests")
    assert status["relays"]["open"] == 1 and status["viewers"] == 1
    assert redraw_hz >= 1.0  # drawn live (about 25/s when idle, at most 30; the viewer runs at nice 10)

    # Everything came from the page's origin: viser's page, its websocket; nothing from the viewer's port.
    assert any(u.startswith(backend.url + "/api/viewer3d/page/") for u in requests)
    assert ws_url in sockets
    direct = [u for u in requests + sockets if f":{port}" in u]
    assert not direct, direct
    elsewhere = sorted({u.split("?")[0] for u in requests if not u.startswith((backend.url, "data:", "blob:"))})
    print("requests:", sorted({u.split("?")[0] for u in requests}), "sockets:", sockets)
    assert not elsewhere, elsewhere  # no CDN either: a clinic network may have no internet

    close = view.locator(".mantine-Notification-closeButton")  # the "software WebGL" notice of a GPU-less browser
    if close.count():  # cosmetic (the screenshot): no actionability wait, which timed out on a loaded machine
        close.first.dispatch_event("click")
    page.wait_for_timeout(500)
    # Screenshots of the page clipped to the elements: an element's own screenshot waits for
    # it to be "stable" over two animation frames, which a WebGL canvas redrawing in software
    # on a loaded machine did not reach in 30 s.
    iframe.evaluate("element => element.scrollIntoView()")
    # A page redrawing WebGL in software (~25 frames/s) under two CPU hogs took over
    # Playwright's 30 s default to hand over a frame once: give it 90 s.
    drawn = page.screenshot(clip=iframe.bounding_box(), timeout=SCREENSHOT_TIMEOUT_MS)
    assert _distinct_colours(drawn) > 30, "the 3-D view's canvas looks blank"  # the leg, cables, grid, labels
    card = page.locator(".leg-3d-view")
    card.evaluate("element => element.scrollIntoView()")
    shot = tmp_path / "leg-3d-proxied.png"
    page.screenshot(path=str(shot), clip=card.bounding_box(), timeout=SCREENSHOT_TIMEOUT_MS)
    if os.environ.get("REHAB_SCREENSHOT_DIR"):  # refresh the screenshot committed under docs/
        shutil.copy(shot, Path(os.environ["REHAB_SCREENSHOT_DIR"]) / shot.name)

    page.close()  # the colleague closes the tab: the relay and the viewer's client go with it
    deadline = time.monotonic() + 10.0
    while (s := backend.client.get("/api/viewer3d").json())["relays"]["open"] or s["viewers"]:
        assert time.monotonic() < deadline, f"relay still open after the tab closed: {s['relays']}, {s['viewers']} viewer(s)"
        time.sleep(0.2)
    backend.client.post(f"/api/sessions/{sid}/stop")
