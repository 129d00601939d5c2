"""The session report over real sessions: one short session per kind, downloaded over HTTP.

The PDF's pages and text are read with pypdf; ``pdftoppm`` (poppler), where it
is installed, must render its first page, and ``pdftotext`` read the same
metrics. The numbers it must show are the stored clinical summary's headline,
formatted as the report formats them.
"""

from __future__ import annotations

import io
import re
import shutil
import subprocess
import uuid

import pypdf

from backend.review.report import MAX_PAGES, metric_rows
from tests.integration.test_clinical_review import _run, _stored

KIND_LABELS = {"pneumatic": "servo-pneumatic leg rig", "knee_exo": "knee exoskeleton", "cable": "4-cable 2-DOF leg robot"}


def _text(pdf: bytes) -> tuple[int, str]:
    reader = pypdf.PdfReader(io.BytesIO(pdf))
    text = "\n".join(page.extract_text() for page in reader.pages)
    return len(reader.pages), "\n".join(line.strip() for line in text.splitlines())


def _check_with_poppler(pdf: bytes, rows: list[tuple[str, str, str]], tmp_path, name: str) -> None:
    """Render page 1 with pdftoppm and find every metric in pdftotext's layout text (skipped without poppler)."""
    if shutil.which("pdftoppm") is None or shutil.which("pdftotext") is None:
        return
    path = tmp_path / f"{name}.pdf"
    path.write_bytes(pdf)
    subprocess.run(["pdftoppm", "-png", "-r", "60", "-f", "1", "-l", "1", str(path), str(tmp_path / name)],
                   check=True, capture_output=True, timeout=60)
    (png,) = tmp_path.glob(f"{name}*.png")
    assert png.read_bytes().startswith(b"\x89PNG") and png.stat().st_size > 5000
    layout = subprocess.run(["pdftotext", "-layout", str(path), "-"], check=True, capture_output=True, timeout=60).stdout.decode()
    for label, value, unit in rows:
        assert re.search(rf"(^|\s){re.escape(value)}\s+{re.escape(unit)}(\s|$)", layout, re.M), (label, value, unit)


def test_each_kind_s_report_downloads_with_its_summary_and_is_audited(backend, start_device, tmp_path):
    ids: dict[str, str] = {}
    node = start_device("rig-1")
    ids["pneumatic"] = _run(backend, pneumatic=True)
    node.stop()
    node = start_device("exo-1", kind="knee_exo", patient="swing:3.8:0.5")
    ids["knee_exo"] = _run(backend, {"patient_id": backend.patient_id, "device_id": "exo-1", "mode": "active-assisted"})
    node.stop()
    start_device("cable-1", kind="cable")
    ids["cable"] = _run(backend, {"patient_id": backend.patient_id, "device_id": "cable-1", "mode": "active-resistive"})

    admin = backend.login("admin")
    for kind, session_id in ids.items():
        summary = _stored(backend, session_id)  # what the report must show: the stored summary, not another computation
        r = backend.client.get(f"/api/sessions/{session_id}/report.pdf")
        assert r.status_code == 200, r.text
        assert r.headers["content-type"] == "application/pdf"
        assert r.headers["content-disposition"] == f'attachment; filename="session-{session_id}.pdf"'
        assert r.headers["cache-control"] == "no-store"
        pages, text = _text(r.content)
        assert 1 <= pages <= MAX_PAGES, (kind, pages)
        assert "Test Patient" in text and f"Patient id\n{backend.patient_id}\n" in text
        assert "Therapist\ntherapist\n" in text  # the session's therapist (no display name: the user name)
        device = {"pneumatic": "rig-1", "knee_exo": "exo-1", "cable": "cable-1"}[kind]
        assert f"{device} ({KIND_LABELS[kind]}" in text and summary["mode"] in text
        rows = metric_rows(summary)
        assert rows and all(f"\n{value}\n{unit}\n" in text for _, value, unit in rows), kind
        assert "start" in text and "stop" in text and "Signature" in text
        if kind == "pneumatic":
            # 15000 N/m and 15 N s/m over a 20 mm sine: inside the robust stable region, with its margin printed.
            assert "Stability of the gains" in text and "inside the stable" in text
        if kind == "knee_exo":
            assert "EMG RMS per muscle [mV]" in text
        _check_with_poppler(r.content, rows, tmp_path, kind)
    audit = admin.get("/api/audit", params={"action": "session.report.export"}).json()
    assert audit["total"] == len(ids)

    # Bad input: an unknown session, and another therapist's view of this patient's session.
    assert backend.client.get(f"/api/sessions/{uuid.uuid4()}/report.pdf").status_code == 404
    assert backend.login("therapist2").get(f"/api/sessions/{ids['pneumatic']}/report.pdf").status_code == 404
    assert backend.anonymous().get(f"/api/sessions/{ids['pneumatic']}/report.pdf").status_code == 401
    assert admin.get("/api/audit", params={"action": "session.report.export"}).json()["total"] == len(ids)
