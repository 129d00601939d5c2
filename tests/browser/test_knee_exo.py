"""End to end in headless Chromium on the simulated knee exoskeleton (seed 000):
start a fuzzy OFAC session from the form, watch the knee and the EMG live,
stop, review the EMG; and the design page draws its Bode plots."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.browser.test_live_session import CHROMIUM, CHROMIUM_ARGS, _log_in
from tests.conftest import ROOT

playwright = pytest.importorskip("playwright.sync_api")
expect = playwright.expect

pytestmark = pytest.mark.browser


@pytest.fixture
def page():
    if not Path(CHROMIUM).exists():
        pytest.fail("Debian's chromium is missing: `make test` installs it (apt-get install chromium)")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        context = browser.new_context(viewport={"width": 1400, "height": 900})
        yield context.new_page()
        context.close()
        browser.close()


@pytest.fixture
def exo_device(backend):
    """The simulated exoskeleton ``exo-1`` as a device node in a process of its own.

    Not the in-process ``start_device`` fixture: a device node in the test's
    process shares the GIL with Playwright's client, whose event dispatch
    while a page loads held the node's thread past its 30 ms watchdog in most
    runs (the session faulted within 0.1-0.5 s of the page opening; with the
    node in its own process, or without a page, it never did).
    """
    proc = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "device", "--kind", "knee_exo", "--id", "exo-1", "--site", backend.site,
         "--connect", backend.zenoh_endpoint, "--patient", "swing:3.8:0.5"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
    )
    try:
        backend.wait_device("exo-1", timeout_s=30.0)
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


def _samples(page, test_id: str) -> int:
    return int(page.get_by_test_id(test_id).get_attribute("data-samples") or 0)


def _wait_samples(page, test_id: str, above: int, timeout_ms: int = 15_000) -> None:
    page.wait_for_function(
        f"() => (document.querySelector('[data-testid=\"{test_id}\"]')?.dataset.samples ?? 0) > {above}", timeout=timeout_ms
    )


def _keep(shot: Path) -> None:
    if os.environ.get("REHAB_SCREENSHOT_DIR"):  # refresh the screenshot committed under docs/
        shutil.copy(shot, Path(os.environ["REHAB_SCREENSHOT_DIR"]) / shot.name)


def test_knee_session_live_with_emg_then_review(backend, exo_device, page, tmp_path):
    _log_in(page, backend)
    page.goto(backend.url + f"/session/new?patient={backend.patient_id}&device=exo-1")
    # a knee exoskeleton: its own settings instead of the pneumatic gains
    expect(page.get_by_test_id("knee-settings")).to_be_visible(timeout=10_000)
    expect(page.get_by_test_id("field-K_ad")).to_have_count(0)
    expect(page.get_by_test_id("field-w_f")).to_have_value("10")
    page.get_by_test_id("field-delta").fill("0.3")
    page.get_by_test_id("btn-start-session").click()

    state = page.get_by_test_id("session-state")
    page.locator("[data-testid=session-state], [data-testid=form-error]").first.wait_for(timeout=30_000)
    if page.get_by_test_id("form-error").count():
        raise AssertionError(f"the session did not start: {page.get_by_test_id('form-error').inner_text()}")
    expect(page).to_have_url(re.compile(r"/session/[0-9a-f]{8}-"))
    session_id = page.url.rsplit("/", 1)[1]
    try:
        expect(state).to_have_text("running", timeout=20_000)
    except AssertionError:
        raise AssertionError(f"session not running: {backend.client.get(f'/api/sessions/{session_id}').json()}") from None
    expect(page.get_by_test_id("live-charts")).to_have_attribute("data-kind", "knee_exo")
    _wait_samples(page, "live-chart-knee", 50)
    for chart in ("live-chart-torque", "live-chart-gains", "live-chart-frequency"):
        expect(page.get_by_test_id(chart)).to_be_visible()
    _wait_samples(page, "live-emg-rectus_femoris", 100)
    knee_before = _samples(page, "live-chart-knee")
    emg_before = {ch: _samples(page, f"live-emg-{ch}") for ch in ("rectus_femoris", "vastus_medialis", "vastus_lateralis")}
    page.wait_for_timeout(2500)
    assert _samples(page, "live-chart-knee") > knee_before + 100  # 125 samples a second for a viewer
    for ch, before in emg_before.items():
        assert _samples(page, f"live-emg-{ch}") > before + 150, ch  # 125 displayed samples a second
    expect(page.get_by_test_id("emg-gaps")).to_have_text("no gaps")
    # the fuzzy schedule's band, once the frequency estimate has settled (the patient swings at 3.8 rad/s)
    expect(page.get_by_test_id("assist-bands")).to_be_visible()
    expect(page.get_by_test_id("assist-band")).not_to_have_text("—", timeout=10_000)
    shot = tmp_path / "knee-session.png"
    page.screenshot(path=str(shot), full_page=True)
    _keep(shot)

    live = backend.client.get(f"/api/sessions/{session_id}").json()
    assert live["state"] == "running", f"the session ended by itself: {live['stop_reason']}"
    page.get_by_test_id("btn-stop").click()
    expect(state).to_have_text("stopped", timeout=10_000)
    page.get_by_test_id("link-review").click()
    summary = page.get_by_test_id("emg-summary")
    expect(summary).to_be_visible(timeout=30_000)
    for ch in ("rectus_femoris", "vastus_medialis", "vastus_lateralis"):
        row = page.get_by_test_id(f"emg-summary-{ch}")
        expect(row).to_be_visible()
        # peak envelope, RMS and mean envelope in mV: positive numbers
        cells = row.locator("td").all_inner_texts()
        assert all(float(c.split(" / ")[0]) > 0 for c in cells[:3]), cells
    page.wait_for_function(
        "() => document.querySelector('[data-testid=\"review-emg-vastus_medialis\"]')?.dataset.points > 100", timeout=30_000
    )
    expect(page.get_by_test_id("emg-review-gaps")).to_have_text("No gaps.")

    # an unassisted session of the same patient (alpha = 1, beta = 0: the exoskeleton follows),
    # then Table 3's comparison on the first one's review
    r = backend.client.post("/api/sessions", json={"patient_id": backend.patient_id, "device_id": "exo-1",
                                                   "mode": "active-resistive", "assist": {"alpha": 1.0, "beta_s": 0.0}})
    assert r.status_code == 201, r.text
    time.sleep(4.0)
    assert backend.client.post(f"/api/sessions/{r.json()['id']}/stop").json()["state"] == "stopped"
    page.reload()
    choose = page.get_by_test_id("emg-compare-with")
    expect(choose.locator("option")).to_have_count(2, timeout=10_000)
    choose.select_option(index=1)
    table = page.get_by_test_id("emg-compare-table")
    expect(table).to_be_visible(timeout=30_000)
    expect(table.locator("tbody tr")).to_have_count(15)  # 3 muscles x (max, min, RMS, peak and mean envelope)
    expect(table).to_contain_text("vastus lateralis")
    expect(table.locator("tbody tr").nth(2).locator("td").nth(3)).to_have_text(re.compile(r"^−?\d+\.\d %$"))
    page.evaluate("document.querySelector('[data-testid=emg-compare-table]').scrollIntoView({block: 'end'})")
    shot = tmp_path / "knee-review.png"
    page.screenshot(path=str(shot))
    _keep(shot)


def test_design_page_draws_bode_plots_and_the_bands(backend, page, tmp_path):
    _log_in(page, backend)
    page.goto(backend.url + "/patients")
    page.get_by_test_id("nav-design").click()
    expect(page).to_have_url(backend.url + "/assist/design")
    for chart in ("design-bode-magnitude", "design-bode-phase", "design-assistance"):
        page.wait_for_function(f"() => document.querySelector('[data-testid=\"{chart}\"]')?.dataset.points > 300", timeout=30_000)
    bands = page.get_by_test_id("design-bands")
    for name in ("slow", "normal", "fast", "ofac"):
        expect(bands.get_by_test_id(f"design-band-{name}")).to_be_visible()
    # Table 2: the slow rule near the paper's alpha = 1.0031 (digest 000.3)
    slow_alpha = float(page.get_by_test_id("design-band-slow").locator("td").nth(1).inner_text())
    assert abs(slow_alpha - 1.0031) < 1e-3
    fuzzy = float(page.get_by_test_id("design-ratio-fuzzy").inner_text().rstrip(" %"))
    ofac = float(page.get_by_test_id("design-ratio-ofac").inner_text().rstrip(" %"))
    assert fuzzy >= ofac > 0  # Fig. 11
    shot = tmp_path / "knee-design.png"
    page.screenshot(path=str(shot), full_page=True)
    _keep(shot)

    # an undamped limb has no feasible gains: the server's message, as is
    page.get_by_test_id("design-B_h").fill("0")
    page.get_by_test_id("btn-design").click()
    error = page.get_by_test_id("design-error")
    expect(error).to_contain_text("no gains satisfy", timeout=20_000)
    expect(error).to_contain_text("no damping")
