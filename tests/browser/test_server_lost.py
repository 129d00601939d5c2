"""In headless Chromium: the backend dies while a therapist watches a session.

The live page shows its alarm ("Lost the console server") within 1 s of the
kill, and the device, in a process of its own, is in its safe state by then.
The time is the page's own: from just before the kill to the alarm drawn, on
the page's clock; the test's own view of it is printed beside.
"""

from __future__ import annotations

import time

import pytest

from tests.browser.test_live_session import _log_in, page  # noqa: F401 - page: the live-session tests' Chromium page
from tests.faults.conftest import device_peer, device_status

playwright = pytest.importorskip("playwright.sync_api")

pytestmark = pytest.mark.browser

ALARM_WITHIN_S = 1.0


def test_the_live_page_raises_its_alarm_within_1_s_of_the_backend_dying(backend, device_process, page, tmp_path):
    device_process()
    _log_in(page, backend)
    r = backend.client.post("/api/sessions", json={
        "patient_id": backend.patient_id, "device_id": "rig-1", "mode": "active-assisted",
        "gains": {"K_ad_N_per_m": 15000, "C_ad_N_s_per_m": 15, "M_ad_kg": 0},
        "trajectory": {"kind": "sine", "amplitude_m": 0.02, "frequency_hz": 0.5},
    })
    assert r.status_code == 201, r.text
    page.goto(backend.url + f"/session/{r.json()['id']}")
    playwright.expect(page.get_by_test_id("session-state")).to_have_text("running", timeout=15_000)
    page.wait_for_function("() => document.querySelector('[data-testid=live-chart]')?.dataset.samples > 20", timeout=15_000)
    peer = device_peer(backend)  # reaches the node directly once the router is gone
    # The page's clock just before the kill and at the alarm's first drawing.
    page.evaluate("""() => {
        window.__alarm = null;
        new MutationObserver(() => {
            if (window.__alarm === null && document.querySelector('[data-testid=alarm-server-lost]'))
                window.__alarm = performance.now();
        }).observe(document.body, {childList: true, subtree: true});
        window.__killed = performance.now();
    }""")
    try:
        killed = time.monotonic()
        backend.kill()
        page.wait_for_selector("[data-testid=alarm-server-lost]", timeout=10_000)
        seen_s = time.monotonic() - killed
        # On the page's clock, from just before the kill (the evaluate above) to the alarm.
        page_s = page.evaluate("() => (window.__alarm - window.__killed) / 1000")
        print(f"alarm drawn {page_s * 1e3:.0f} ms after the kill on the page's clock "
              f"(seen by the test after {seen_s * 1e3:.0f} ms)")
        assert page_s <= ALARM_WITHIN_S, page_s
        playwright.expect(page.get_by_test_id("alarm-server-lost")).to_contain_text("stops on its own")
        page.screenshot(path=str(tmp_path / "server-lost.png"))
        status = device_status(peer, backend.site, "rig-1")["status"]
        assert status["safe_state"], status
    finally:
        peer.close()
