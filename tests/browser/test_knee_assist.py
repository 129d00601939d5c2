"""End to end in headless Chromium on the simulated knee exoskeleton (seed 000): the
New session form shows where the designed gains lie in each band's feasible set of
eq. 36, and on the live page the therapist raises and lowers the assistance: a level
inside the set is applied and shown, one outside is refused with the nearest setting
inside, which is then applied.

No timing assertions: every wait is on a condition, with generous time-outs (a busy
2-core machine runs the backend, the device node, the compute pool and Chromium).
"""

from __future__ import annotations

import re

import pytest

from tests.browser.test_knee_exo import _keep, exo_device, page  # noqa: F401  (fixtures)
from tests.browser.test_live_session import _log_in

playwright = pytest.importorskip("playwright.sync_api")
expect = playwright.expect

pytestmark = pytest.mark.browser

WAIT_MS = 60_000


def _session(backend, session_id: str) -> dict:
    return backend.client.get(f"/api/sessions/{session_id}").json()


def test_knee_assistance_inside_its_feasible_set_live(backend, exo_device, page, tmp_path):  # noqa: F811
    _log_in(page, backend)
    page.goto(backend.url + f"/session/new?patient={backend.patient_id}&device=exo-1")
    settings = page.get_by_test_id("knee-settings")
    expect(settings).to_be_visible(timeout=WAIT_MS)
    # clinical labels with one line each, the frequency also as movement speed
    expect(settings).to_contain_text("Assistance speed range w_f")
    expect(settings).to_contain_text("The fastest knee movement the help is designed for")
    expect(settings).to_contain_text(re.compile(r"cycles per second \(one bend every 0\.6 s\)"))
    expect(settings).to_contain_text("Comfort bound δ")
    # the design for this device's knee: its band's feasible set with the designed point
    preview = page.get_by_test_id("new-feasible-set")
    expect(preview).to_be_visible(timeout=WAIT_MS)
    band = preview.locator("[data-testid^=feasible-set-]").first
    expect(band).to_have_attribute("data-vertices", re.compile(r"^\d{2,}$"))
    expect(band.locator("polygon.fs-region")).to_have_count(1)
    expect(band.locator("circle.fs-designed")).to_have_count(1)
    # the numbers are behind the engineering disclosure, closed at first
    expect(page.get_by_test_id("feasible-set-details")).to_have_count(0)
    page.get_by_test_id("knee-design-details-toggle").click()
    expect(page.get_by_test_id("feasible-set-details")).to_be_visible()
    shot = tmp_path / "knee-assist-new.png"
    page.get_by_test_id("knee-settings").screenshot(path=str(shot))
    _keep(shot)

    page.get_by_test_id("btn-start-session").click()
    page.locator("[data-testid=session-state], [data-testid=form-error]").first.wait_for(timeout=WAIT_MS)
    if page.get_by_test_id("form-error").count():
        raise AssertionError(f"the session did not start: {page.get_by_test_id('form-error').inner_text()}")
    expect(page).to_have_url(re.compile(r"/session/[0-9a-f]{8}-"), timeout=WAIT_MS)
    session_id = page.url.rsplit("/", 1)[1]
    try:
        expect(page.get_by_test_id("session-state")).to_have_text("running", timeout=WAIT_MS)
    except AssertionError:
        raise AssertionError(f"session not running: {_session(backend, session_id)}") from None

    now = page.get_by_test_id("assist-level-now")
    expect(now).to_contain_text("100 %", timeout=WAIT_MS)
    live_band = page.get_by_test_id("live-feasible-set").locator("[data-testid^=feasible-set-]").first
    expect(live_band).to_be_visible(timeout=WAIT_MS)
    designed_alpha = float(live_band.get_attribute("data-current-alpha"))
    expect(page.get_by_test_id("assist-level-max")).to_contain_text("100 %", timeout=WAIT_MS)

    # inside the set: applied and shown, the gains in use move towards "no help"
    page.get_by_test_id("live-assist-level").fill("60")
    page.get_by_test_id("btn-apply-assist").click()
    expect(page.get_by_test_id("assist-applied")).to_contain_text("assistance 60 %", timeout=WAIT_MS)
    expect(now).to_contain_text("60 %", timeout=WAIT_MS)
    expect(live_band.locator("polygon.fs-current")).to_have_count(1, timeout=WAIT_MS)
    scaled_alpha = float(live_band.get_attribute("data-current-alpha"))
    assert scaled_alpha == pytest.approx(1 + 0.6 * (designed_alpha - 1), rel=1e-9)
    assert _session(backend, session_id)["assist"]["assist_scale"] == 0.6

    # outside the set: refused, the nearest setting inside shown, nothing changed
    page.get_by_test_id("live-assist-level").fill("150")
    page.get_by_test_id("btn-apply-assist").click()
    error = page.get_by_test_id("assist-error")
    expect(error).to_be_visible(timeout=WAIT_MS)
    expect(error).to_contain_text("Assistance refused (422)")
    expect(page.get_by_test_id("assist-nearest")).to_contain_text("assistance 100 %, δ 0.30")
    expect(now).to_contain_text("60 %")
    assert _session(backend, session_id)["assist"]["assist_scale"] == 0.6
    shot = tmp_path / "knee-assist-live.png"
    page.get_by_test_id("live-assist-form").locator("xpath=..").screenshot(path=str(shot))
    _keep(shot)

    # the nearest setting, taken over and applied
    page.get_by_test_id("btn-assist-use-nearest").click()
    expect(page.get_by_test_id("live-assist-level")).to_have_value("100")
    page.get_by_test_id("btn-apply-assist").click()
    expect(page.get_by_test_id("assist-applied")).to_contain_text("assistance 100 %", timeout=WAIT_MS)
    expect(now).to_contain_text("100 %", timeout=WAIT_MS)
    expect(live_band.locator("polygon.fs-current")).to_have_count(0, timeout=WAIT_MS)  # back on the designed point

    live = _session(backend, session_id)
    assert live["state"] == "running", f"the session ended by itself: {live['stop_reason']}"
    assert live["assist"]["assist_scale"] == 1.0
    page.get_by_test_id("btn-stop").click()
    expect(page.get_by_test_id("session-state")).to_have_text("stopped", timeout=WAIT_MS)
    events = backend.client.get(f"/api/sessions/{session_id}/recording/events").json()
    assert [e["detail"]["assist_scale"] for e in events if e["kind"] == "gain_change"] == [0.6, 1.0]


def test_design_page_draws_each_bands_feasible_set(backend, page, tmp_path):  # noqa: F811
    """The assistance design page draws, as the New session page does, each band's feasible
    set of eq. 36 with its one designed point and the schedule's path across it."""
    _log_in(page, backend)
    page.goto(backend.url + "/assist/design")
    drawn = page.get_by_test_id("design-feasible-set")
    expect(drawn).to_be_visible(timeout=WAIT_MS)
    bands = page.get_by_test_id("design-bands").locator("tbody tr[data-testid^=design-band-]:not([data-testid=design-band-ofac])")
    n = bands.count()
    assert n >= 2, f"the fuzzy schedule has {n} band(s)"
    plots = drawn.locator("figure[data-testid^=feasible-set-]")
    expect(plots).to_have_count(n)
    for i in range(n):
        band = bands.nth(i).get_attribute("data-testid").removeprefix("design-band-")
        plot = drawn.get_by_test_id(f"feasible-set-{band}")
        expect(plot).to_have_attribute("data-vertices", re.compile(r"^\d{2,}$"))
        expect(plot.locator("polygon.fs-region")).to_have_count(1)
        expect(plot.locator("circle.fs-designed")).to_have_count(1)  # one designed point per band
        expect(plot.locator("polyline.fs-path")).to_have_count(1)
        expect(plot.locator("polygon.fs-current")).to_have_count(0)  # nothing runs: no "in use" marker
    expect(drawn).to_contain_text("the schedule as the movement speeds up")
    # the numbers behind the engineering disclosure: the same bands, the table's gains
    expect(page.get_by_test_id("feasible-set-details")).to_have_count(0)
    page.get_by_test_id("design-feasible-details-toggle").click()
    details = page.get_by_test_id("feasible-set-details")
    expect(details).to_be_visible()
    expect(details.locator("tbody tr")).to_have_count(n)
    first = bands.first.get_attribute("data-testid").removeprefix("design-band-")
    alpha = bands.first.locator("td").nth(1).inner_text()
    expect(page.get_by_test_id(f"feasible-set-row-{first}").locator("td").nth(2)).to_have_text(alpha)
    shot = tmp_path / "knee-design-feasible-set.png"
    page.get_by_test_id("design-feasible-set").screenshot(path=str(shot))
