"""End to end in headless Chromium: start a session, watch it live, press E-STOP."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

playwright = pytest.importorskip("playwright.sync_api")

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]

pytestmark = pytest.mark.browser


@pytest.fixture
def page(tmp_path):
    if not Path(CHROMIUM).exists():
        pytest.fail("Debian's chromium is missing: `make test` installs it (apt-get install chromium)")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        context = browser.new_context(viewport={"width": 1400, "height": 900})
        yield context.new_page()
        context.close()
        browser.close()


def _samples(page) -> int:
    return int(page.get_by_test_id("live-chart").get_attribute("data-samples") or 0)


def _log_in(page, backend) -> None:
    # The therapist's session cookie, so the page opens logged in.
    host = backend.url.split("//")[1].split(":")[0]
    page.context.add_cookies(
        [{"name": k, "value": v, "domain": host, "path": "/"} for k, v in backend.client.cookies.items()]
    )


def test_watch_and_estop_a_session(backend, device_process, page, tmp_path):
    device_process()  # its own process: an in-process node shares the GIL with Playwright
    _log_in(page, backend)
    r = backend.client.post(
        "/api/sessions",
        json={
            "patient_id": backend.patient_id,
            "device_id": "rig-1",
            "mode": "active-assisted",
            "gains": {"K_ad_N_per_m": 15000, "C_ad_N_s_per_m": 15, "M_ad_kg": 0},
            "trajectory": {"kind": "sine", "amplitude_m": 0.03, "frequency_hz": 0.5},
        },
    )
    assert r.status_code == 201, r.text
    page.goto(backend.url + f"/session/{r.json()['id']}")

    state = page.get_by_test_id("session-state")
    playwright.expect(state).to_have_text("running", timeout=10_000)
    page.wait_for_function(
        "() => document.querySelector('[data-testid=live-chart]')?.dataset.samples > 50", timeout=10_000
    )
    # The therapist's Gains card (issue 5) loads its stability map meanwhile; the
    # map is computed off the web process, so the chart keeps growing.
    playwright.expect(page.get_by_test_id("live-gains-form")).to_be_visible(timeout=10_000)
    first = _samples(page)
    page.wait_for_timeout(1500)
    assert _samples(page) > first + 40  # about 62 samples a second at 16 ms
    shot = tmp_path / "live-session.png"
    page.screenshot(path=str(shot))
    if os.environ.get("REHAB_SCREENSHOT_DIR"):  # refresh the screenshot committed under docs/
        shutil.copy(shot, Path(os.environ["REHAB_SCREENSHOT_DIR"]) / shot.name)

    # Live gain changes go through the same check as the start: refused outside
    # the robust region (with the nearest stable gains), applied inside it.
    page.get_by_test_id("live-K_ad").fill("500")
    page.get_by_test_id("btn-apply-gains").click()
    playwright.expect(page.get_by_test_id("gains-error")).to_contain_text("Nearest stable gains", timeout=10_000)
    page.get_by_test_id("live-K_ad").fill("12000")
    page.get_by_test_id("btn-apply-gains").click()
    playwright.expect(page.get_by_test_id("gains-applied")).to_be_visible(timeout=10_000)
    playwright.expect(page.get_by_test_id("session-gains")).to_contain_text("12000", timeout=10_000)

    page.get_by_test_id("btn-estop").click()
    playwright.expect(state).to_have_text("estopped", timeout=5_000)
    frozen = _samples(page)
    page.wait_for_timeout(500)
    assert _samples(page) == frozen
    assert backend.client.get("/api/devices/rig-1").json()["busy_session_id"] is None
