"""End to end in headless Chromium, as a therapist and a viewer would use it."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

from tests.browser.test_live_session import CHROMIUM, CHROMIUM_ARGS, playwright  # noqa: F401
from tests.conftest import PASSWORD

pytestmark = pytest.mark.browser
expect = playwright.expect


@pytest.fixture
def browser_page():
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        context = browser.new_context(viewport={"width": 1400, "height": 1000}, accept_downloads=True)
        yield context.new_page()
        context.close()
        browser.close()


def _log_in(page, url, username):
    page.goto(url + "/login")
    page.get_by_test_id("login-username").fill(username)
    page.get_by_test_id("login-password").fill(PASSWORD)
    page.get_by_test_id("login-submit").click()
    expect(page.get_by_test_id("user-menu")).to_be_visible(timeout=10_000)


def test_therapist_runs_and_reviews_a_session_and_a_viewer_cannot_start_one(backend, device_process, browser_page, tmp_path):
    page = browser_page
    device_process()  # its own process: an in-process node shares the GIL with Playwright
    _log_in(page, backend.url, "therapist")

    # a new patient
    page.goto(backend.url + "/patients")
    page.get_by_test_id("btn-new-patient").click()
    page.get_by_test_id("patient-form-name").fill("Grace Hopper")
    page.get_by_test_id("patient-form-birth_date").fill("1956-12-09")
    page.get_by_test_id("patient-form-sex").select_option("female")
    page.get_by_test_id("patient-form-height_m").fill("1.68")
    page.get_by_test_id("patient-form-mass_kg").fill("61")
    page.get_by_test_id("patient-save").click()
    expect(page.get_by_test_id("patient-name")).to_have_text(re.compile("Grace Hopper"), timeout=10_000)
    patient_id = int(re.search(r"/patients/(\d+)", page.url).group(1))

    # narrower limits
    page.get_by_test_id("limits-stroke_min").fill("-0.06")
    page.get_by_test_id("limits-stroke_max").fill("0.06")
    page.get_by_test_id("limits-save").click()
    expect(page.get_by_test_id("limits-saved")).to_be_visible(timeout=5_000)
    assert backend.client.get(f"/api/patients/{patient_id}").json()["limits"]["stroke_m"] == [-0.06, 0.06]

    # a short session on the simulated rig
    page.get_by_test_id("btn-start-session-for-patient").click()
    page.get_by_test_id("field-device").select_option("rig-1")
    page.get_by_test_id("field-K_ad").fill("15000")
    page.get_by_test_id("field-C_ad").fill("15")
    page.get_by_test_id("field-trajectory-kind").select_option("sine")
    page.get_by_test_id("field-amplitude").fill("0.02")
    page.get_by_test_id("field-frequency").fill("0.5")
    page.get_by_test_id("btn-start-session").click()
    expect(page.get_by_test_id("session-state")).to_have_text("running", timeout=15_000)
    page.wait_for_function("() => document.querySelector('[data-testid=live-chart]')?.dataset.samples > 100", timeout=10_000)
    page.get_by_test_id("btn-stop").click()
    expect(page.get_by_test_id("session-state")).to_have_text("stopped", timeout=5_000)

    # its review: charts and a CSV export
    page.get_by_test_id("link-review").click()
    chart = page.get_by_test_id("review-chart-x_m")
    expect(chart).to_be_visible(timeout=10_000)
    page.wait_for_function("() => document.querySelector('[data-testid=review-chart-x_m]')?.dataset.points > 50", timeout=10_000)
    page.screenshot(path=str(tmp_path / "review-session.png"), full_page=True)
    if os.environ.get("REHAB_SCREENSHOT_DIR"):  # refresh the screenshot committed under docs/
        shutil.copy(tmp_path / "review-session.png", Path(os.environ["REHAB_SCREENSHOT_DIR"]) / "review-session.png")
    with page.expect_download() as download:
        page.get_by_test_id("btn-export-csv").click()
    csv_path = tmp_path / "session.csv"
    download.value.save_as(csv_path)
    lines = csv_path.read_text().splitlines()
    assert lines[0].startswith("t_s [s],seq,flags,x_m [m]") and len(lines) > 100

    # a viewer, shared on this patient, reads but cannot start a session
    users = backend.login("admin").put(
        f"/api/patients/{patient_id}/assignments",
        json={"therapist_ids": [backend.user_ids["therapist"]], "viewer_ids": [backend.user_ids["viewer"]]},
    )
    assert users.status_code == 200
    page.get_by_test_id("btn-logout").click()
    expect(page.get_by_test_id("login-form")).to_be_visible(timeout=5_000)
    _log_in(page, backend.url, "viewer")
    page.goto(backend.url + f"/session/new?patient={patient_id}&device=rig-1")
    page.get_by_test_id("field-device").select_option("rig-1")
    page.get_by_test_id("btn-start-session").click()
    expect(page.get_by_test_id("form-error")).to_contain_text(re.compile("therapist|role", re.I), timeout=10_000)
    sessions = backend.client.get("/api/sessions").json()
    assert [s["state"] for s in sessions if s["patient_id"] == patient_id] == ["stopped"]
