"""A therapist's day for one patient in headless Chromium, on all three devices.

For the pneumatic rig, the knee exoskeleton and the cable robot in turn: the
session is started from the New session page with its defaults, watched live,
stopped and reviewed (the clinician's summary first, equal to the API's; the
engineering details folded, and remembered when opened) and its PDF report
downloaded; then the Progress page shows the three sessions, one section per
device kind, the knee's EMG in volts with the notice that no reference exists.
"""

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

DEVICES = (("rig-1", "pneumatic"), ("exo-1", "knee_exo"), ("cable-1", "cable"))
#: The form each kind shows (a test id inside it).
FORM_OF = {"pneumatic": "field-K_ad", "knee_exo": "knee-settings", "cable": "cable-settings"}


def _run_one(page, backend, device_id: str, kind: str) -> str:
    """Start from the New session page with the defaults, watch, stop; the session's id."""
    page.goto(backend.url + f"/session/new?patient={backend.patient_id}&device={device_id}")
    expect(page.get_by_test_id(FORM_OF[kind])).to_be_visible(timeout=30_000)
    page.get_by_test_id("btn-start-session").click()
    page.locator("[data-testid=session-state], [data-testid=form-error]").first.wait_for(timeout=30_000)
    if page.get_by_test_id("form-error").count() and page.get_by_test_id("form-error").is_visible():
        raise AssertionError(f"{kind}: the session did not start: {page.get_by_test_id('form-error').inner_text()}")
    expect(page).to_have_url(re.compile(r"/session/[0-9a-f]{8}-"))
    session_id = page.url.rsplit("/", 1)[1]
    expect(page.get_by_test_id("session-state")).to_have_text("running", timeout=20_000)
    # Watched live: the first chart of the kind's layout fills.
    page.wait_for_function("() => document.querySelector('[data-testid=live-chart], [data-testid^=live-chart-]')?.dataset.samples > 100", timeout=20_000)
    page.get_by_test_id("btn-stop").click()
    expect(page.get_by_test_id("session-state")).to_have_text("stopped", timeout=10_000)
    return session_id


def _download_report(page, session_id: str, tmp_path: Path) -> None:
    with page.expect_download(timeout=60_000) as download:
        page.get_by_test_id("btn-export-pdf").click()
    path = tmp_path / f"{session_id}.pdf"
    download.value.save_as(path)
    assert download.value.suggested_filename == f"session-{session_id}.pdf"
    head = path.read_bytes()[:5]
    assert head == b"%PDF-", head
    from pypdf import PdfReader

    reader = PdfReader(path)
    assert 1 <= len(reader.pages) <= 3
    assert "Test Patient" in reader.pages[0].extract_text()


def _review(page, backend, session_id: str, kind: str) -> None:
    page.get_by_test_id("link-review").click()
    card = page.get_by_test_id("clinical-summary")
    expect(card).to_be_visible(timeout=30_000)
    expect(card).to_have_attribute("data-kind", kind)
    api = backend.client.get(f"/api/sessions/{session_id}/clinical-summary").json()
    shown = page.get_by_test_id("clinical-duration_s").inner_text()
    assert shown == f"{api['headline']['duration_s']:.1f}", (shown, api["headline"]["duration_s"])
    joint = "stroke" if kind == "pneumatic" else "knee"
    expect(page.get_by_test_id(f"clinical-rom-{joint}")).to_be_visible()
    # The clinician's charts are out; the rest stays folded until asked for.
    expect(page.get_by_test_id("review-key-charts").locator("figure").first).to_be_visible(timeout=10_000)
    expect(page.get_by_test_id("review-channel-stats")).to_have_count(0)


def _keep(page, tmp_path: Path, name: str) -> None:
    shot = tmp_path / name
    page.screenshot(path=str(shot), full_page=True)
    if os.environ.get("REHAB_SCREENSHOT_DIR"):  # refresh the screenshots committed under docs/
        shutil.copy(shot, Path(os.environ["REHAB_SCREENSHOT_DIR"]) / name)


def test_a_day_on_three_devices_then_the_patients_progress(backend, device_process, page, tmp_path):  # noqa: F811
    for device_id, kind in DEVICES:
        device_process(device_id, kind=kind)
    _log_in(page, backend)
    sessions = {}
    for device_id, kind in DEVICES:
        sessions[kind] = _run_one(page, backend, device_id, kind)
        _review(page, backend, sessions[kind], kind)
        _download_report(page, sessions[kind], tmp_path)
        if kind == "knee_exo":
            _keep(page, tmp_path, "review-clinical-knee.png")
        if kind == "pneumatic":
            # Engineers open the details; the page remembers it on the next review.
            page.get_by_test_id("review-engineering-toggle").click()
            expect(page.get_by_test_id("review-channel-stats")).to_be_visible(timeout=10_000)
            page.reload()
            expect(page.get_by_test_id("review-channel-stats")).to_be_visible(timeout=30_000)
            page.get_by_test_id("review-engineering-toggle").click()  # folded again for the others
            expect(page.get_by_test_id("review-channel-stats")).to_have_count(0)

    page.goto(backend.url + f"/patients/{backend.patient_id}")
    page.get_by_test_id("btn-progress-for-patient").click()
    for _device_id, kind in DEVICES:
        section = page.get_by_test_id(f"progress-{kind}")
        expect(section).to_have_attribute("data-sessions", "1", timeout=30_000)
        expect(section.locator(f"[data-session-id='{sessions[kind]}']")).to_be_visible()
        expect(section.locator("figure").first).to_have_attribute("data-points", "1")
    # No reference contraction for this patient: the knee's EMG in volts, and why.
    expect(page.get_by_test_id("progress-emg")).to_have_attribute("data-basis", "volts")
    expect(page.get_by_test_id("progress-chart-knee_exo-emg").locator("figcaption")).to_contain_text("[µV]")
    expect(page.get_by_test_id("progress-emg-notice")).to_contain_text("No MVC reference recorded: EMG in volts.")
    _keep(page, tmp_path, "progress.png")
    rows = backend.client.get(f"/api/patients/{backend.patient_id}/progress").json()
    assert sorted(r["device_kind"] for r in rows) == sorted(k for _d, k in DEVICES)
