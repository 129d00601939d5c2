"""End to end in headless Chromium: a therapist opens a patient's profile, sees "no
reference" and that no knee exoskeleton is online, then (the simulated exoskeleton
in a process of its own) records the EMG reference contraction, follows the cue to
PUSH, reads the per-muscle MVC in µV; a knee session recorded afterwards shows its
EMG in %MVC in the session summary, the EMG review and the patient's Progress page."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest

from tests.browser.test_live_session import _log_in, page  # noqa: F401  (the page fixture)

playwright = pytest.importorskip("playwright.sync_api")

pytestmark = pytest.mark.browser


def test_record_a_reference_contraction_and_review_in_percent_of_mvc(backend, device_process, page, tmp_path):  # noqa: F811
    expect = playwright.expect
    pid = backend.patient_id
    _log_in(page, backend)
    page.goto(backend.url + f"/patients/{pid}")
    expect(page.get_by_test_id("mvc-current")).to_contain_text("no reference", timeout=10_000)
    expect(page.get_by_test_id("mvc-no-device")).to_be_visible()
    page.get_by_test_id("mvc-start").click()
    expect(page.get_by_test_id("mvc-start-error")).to_contain_text("no knee exoskeleton is online", timeout=10_000)

    device_process("exo-1", kind="knee_exo", patient="swing:3.8:0.5")
    page.reload()
    expect(page.get_by_test_id("mvc-device")).to_have_value("exo-1", timeout=10_000)
    page.get_by_test_id("mvc-start").click()
    expect(page.get_by_test_id("mvc-progress")).to_be_visible(timeout=20_000)
    expect(page.get_by_test_id("mvc-cue")).to_contain_text("PUSH", timeout=15_000)
    page.locator(".mvc-card").screenshot(
        path=str(tmp_path / "emg-reference-push.png"))
    expect(page.get_by_test_id("mvc-levels")).to_be_visible(timeout=90_000)
    row = backend.client.get(f"/api/patients/{pid}/emg-references").json()[0]
    assert row["status"] == "done", row["error"]
    expect(page.get_by_test_id("mvc-current")).to_contain_text("reference recorded")
    shown = page.get_by_test_id("mvc-level-vastus_lateralis").locator("td").first.inner_text()
    assert shown == f"{row['mvc_V']['vastus_lateralis'] * 1e6:.1f}", shown
    card = page.locator(".mvc-card")
    card.scroll_into_view_if_needed()
    shot = tmp_path / "emg-reference.png"
    card.screenshot(path=str(shot))
    if os.environ.get("REHAB_SCREENSHOT_DIR"):  # refresh the screenshot committed under docs/
        shutil.copy(shot, Path(os.environ["REHAB_SCREENSHOT_DIR"]) / shot.name)

    # A knee session after it: EMG in %MVC in the summary and the review.
    r = backend.client.post("/api/sessions", json={"patient_id": pid, "device_id": "exo-1", "mode": "active-assisted"})
    assert r.status_code == 201, r.text
    session_id = r.json()["id"]
    time.sleep(3.0)
    assert backend.client.post(f"/api/sessions/{session_id}/stop").json()["state"] == "stopped"
    page.goto(backend.url + f"/sessions/{session_id}/review")
    summary = backend.client.get(f"/api/sessions/{session_id}/clinical-summary").json()
    assert summary["emg_normalisation"] == "mvc"
    cell = page.get_by_test_id("clinical-emg_vastus_lateralis_rms_pct_mvc")
    expect(cell).to_have_text(f"{summary['emg']['channels']['vastus_lateralis']['rms_pct_mvc']:.0f}", timeout=30_000)
    expect(page.get_by_test_id("clinical-emg-reference")).to_contain_text(f"#{row['id']}")
    expect(page.get_by_test_id("clinical-emg-notice")).to_have_count(0)
    expect(page.get_by_test_id("emg-review-normalisation")).to_contain_text("%MVC", timeout=30_000)
    expect(page.get_by_test_id("emg-summary-vastus_lateralis-rms-pct-mvc")).not_to_have_text("—")
    page.screenshot(path=str(tmp_path / "review-emg-pct-mvc.png"), full_page=True)

    # Over the visits: the Progress page plots that session's EMG in %MVC (the trial's own
    # session, a maximal contraction, a gap), no volts notice.
    page.goto(backend.url + f"/patients/{pid}/progress")
    emg = page.get_by_test_id("progress-emg")
    expect(emg).to_have_attribute("data-basis", "mvc", timeout=60_000)
    chart = page.get_by_test_id("progress-chart-knee_exo-emg")
    expect(chart.locator("figcaption")).to_contain_text("[%MVC]")
    progress = backend.client.get(f"/api/patients/{pid}/progress").json()
    knee = [r for r in progress if r["device_kind"] == "knee_exo"]  # the trial's session and this one
    expect(chart).to_have_attribute("data-points", str(len(knee)))  # dates aligned with the other knee charts
    assert next(r for r in knee if r["session_id"] == session_id)["metrics"]["emg_vastus_lateralis_rms_pct_mvc"] is not None
    note = page.get_by_test_id("progress-emg-reference")
    expect(note).to_contain_text("reference contraction (MVC)")
    expect(note).to_contain_text("The reference trials themselves are not plotted")
    expect(page.get_by_test_id("progress-emg-notice")).to_have_count(0)
    page.screenshot(path=str(tmp_path / "progress-emg-pct-mvc.png"), full_page=True)
