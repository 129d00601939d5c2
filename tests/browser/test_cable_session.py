"""End to end in headless Chromium: a cable-robot training session started from the UI.

The Devices page offers "Start session" for the cable robot; the New session
form shows its resist settings (seed 001's defaults), the patient's calibration
state with the way to calibrate, catches a typo itself and shows the server's
422 for a range of motion beyond the patient's, naming the field; then the
session starts with a changed stiffness, runs live and stops."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

from tests.browser.test_live_session import _log_in, page  # noqa: F401  (the page fixture)

playwright = pytest.importorskip("playwright.sync_api")
expect = playwright.expect

pytestmark = pytest.mark.browser


def _keep(shot: Path) -> None:
    if os.environ.get("REHAB_SCREENSHOT_DIR"):  # refresh the screenshot committed under docs/
        shutil.copy(shot, Path(os.environ["REHAB_SCREENSHOT_DIR"]) / shot.name)


def test_start_a_cable_session_from_the_form(backend, device_process, page, tmp_path):  # noqa: F811
    device_process("cable-1", kind="cable")
    pid = backend.patient_id
    _log_in(page, backend)
    page.goto(backend.url + "/devices")
    expect(page.get_by_test_id("start-session-cable-1")).to_be_visible(timeout=10_000)

    page.goto(backend.url + f"/session/new?patient={pid}&device=cable-1")
    expect(page.get_by_test_id("cable-settings")).to_be_visible(timeout=10_000)
    expect(page.get_by_test_id("field-K_ad")).to_have_count(0)
    page.get_by_test_id("field-mode").select_option("active-resistive")
    expect(page.get_by_test_id("field-cable-alpha")).to_have_value("0.8")
    expect(page.get_by_test_id("field-cable-N_d")).to_have_value("2")
    state = page.get_by_test_id("cable-calibration-state")
    expect(state).to_contain_text("not calibrated", timeout=10_000)
    expect(state.get_by_role("link")).to_have_attribute("href", f"/patients/{pid}")
    # the patient's range is what a blank range means
    expect(page.get_by_test_id("field-cable-knee_hi_deg")).to_have_attribute("placeholder", "135")

    # a typo is caught by the form, before any request
    page.get_by_test_id("field-cable-alpha").fill("1.5")
    page.get_by_test_id("btn-start-session").click()
    expect(page.get_by_text("Must be between 0 and 1")).to_be_visible()
    page.get_by_test_id("field-cable-alpha").fill("0.8")
    # a range beyond the patient's is the server's to refuse, and it names the field
    page.get_by_test_id("field-cable-knee_lo_deg").fill("0")
    page.get_by_test_id("field-cable-knee_hi_deg").fill("150")
    page.get_by_test_id("btn-start-session").click()
    error = page.get_by_test_id("form-error")
    expect(error).to_contain_text("(422)", timeout=20_000)
    expect(error).to_contain_text("knee_rom_deg")
    assert backend.client.get("/api/devices/cable-1").json()["busy_session_id"] is None  # nothing moved

    page.get_by_test_id("field-cable-knee_hi_deg").fill("120")
    page.get_by_test_id("field-cable-K_d").fill("30")
    shot = tmp_path / "cable-session-form.png"
    page.screenshot(path=str(shot), full_page=True)
    _keep(shot)
    page.get_by_test_id("btn-start-session").click()
    page.locator("[data-testid=session-state], [data-testid=form-error]").first.wait_for(timeout=30_000)
    if page.get_by_test_id("form-error").count() and page.get_by_test_id("form-error").is_visible():
        raise AssertionError(f"the session did not start: {page.get_by_test_id('form-error').inner_text()}")
    expect(page).to_have_url(re.compile(r"/session/[0-9a-f]{8}-"))
    session_id = page.url.rsplit("/", 1)[1]
    expect(page.get_by_test_id("session-state")).to_have_text("running", timeout=20_000)
    expect(page.get_by_test_id("live-charts")).to_have_attribute("data-kind", "cable")
    expect(page.get_by_test_id("calib-note")).to_contain_text("not calibrated")

    session = backend.client.get(f"/api/sessions/{session_id}").json()
    assert session["device_kind"] == "cable" and session["mode"] == "active-resistive"
    assert session["resist"]["K_d_Nm_per_rad"] == 30.0 and session["resist"]["knee_rom_deg"] == [0.0, 120.0]
    assert session["resist"]["alpha"] == 0.8 and session["resist"]["N_d"] == 2
    page.get_by_test_id("btn-stop").click()
    expect(page.get_by_test_id("session-state")).to_have_text("stopped", timeout=10_000)
