"""The layout at the widths a clinic's screens have: nothing runs off the page or under
the top bar, and the New session form uses a wide screen's width.

``REHAB_LAYOUT_SCREENSHOTS=DIR`` keeps the New session page at each width in DIR
(the ones in ``docs/`` were made so).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.browser.test_live_session import CHROMIUM, CHROMIUM_ARGS, playwright  # noqa: F401
from tests.conftest import PASSWORD

pytestmark = pytest.mark.browser
expect = playwright.expect

WIDTHS_PX = (1024, 1280, 1440, 1920)
#: From this width on the New session form is laid out in two columns (records.css).
TWO_COLUMNS_FROM_PX = 1280

# Hit-test the centre of an element: is what the user would click the element itself?
_UNCOVERED = """el => {
  const r = el.getBoundingClientRect();
  const hit = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
  return r.right <= window.innerWidth && r.left >= 0 && hit !== null && el.contains(hit);
}"""
_OVERFLOW_PX = "document.documentElement.scrollWidth - window.innerWidth"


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
