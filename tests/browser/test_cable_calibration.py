"""End to end in headless Chromium: a therapist opens a patient's profile, sees "not
calibrated", starts the cable robot's calibration (a device process of its own),
watches the progress bar, then reads the held-out errors and the measured vs
fitted tau_m plot at the knee; a viewer sees the result and no start button."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from tests.browser.test_live_session import _log_in, page  # noqa: F401  (the page fixture)

playwright = pytest.importorskip("playwright.sync_api")

pytestmark = pytest.mark.browser


def test_calibrate_the_cable_robot_from_the_patient_page(backend, device_process, page, tmp_path):  # noqa: F811
    device_process("cable-1", kind="cable")
    pid = backend.patient_id
    _log_in(page, backend)
    page.goto(backend.url + f"/patients/{pid}")
    playwright.expect(page.get_by_test_id("calib-current")).to_contain_text("not calibrated", timeout=10_000)
    playwright.expect(page.get_by_test_id("calib-device")).to_have_value("cable-1", timeout=10_000)

    page.get_by_test_id("calib-start").click()
    playwright.expect(page.get_by_test_id("calib-progress-bar")).to_be_visible(timeout=20_000)
    playwright.expect(page.get_by_test_id("calib-progress-text")).to_contain_text("Moving the leg", timeout=10_000)
    playwright.expect(page.get_by_test_id("calib-live-link")).to_be_visible()  # the manoeuvre is a session like any
    playwright.expect(page.get_by_test_id("calib-stop")).to_be_enabled()
    page.get_by_test_id("calib-live-link").click()
    playwright.expect(page.get_by_test_id("calib-note")).to_contain_text("calibration manoeuvre", timeout=15_000)
    playwright.expect(page.get_by_test_id("session-state")).to_have_text("running")
    page.go_back()
    playwright.expect(page.get_by_test_id("calib-progress-bar")).to_be_visible(timeout=10_000)
    bar = page.get_by_test_id("calib-progress-bar")
    page.wait_for_timeout(3000)
    early = int(bar.get_attribute("aria-valuenow") or 0)
    page.wait_for_timeout(3000)
    assert int(bar.get_attribute("aria-valuenow") or 0) > early  # the bar follows the 20 s manoeuvre

    ended = page.locator('[data-testid="calib-result"], [data-testid="calib-failed"]')
    playwright.expect(ended.first).to_be_visible(timeout=90_000)
    row = backend.client.get(f"/api/patients/{pid}/cable-calibrations").json()[0]
    assert row["status"] == "done", f"calibration failed: {row['error']}"
    playwright.expect(page.get_by_test_id("calib-result")).to_be_visible()
    chart = page.get_by_test_id("calib-knee-chart")
    playwright.expect(chart).to_be_visible()
    assert int(chart.get_attribute("data-points")) >= 400
    knee = page.get_by_test_id("calib-heldout-knee").inner_text()
    assert knee.endswith("N·m") and float(knee.split()[0]) < 0.1, knee
    playwright.expect(page.get_by_test_id("calib-current")).to_contain_text("calibrated")
    playwright.expect(page.get_by_test_id("calib-current")).to_contain_text("active cable sessions use it")
    playwright.expect(page.get_by_test_id("calib-list").locator("tbody tr")).to_have_count(1)
    page.wait_for_timeout(300)  # the chart's first paint
    card = page.locator(".calib-card")
    card.scroll_into_view_if_needed()
    shot = tmp_path / "cable-calibration.png"
    card.screenshot(path=str(shot))
    if os.environ.get("REHAB_SCREENSHOT_DIR"):  # refresh the screenshot committed under docs/
        shutil.copy(shot, Path(os.environ["REHAB_SCREENSHOT_DIR"]) / shot.name)

    # The stored fit is what the API serves.
    rows = backend.client.get(f"/api/patients/{pid}/cable-calibrations").json()
    assert rows[0]["status"] == "done" and f"{rows[0]['held_out_rms_Nm']['knee']:.3f}" == knee.split()[0]

    # The next active session uses it, and its live page says which.
    r = backend.client.post("/api/sessions", json={"patient_id": pid, "device_id": "cable-1", "mode": "active-resistive"})
    assert r.status_code == 201, r.text
    session = r.json()
    assert session["calibration_id"] == rows[0]["id"]
    page.goto(backend.url + f"/session/{session['id']}")
    playwright.expect(page.get_by_test_id("calib-note")).to_contain_text(f"τm calibration #{rows[0]['id']}", timeout=15_000)
    backend.client.post(f"/api/sessions/{session['id']}/stop")

    # A viewer of the patient reads the calibration and has nothing to start it with.
    admin = backend.login("admin")
    ids = backend.user_ids
    r = admin.put(f"/api/patients/{pid}/assignments", json={"therapist_ids": [ids["therapist"]], "viewer_ids": [ids["viewer"]]})
    assert r.status_code == 200, r.text
    viewer = backend.login("viewer")
    host = backend.url.split("//")[1].split(":")[0]
    page.context.clear_cookies()
    page.context.add_cookies([{"name": k, "value": v, "domain": host, "path": "/"} for k, v in viewer.cookies.items()])
    page.goto(backend.url + f"/patients/{pid}")
    playwright.expect(page.get_by_test_id("calib-result")).to_be_visible(timeout=10_000)
    assert page.get_by_test_id("calib-start").count() == 0
    assert viewer.post(f"/api/patients/{pid}/cable-calibrations", json={"device_id": "cable-1"}).status_code == 403
