"""End to end in headless Chromium: a therapist opens a patient's identification page,
starts a short simulated-rig run, watches the progress bar, then reads the fit."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from tests.browser.test_live_session import CHROMIUM, _log_in, page  # noqa: F401  (the page fixture)
from tests.records.test_identifications import SUBJECT

playwright = pytest.importorskip("playwright.sync_api")

pytestmark = pytest.mark.browser


def test_identify_on_the_simulated_rig_and_read_the_fit(backend, page, tmp_path):  # noqa: F811
    pid = backend.patient_id
    # The patient's segments as the paper's Table 2 subject (the simulated leg's).
    segments = {s: {"length_m": SUBJECT[f"{s}_length_m"], "mass_kg": SUBJECT[f"{s}_mass_kg"], "com_ratio": 0.5}
                for s in ("thigh", "shank", "foot")}
    r = backend.client.put(f"/api/patients/{pid}/anthropometrics", json={"segments": segments})
    assert r.status_code == 200, r.text
    # An earlier visit: one record in the near-straight configuration 3, where the
    # hip and knee parameters cannot be identified (the page must say so).
    r = backend.client.post(f"/api/patients/{pid}/identifications/rig-run", json={"configurations": ["3"], "duration_s": 3.0})
    assert r.status_code == 202, r.text
    first = r.json()["id"]
    for _ in range(600):
        if backend.client.get(f"/api/identifications/{first}").json()["status"] != "running":
            break
        page.wait_for_timeout(200)
    _log_in(page, backend)
    page.goto(backend.url + f"/patients/{pid}")
    page.get_by_test_id("btn-identification-for-patient").click()
    playwright.expect(page.get_by_test_id("ident-page")).to_be_visible(timeout=10_000)

    # A bad configuration is caught in the browser, before anything is sent.
    page.get_by_test_id("rig-configurations").fill("1 7")
    page.get_by_test_id("btn-start-rig-run").click()
    playwright.expect(page.get_by_text('"7" is not a configuration of Table 1 (1–4)')).to_be_visible()
    assert len(backend.client.get(f"/api/patients/{pid}/identifications").json()) == 1

    # Uploads: a file without the displacement column is stopped in the browser;
    # one with NaN in a row goes to the server, whose 422 is shown as it is.
    rows = "\n".join(f"{i / 1000:.3f},1.0,0.0" for i in range(300))
    bad_nan = "t_s,force_N,displacement_m\n" + rows.replace("0.004,1.0,0.0", "0.004,nan,0.0")
    page.get_by_test_id("upload-file-input").set_input_files([
        {"name": "cfg_1.csv", "mimeType": "text/csv", "buffer": ("t_s,force_N\n" + rows).encode()},
    ])
    playwright.expect(page.get_by_test_id("upload-check-0")).to_contain_text("missing column(s) displacement_m")
    playwright.expect(page.get_by_test_id("btn-upload")).to_be_disabled()
    page.get_by_test_id("upload-record-0").get_by_role("button", name="Remove").click()
    page.get_by_test_id("upload-file-input").set_input_files([
        {"name": "cfg_2.csv", "mimeType": "text/csv", "buffer": bad_nan.encode()},
    ])
    assert page.get_by_test_id("upload-config-0").input_value() == "2"  # guessed from the file name
    page.get_by_test_id("btn-upload").click()
    playwright.expect(page.get_by_test_id("upload-error")).to_contain_text("record 1 row 5: force_N is nan")
    assert len(backend.client.get(f"/api/patients/{pid}/identifications").json()) == 1  # nothing stored

    page.get_by_test_id("rig-configurations").fill("2 1 3 4")
    page.get_by_test_id("rig-duration").fill("3")
    page.get_by_test_id("btn-start-rig-run").click()
    playwright.expect(page.get_by_test_id("ident-progress-bar")).to_be_visible(timeout=10_000)
    playwright.expect(page.get_by_test_id("ident-progress-text")).to_contain_text("of the run", timeout=30_000)

    playwright.expect(page.get_by_test_id("ident-result")).to_be_visible(timeout=120_000)
    table = page.get_by_test_id("param-table")
    for name in ("K1", "K2", "K3", "C1", "C2", "C3", "J1", "J2", "J3"):
        playwright.expect(table.get_by_test_id(f"param-row-{name}")).to_be_visible()
    for name in ("K1", "K2", "C1", "C2"):  # pooled over four configurations: identified
        assert page.get_by_test_id(f"param-row-{name}").get_attribute("data-identifiable") == "true"
    playwright.expect(page.get_by_test_id("equivalent-table")).to_be_visible()
    playwright.expect(page.get_by_test_id("foot-model-table")).to_be_visible()
    for i in range(4):
        chart = page.get_by_test_id(f"fit-chart-{i}")
        playwright.expect(chart).to_be_visible()
        assert int(chart.get_attribute("data-points")) > 1000
        assert int(page.get_by_test_id(f"residual-chart-{i}").get_attribute("data-points")) > 1000
    history = page.get_by_test_id("history-chart")
    playwright.expect(history).to_be_visible()
    assert history.get_by_test_id("history-K1").get_attribute("data-points") == "2"

    # The earlier single-configuration visit: hip and knee marked unidentifiable.
    page.get_by_test_id(f"ident-row-{first}").click()
    playwright.expect(page.get_by_test_id("ident-unidentifiable-alert")).to_be_visible(timeout=10_000)
    for name in ("K1", "K2", "C2"):
        playwright.expect(page.get_by_test_id(f"param-unidentifiable-{name}")).to_be_visible()
    page.go_back()  # the selection is in the URL: back to the pooled fit
    playwright.expect(page.get_by_test_id("ident-result")).to_be_visible(timeout=10_000)
    assert page.get_by_test_id("param-row-K1").get_attribute("data-identifiable") == "true"
    page.wait_for_timeout(300)  # the charts' first paint
    shot = tmp_path / "identification.png"
    page.screenshot(path=str(shot), full_page=True)
    if os.environ.get("REHAB_SCREENSHOT_DIR"):  # refresh the screenshot committed under docs/
        shutil.copy(shot, Path(os.environ["REHAB_SCREENSHOT_DIR"]) / shot.name)
