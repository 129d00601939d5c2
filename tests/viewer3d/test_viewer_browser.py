"""The viser page itself in headless Chromium: it draws a live cable session, at most 30 times a second."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest

from tests.viewer3d.conftest import start_cable_session

# viser is the view's dependency; a backend without it serves no 3-D view.
pytest.importorskip("viser")

playwright = pytest.importorskip("playwright.sync_api")

CHROMIUM = "/usr/bin/chromium"
# SwiftShader: WebGL without a GPU (viser draws with three.js).
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking"]

pytestmark = pytest.mark.browser


@pytest.fixture
def page():
    if not Path(CHROMIUM).exists():
        pytest.fail("Debian's chromium is missing: `make test` installs it (apt-get install chromium)")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        context = browser.new_context(viewport={"width": 1100, "height": 760})
        yield context.new_page()
        context.close()
        browser.close()


def _status(backend, sid):
    info = backend.client.get("/api/viewer3d", params={"session_id": sid}).json()
    return info, info["sessions"].get(sid) or {}


def test_the_viser_page_draws_the_live_session(backend, cable_device_process, page, tmp_path):
    sid = start_cable_session(backend)
    deadline = time.monotonic() + 30.0
    while True:
        info, s = _status(backend, sid)
        if info["running"] and s.get("frames", 0) > 0:
            break
        assert time.monotonic() < deadline, f"viewer not fed: {info}"
        time.sleep(0.2)

    page.goto(info["direct_url"])  # the viewer process itself (the relay: tests/browser/test_leg3d_proxy.py)
    deadline = time.monotonic() + 40.0
    while _status(backend, sid)[1].get("redraws", 0) == 0:  # software WebGL on a busy machine: patience
        assert time.monotonic() < deadline, "the viewer never drew the session"
        time.sleep(0.2)
    # The panel names the session and shows its newest sample.
    try:
        page.wait_for_function(
            "(sid) => document.body.innerText.includes('cable-1 · ' + sid.slice(0, 8))"
            " && document.body.innerText.includes('tensions [N]')",
            arg=sid,
            timeout=30_000,
        )
    except playwright.Error:
        state = backend.client.get(f"/api/sessions/{sid}").json()
        raise AssertionError(f"panel: {page.evaluate('document.body.innerText')!r}; session {state['state']} {state['stop_reason']}")
    state = backend.client.get(f"/api/sessions/{sid}").json()
    assert state["state"] == "running", state["stop_reason"]
    _, first = _status(backend, sid)
    t0 = time.monotonic()
    page.wait_for_timeout(2000)
    info, later = _status(backend, sid)
    elapsed = time.monotonic() - t0
    redraw_hz = (later["redraws"] - first["redraws"]) / elapsed
    frame_hz = (later["frames"] - first["frames"]) / elapsed
    print(f"redraws {redraw_hz:.1f}/s for {frame_hz:.1f} telemetry batches/s, {info['viewers']} viewer(s)")
    assert info["viewers"] == 1
    # Never above the cap: +2 redraws, as each of the two status reads can fall either side of a redraw.
    assert 1.0 <= redraw_hz <= 30.0 + 2.0 / elapsed  # drawn live (about 25/s when idle; the viewer runs at nice 10)
    # Only new data is drawn (+1: the two counters are read at slightly different moments).
    assert later["redraws"] - first["redraws"] <= later["frames"] - first["frames"] + 1

    close = page.locator(".mantine-Notification-closeButton")  # the "software WebGL" notice of a GPU-less browser
    if close.count():
        close.first.dispatch_event("click")  # cosmetic: no actionability wait (timed out under load)
    page.wait_for_timeout(500)
    shot = tmp_path / "cable-3d.png"
    page.screenshot(path=str(shot), timeout=90_000)  # a software-WebGL page under load can take over the 30 s default
    if os.environ.get("REHAB_SCREENSHOT_DIR"):  # refresh the screenshot committed under docs/
        shutil.copy(shot, Path(os.environ["REHAB_SCREENSHOT_DIR"]) / shot.name)
    backend.client.post(f"/api/sessions/{sid}/stop")
