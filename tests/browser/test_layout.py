"""The layout at the widths a clinic's screens have: nothing runs off the page or under
the top bar, and the pages use a wide screen's width: the New session form; the
live page of a session on the simulated rig, its review once it ended, the patient's
Progress page and the identification page.

``REHAB_LAYOUT_SCREENSHOTS=DIR`` keeps the New session, live and review pages at each
width in DIR (the ones in ``docs/`` were made so).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from tests.browser.test_live_session import CHROMIUM, CHROMIUM_ARGS, playwright  # noqa: F401
from tests.conftest import PASSWORD

pytestmark = pytest.mark.browser
expect = playwright.expect

WIDTHS_PX = (1024, 1280, 1440, 1920)
#: From this width on the New session form is laid out in two columns (records.css).
TWO_COLUMNS_FROM_PX = 1280
#: From this width on the live chart shares its row with the counters (layout.css `.grid-2`),
#: and the review's summary its row with the events (records.css `.grid-2-even`).
SIDE_BY_SIDE_FROM_PX = 1280
#: "Uses the width": the share of the page's content width a wide page's main figure spans.
WIDE_SHARE = 0.9
#: The live chart beside the counters (3 of 4 parts, the counters at least their content): 0.64 of the
#: content at 1280 px, 0.71 at 1920 px.
LIVE_CHART_SHARE = 0.6

# Hit-test the centre of an element: is what the user would click the element itself?
_UNCOVERED = """el => {
  const r = el.getBoundingClientRect();
  const hit = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
  return r.right <= window.innerWidth && r.left >= 0 && hit !== null && el.contains(hit);
}"""
_OVERFLOW_PX = "document.documentElement.scrollWidth - window.innerWidth"
# The page's content box: main.page less its padding (its max-width caps it on the widest screens).
_CONTENT_PX = "document.querySelector('main.page').clientWidth - 2 * parseFloat(getComputedStyle(document.querySelector('main.page')).paddingLeft)"
# The horizontal extent of the elements a selector matches, together: [left, right] in px.
_EXTENT = """sel => {
  const boxes = [...document.querySelectorAll(sel)].map(el => el.getBoundingClientRect()).filter(r => r.width > 0);
  return boxes.length ? [Math.min(...boxes.map(r => r.left)), Math.max(...boxes.map(r => r.right))] : null;
}"""


def _log_in(page, url: str, username: str) -> None:
    page.goto(url + "/login")
    page.get_by_test_id("login-username").fill(username)
    page.get_by_test_id("login-password").fill(PASSWORD)
    page.get_by_test_id("login-submit").click()
    expect(page.get_by_test_id("user-menu")).to_be_visible(timeout=10_000)


def _check_top_bar(page, where: str) -> None:
    overflow = page.evaluate(_OVERFLOW_PX)
    assert overflow <= 0, f"{where}: the page is {overflow} px wider than the window"
    for test_id in ("btn-logout", "nav-patients", "nav-design", "server-status"):
        assert page.get_by_test_id(test_id).evaluate(_UNCOVERED), f"{where}: {test_id} is covered or off the window"


def test_no_page_overflows_and_the_top_bar_stays_clickable(backend):
    if not Path(CHROMIUM).exists():
        pytest.skip("chromium is not installed")
    pid = backend.patient_id
    pages = {
        "devices": ("/", "Devices"),
        "patients": ("/patients", "Patients"),
        "profile": (f"/patients/{pid}", "Test Patient"),
        "new-session": (f"/session/new?patient={pid}", "New session"),
        "design": ("/assist/design", "Assistance design"),
    }
    shots = os.environ.get("REHAB_LAYOUT_SCREENSHOTS")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            for width in WIDTHS_PX:
                # The admin has the most links in the top bar; the therapist starts sessions.
                for username in ("admin", "therapist"):
                    context = browser.new_context(viewport={"width": width, "height": 900})
                    page = context.new_page()
                    _log_in(page, backend.url, username)
                    for name, (path, heading) in pages.items():
                        page.goto(backend.url + path)
                        expect(page.locator("h1").first).to_contain_text(heading, timeout=10_000)
                        _check_top_bar(page, f"{username} on {name} at {width} px")
                    if username == "therapist":
                        page.goto(backend.url + pages["new-session"][0])
                        _check_new_session_form(page, width)
                        if shots:
                            page.screenshot(path=str(Path(shots) / f"layout-new-session-{width}.png"))
                    context.close()
        finally:
            browser.close()


def _content_px(page) -> float:
    return page.evaluate(_CONTENT_PX)


def _spans(page, selector: str, share: float, where: str) -> None:
    """The elements of ``selector`` together span at least ``share`` of the content width."""
    extent = page.evaluate(_EXTENT, selector)
    assert extent is not None, f"{where}: nothing matches {selector}"
    content = _content_px(page)
    assert extent[1] - extent[0] >= share * content, (
        f"{where}: {selector} spans {extent[1] - extent[0]:.0f} of {content:.0f} px")


def _beside(page, left: str, right: str, where: str) -> None:
    """``right`` starts to the right of ``left``'s end, and the two overlap vertically (one row)."""
    a = page.locator(left).first.bounding_box()
    b = page.locator(right).first.bounding_box()
    one_row = b["y"] < a["y"] + a["height"] and a["y"] < b["y"] + b["height"]
    assert b["x"] >= a["x"] + a["width"] and one_row, f"{where}: {right} is not beside {left}: {a} {b}"


def _below(page, upper: str, lower: str, where: str) -> None:
    a = page.locator(upper).first.bounding_box()
    b = page.locator(lower).first.bounding_box()
    assert b["y"] >= a["y"] + a["height"], f"{where}: {lower} is not below {upper}: {a} {b}"


def _shot(page, shots: str | None, name: str) -> None:
    if shots:
        page.screenshot(path=str(Path(shots) / name), full_page=True)


def test_session_pages_use_the_width(backend, device_process):
    """One session on the simulated rig for every width: its live page, then (stopped) its
    review; then the patient's Progress and identification pages."""
    if not Path(CHROMIUM).exists():
        pytest.skip("chromium is not installed")
    pid = backend.patient_id
    shots = os.environ.get("REHAB_LAYOUT_SCREENSHOTS")
    device_process("rig-1")  # its own process: an in-process node shares the GIL with Playwright
    r = backend.client.post(
        "/api/sessions",
        json={
            "patient_id": pid,
            "device_id": "rig-1",
            "mode": "active-assisted",
            "gains": {"K_ad_N_per_m": 15000, "C_ad_N_s_per_m": 15, "M_ad_kg": 0},
            "trajectory": {"kind": "sine", "amplitude_m": 0.03, "frequency_hz": 0.5},
        },
    )
    assert r.status_code == 201, r.text
    session_id = r.json()["id"]
    started = time.monotonic()
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            context = browser.new_context(viewport={"width": WIDTHS_PX[0], "height": 900})
            page = context.new_page()
            _log_in(page, backend.url, "therapist")
            try:
                for width in WIDTHS_PX:
                    page.set_viewport_size({"width": width, "height": 900})
                    page.goto(backend.url + f"/session/{session_id}")
                    _check_live(page, width)
                    _shot(page, shots, f"layout-live-{width}.png")
            finally:
                stopped = backend.client.post(f"/api/sessions/{session_id}/stop")
            assert stopped.json().get("state") == "stopped", (
                f"the session ended by itself after {time.monotonic() - started:.0f} s: {stopped.json()}")
            for width in WIDTHS_PX:
                page.set_viewport_size({"width": width, "height": 900})
                page.goto(backend.url + f"/sessions/{session_id}/review")
                _check_review(page, width)
                _shot(page, shots, f"layout-review-{width}.png")
                page.goto(backend.url + f"/patients/{pid}/progress")
                _check_progress(page, width)
                page.goto(backend.url + f"/patients/{pid}/identification")
                _check_identification(page, width)
            context.close()
        finally:
            browser.close()


def _check_live(page, width: int) -> None:
    """The live page: the chart fills its card, beside the counters on a wide screen."""
    where = f"live at {width} px"
    expect(page.get_by_test_id("session-state")).to_have_text("running", timeout=10_000)
    page.wait_for_function("() => document.querySelector('[data-testid=live-chart]')?.dataset.samples > 50", timeout=20_000)
    expect(page.get_by_test_id("live-gains-form")).to_be_visible(timeout=20_000)
    # The stability map drawn: the page's final height and the screenshot's content.
    expect(page.get_by_test_id("stability-map")).to_be_visible(timeout=30_000)
    expect(page.get_by_test_id("stability-worst-margin")).to_be_visible(timeout=30_000)
    _check_top_bar(page, where)
    chart = "[data-testid=live-chart] canvas"
    _spans(page, ".grid-2 > .card", WIDE_SHARE, where)  # the telemetry row: chart and counters
    _spans(page, "[data-testid=stability-map]", WIDE_SHARE, where)
    if width >= SIDE_BY_SIDE_FROM_PX:
        _spans(page, chart, LIVE_CHART_SHARE, where)
        _beside(page, ".grid-2 > .card:nth-child(1)", ".grid-2 > .card:nth-child(2)", where)
    else:
        _spans(page, chart, WIDE_SHARE - 0.05, where)
        _below(page, "[data-testid=live-chart]", "[data-testid=counters]", where)


def _check_review(page, width: int) -> None:
    """The review: the key charts span the page, summary and events side by side on a wide screen."""
    where = f"review at {width} px"
    expect(page.get_by_test_id("clinical-summary")).to_be_visible(timeout=60_000)
    figures = page.get_by_test_id("review-key-charts").locator("figure")
    expect(figures.first).to_be_visible(timeout=30_000)
    for i in range(figures.count()):  # drawn with their data: the screenshot shows them
        expect(figures.nth(i)).not_to_have_attribute("data-points", "0", timeout=30_000)
    _check_top_bar(page, where)
    _spans(page, "[data-testid=review-key-charts] figure canvas", WIDE_SHARE, where)
    _spans(page, "[data-testid=clinical-summary]", 0.4, where)
    if width >= SIDE_BY_SIDE_FROM_PX:
        _beside(page, ".grid-2-even > :nth-child(1)", ".grid-2-even > :nth-child(2)", where)


def _check_progress(page, width: int) -> None:
    """Progress: the rig's charts share the width, several in a row on a wide screen."""
    where = f"progress at {width} px"
    section = page.get_by_test_id("progress-pneumatic")
    expect(section).to_have_attribute("data-sessions", "1", timeout=60_000)
    expect(section.locator("figure canvas").first).to_be_visible(timeout=30_000)
    _check_top_bar(page, where)
    _spans(page, "[data-testid=progress-pneumatic] .progress-charts figure canvas", WIDE_SHARE, where)
    if width >= SIDE_BY_SIDE_FROM_PX:
        _beside(page, "[data-testid=progress-pneumatic] figure:nth-child(1)", "[data-testid=progress-pneumatic] figure:nth-child(2)", where)


def _check_identification(page, width: int) -> None:
    """Identification: its cards span the page, the two run forms side by side, in halves, on a wide screen."""
    where = f"identification at {width} px"
    expect(page.get_by_test_id("ident-page")).to_be_visible(timeout=30_000)
    expect(page.get_by_test_id("device-run-card")).to_be_visible(timeout=30_000)
    _check_top_bar(page, where)
    _spans(page, "[data-testid=ident-page] > .card", WIDE_SHARE, where)
    _spans(page, ".ident-grid > .card", WIDE_SHARE, where)
    if width >= SIDE_BY_SIDE_FROM_PX:
        _beside(page, ".ident-grid > .card:nth-child(1)", ".ident-grid > .card:nth-child(2)", where)
        # Halves: the upload card is not squeezed (its file picker was cut off beside a 3:1 split).
        _spans(page, ".ident-grid > .card:nth-child(2)", 0.45, where)


def _check_new_session_form(page, width: int) -> None:
    """On the New session page (open): a wide screen gets two columns, the map on the right."""
    expect(page.get_by_test_id("stability-map")).to_be_visible(timeout=30_000)  # drawn: its size is final
    expect(page.get_by_test_id("stability-worst-margin")).to_be_visible(timeout=30_000)
    form = page.get_by_test_id("session-form").bounding_box()
    content = page.locator("main.page").evaluate("el => el.clientWidth - parseFloat(getComputedStyle(el).paddingLeft) * 2")
    device = page.get_by_test_id("field-device").bounding_box()
    panel = page.get_by_test_id("stability-panel").bounding_box()
    if width >= TWO_COLUMNS_FROM_PX:
        assert form["width"] >= 0.85 * content, f"{width} px: the form is {form['width']:.0f} of {content:.0f} px wide"
        assert panel["x"] > device["x"] + device["width"], f"{width} px: the stability map is not beside the fields"
    else:
        assert panel["y"] > device["y"], f"{width} px: one column, the map below the device"
    assert panel["x"] + panel["width"] <= form["x"] + form["width"] + 1, f"{width} px: the map runs out of the form"
