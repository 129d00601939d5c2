"""End to end in headless Chromium: a therapist identifies the patient's leg on the pneumatic rig
(seed 003 over Zenoh, the simulated rig a process of its own) from the identification page.

Only the rig is offered (not the knee exoskeleton). Configurations 2 and 3, 5 s each: the step list
says what to set the leg to and advances (exciting), the live force and displacement are drawn, the
fit quality of configuration 2 arrives while configuration 3 runs, then the pooled result shows the
nine joint parameters, the quality per configuration and links to the two sessions; the run is in the
history as a rig identification. A second run (configuration 1, 5 s) stopped during its excitation
fails with who stopped it and where, its session listed; that session's review says what it ran with
(configuration, force gain kp, excitation) in place of the admittance gains.
"""

from __future__ import annotations

import os
import re
import shutil
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from tests.browser.test_live_session import _log_in, page  # noqa: F401  (the page fixture)
from tests.conftest import Backend

playwright = pytest.importorskip("playwright.sync_api")

pytestmark = pytest.mark.browser

PARAMETERS = ("K1", "K2", "K3", "C1", "C2", "C3", "J1", "J2", "J3")


@pytest.fixture
def backend():
    """A backend (its children run one BLAS thread each, as every process: hardware/__init__.py)."""
    b = Backend(f"t{uuid.uuid4().hex[:10]}")
    yield b
    b.close()


def _choose(page, configurations: set[str], duration_s: str) -> None:
    for label in ("1", "2", "3", "4"):
        box = page.get_by_test_id(f"device-config-check-{label}")
        box.set_checked(label in configurations)
    page.get_by_test_id("device-run-duration").fill(duration_s)


def test_identify_the_leg_on_the_rig_step_by_step_then_stop_a_run(backend, device_process, page, tmp_path):  # noqa: F811
    expect = playwright.expect
    pid = backend.patient_id
    with ThreadPoolExecutor(2) as starting:  # at once: each process takes seconds to come online
        list(starting.map(lambda d: device_process(d[0], kind=d[1]), (("rig-1", "pneumatic"), ("exo-1", "knee_exo"))))
    _log_in(page, backend)
    page.goto(backend.url + f"/patients/{pid}/identification")

    # Only the pneumatic rig that offers identification is offered.
    rig = page.get_by_test_id("device-run-device")
    expect(rig).to_have_value("rig-1", timeout=30_000)
    options = rig.locator("option").all_inner_texts()
    assert len(options) == 1 and options[0].startswith("rig-1") and not any("exo" in o for o in options), options
    # Table 1's angles next to each configuration.
    expect(page.get_by_test_id("device-config-2")).to_contain_text("θ1 = 90°, θ2 = 50°, θ3 = −90°")

    # -- configurations 2 and 3, 5 s each ----------------------------------------------------------
    _choose(page, {"2", "3"}, "5")
    # An unstable force-loop gain is refused before anything moves, the message shown whole, the form kept.
    page.get_by_test_id("device-run-form-details-toggle").click()
    page.get_by_test_id("device-run-gain").fill("40")
    page.get_by_test_id("btn-start-device-run").click()
    error = page.get_by_test_id("device-run-error")
    expect(error).to_contain_text("stable region", timeout=60_000)
    expect(error).to_contain_text("Nearest stable gain")
    expect(page.get_by_test_id("device-run-duration")).to_have_value("5")
    assert page.get_by_test_id("device-config-check-2").is_checked() and not page.get_by_test_id("device-config-check-1").is_checked()
    assert backend.client.get(f"/api/patients/{pid}/identifications").json() == []
    page.get_by_test_id("device-run-gain").fill("10")
    page.get_by_test_id("btn-start-device-run").click()
    first = page.get_by_test_id("device-step-0")
    expect(first).to_have_attribute("data-configuration", "2", timeout=60_000)
    expect(page.get_by_test_id("device-step-1")).to_have_attribute("data-configuration", "3")
    expect(first).to_have_attribute("data-state", "exciting", timeout=90_000)
    expect(first).to_have_attribute("aria-current", "step")
    expect(page.get_by_test_id("device-set-leg")).to_contain_text("Set the leg to θ1 = 90°, θ2 = 50°, θ3 = −90°")
    expect(page.get_by_test_id("device-step-state-0")).to_contain_text("exciting")
    expect(page.get_by_test_id("device-run-percent")).to_contain_text("% of the run")
    page.wait_for_function(
        "() => Number(document.querySelector('[data-testid=device-live-chart]')?.dataset.points) > 10", timeout=60_000)
    expect(page.get_by_test_id("device-live-chart").locator("canvas")).to_be_visible()
    page.screenshot(path=str(tmp_path / "identification-device-run-exciting.png"))

    # Configuration 2's fit quality arrives while configuration 3 is set up or excited.
    expect(page.get_by_test_id("device-step-fit-0")).to_have_text(re.compile(r"^\d+\.\d$"), timeout=120_000)
    expect(page.get_by_test_id("device-step-0")).to_have_attribute("data-state", "done")
    expect(page.get_by_test_id("device-run-suggestion")).to_contain_text("The fit suggests configuration")
    page.screenshot(path=str(tmp_path / "identification-device-run-fitted.png"))

    # -- the pooled result --------------------------------------------------------------------------
    result = page.get_by_test_id("ident-result")
    expect(result).to_be_visible(timeout=120_000)
    row = backend.client.get(f"/api/patients/{pid}/identifications").json()[0]
    assert row["status"] == "done" and row["source"] == "device", row
    full = backend.client.get(f"/api/identifications/{row['id']}").json()
    sessions = full["session_ids"]
    assert len(sessions) == 2, full
    table = page.get_by_test_id("param-table")
    for name in PARAMETERS:
        expect(table.get_by_test_id(f"param-row-{name}")).to_be_visible()
        identifiable = full["parameters"][name]["identifiable"]
        assert table.get_by_test_id(f"param-row-{name}").get_attribute("data-identifiable") == str(identifiable).lower()
    for i, sid in enumerate(sessions):
        link = page.get_by_test_id(f"device-quality-session-{i}")
        expect(link).to_have_attribute("href", f"/sessions/{sid}/review")
        shown = page.get_by_test_id(f"device-quality-fit-{i}").inner_text()
        assert shown == f"{full['result']['device']['quality'][i]['fit_percent']:.1f}", shown
    expect(page.get_by_test_id("ident-source")).to_contain_text("pneumatic rig rig-1")
    history = page.get_by_test_id(f"ident-row-{row['id']}")
    expect(history).to_have_attribute("data-source", "device")
    expect(history).to_contain_text("pneumatic rig")

    page.screenshot(path=str(tmp_path / "identification-device-run-full.png"), full_page=True)
    # The nine parameters, the quality per configuration and the session links in one 1400 x 900 view.
    page.get_by_test_id("device-quality-table").evaluate("el => el.scrollIntoView({block: 'end'})")
    # The charts' first paint after the scroll: two animation frames.
    page.evaluate("() => new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)))")
    shot = tmp_path / "identification-device-run.png"
    page.screenshot(path=str(shot))
    if os.environ.get("REHAB_SCREENSHOT_DIR"):  # refresh the screenshot committed under docs/
        shutil.copy(shot, Path(os.environ["REHAB_SCREENSHOT_DIR"]) / shot.name)

    # -- a run stopped during its excitation fails with who stopped it and where ----------------------
    page.evaluate("window.scrollTo(0, 0)")
    _choose(page, {"1"}, "5")
    page.get_by_test_id("btn-start-device-run").click()
    stop = page.get_by_test_id("btn-stop-device-run")
    expect(stop).to_be_enabled(timeout=60_000)  # at every step of the run, not only during an excitation
    expect(page.get_by_test_id("device-step-0")).to_have_attribute("data-state", "exciting", timeout=90_000)
    expect(page.get_by_test_id("device-set-leg")).to_contain_text("θ1 = 110°, θ2 = 5°, θ3 = −100°")
    stop.click()
    failed = page.get_by_test_id("ident-failed")
    expect(failed).to_contain_text("stopped by therapist during configuration 1 (record 1 of 1)", timeout=90_000)
    expect(failed).to_contain_text("its 1 session recording is kept")
    stopped = backend.client.get(f"/api/patients/{pid}/identifications").json()[0]
    assert stopped["status"] == "failed" and len(stopped["session_ids"]) == 1, stopped
    expect(page.get_by_test_id("device-run-session-0")).to_have_attribute(
        "href", f"/sessions/{stopped['session_ids'][0]}/review")
    expect(page.get_by_test_id("device-step-state-0").locator(".badge")).to_have_text("did not complete")
    page.screenshot(path=str(tmp_path / "identification-device-run-stopped.png"), full_page=True)

    # The session link opens the review of the recorded (stopped) configuration: what it ran with in
    # place of the admittance gains (an identification session has none).
    page.get_by_test_id("device-run-session-0").click()
    expect(page.get_by_test_id("review-info")).to_contain_text("identification", timeout=30_000)
    expect(page.get_by_test_id("review-gains")).to_have_text(
        "configuration 1 (θ1 = 110°, θ2 = 5°, θ3 = −100°) · force gain kp 10 N/N · 5 s random force")
    expect(page.get_by_test_id("review-identification-band")).to_have_text(re.compile(r"^\d[\d.]*–\d[\d.]* Hz$"))
    expect(page.get_by_test_id("review-identification-run")).to_have_text(
        f"record 1 of 1 of identification #{stopped['id']} (failed)")
    expect(page.get_by_test_id("review-key-charts")).to_be_visible(timeout=60_000)
    page.screenshot(path=str(tmp_path / "identification-session-review.png"), full_page=True)
