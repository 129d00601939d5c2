"""An identification run on the simulated rig over HTTP: progress while it runs, the
pooled fit stored with the protocol, an abort named, bad plans refused, access.

The tests share one backend (it takes seconds to start on a loaded machine); each
counts the patient's identifications before and after, not from zero."""

from __future__ import annotations

import time
import uuid

import pytest

from hardware.plants.leg3dof import TABLE3_NOMINAL
from tests.conftest import Backend
from tests.records.test_identifications import SUBJECT


@pytest.fixture(scope="module")
def backend():
    b = Backend(f"t{uuid.uuid4().hex[:10]}")
    yield b
    b.close()


def _count(backend) -> int:
    return len(backend.client.get(f"/api/patients/{backend.patient_id}/identifications").json())


def _follow(client, identification_id: int, timeout_s: float = 120.0) -> tuple[dict, list[dict]]:
    """Poll the row until it ends; return it and the progress seen on the way."""
    seen = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        body = client.get(f"/api/identifications/{identification_id}", headers={"X-Rehab-Background": "1"}).json()
        if body["status"] != "running":
            return body, seen
        assert body["progress"] is not None, body
        seen.append(body["progress"])
        time.sleep(0.1)
    raise AssertionError("rig run still running")


def test_a_rig_run_reports_its_progress_and_stores_the_pooled_fit_with_its_protocol(backend):
    pid = backend.patient_id
    before = _count(backend)
    # No configuration list: start in 2 and follow the suggestions, 4 records.
    r = backend.client.post(f"/api/patients/{pid}/identifications/rig-run", json={"duration_s": 2.0, "subject": SUBJECT})
    assert r.status_code == 202, r.text
    row = r.json()
    assert row["status"] == "running" and row["source"] == "rig" and row["configurations"] == ["2"]
    assert row["progress"]["stage"] == "queued" and row["progress"]["records"] == 4
    done, seen = _follow(backend.client, row["id"])
    assert done["status"] == "done", done["error"]
    assert done["progress"] is None
    stages = {p["stage"] for p in seen}
    assert stages & {"exciting", "fitting"}, stages
    overall = [p["overall"] for p in seen]
    assert overall == sorted(overall)
    if "exciting" in stages:  # the excitation is quick on the simulator; when a poll caught it, it had samples
        assert any(p["live"] and p["live"]["displacement_m"] for p in seen if p["stage"] == "exciting")
    result = done["result"]
    truth = TABLE3_NOMINAL.as_dict()
    for name in ("K1", "K2", "K3", "C1", "C2", "C3"):
        p = result["parameters"][name]
        assert abs(p["value"] - truth[name]) <= 2 * p["std"], (name, p, truth[name])
    rig = result["rig"]
    assert rig["rig"] == "simulated" and rig["truth"] == truth and len(rig["suggestions"]) == 4
    chosen = rig["configurations"]
    assert len(chosen) == 4 and chosen[0] == "2" and done["configurations"] == chosen
    assert chosen[1:] == [s["configuration"] for s in rig["suggestions"][:3]]
    assert len(result["fit"]["records"]) == 4 and result["fit"]["records"][0]["traces"]["t_s"]
    assert set(result["foot_model"]) == set(chosen)
    history = backend.client.get(f"/api/patients/{pid}/identifications").json()
    assert len(history) == before + 1 and (history[0]["id"], history[0]["source"]) == (done["id"], "rig")
    audit = backend.login("admin").get("/api/audit", params={"action": "patient.identification.create"}).json()
    assert any(e["target_id"] == str(done["id"]) and e["target_type"] == "identification" for e in audit["entries"])


def test_an_abort_fails_the_row_with_its_reason_bad_plans_are_refused_and_access_follows_the_patient(backend):
    pid = backend.patient_id
    before = _count(backend)
    url = f"/api/patients/{pid}/identifications/rig-run"
    for body, why in (
        ({}, "duration_s"),
        ({"duration_s": 1.0}, "duration_s"),
        ({"duration_s": 2, "configurations": ["9"]}, "configuration"),
        ({"duration_s": 2, "configurations": []}, "configurations"),
        ({"duration_s": 2, "truth": {"K1": 1.0}}, "missing"),
        ({"duration_s": 2, "subject": {"thigh_length_m": -1.0}}, "thigh_length_m"),
    ):
        r = backend.client.post(url, json=body)
        assert r.status_code == 422, (body, r.text)
        assert why in r.text, (body, r.text)
    body = {"configurations": ["2"], "duration_s": 2.0, "subject": SUBJECT}
    assert backend.login("viewer").post(url, json=body).status_code in (403, 404)
    assert backend.login("therapist2").post(url, json=body).status_code == 404
    assert _count(backend) == before  # nothing stored

    # A leg twenty times softer than the nominal the first force is designed for.
    soft = {k: v * (0.05 if k[0] in "KC" else 1.0) for k, v in TABLE3_NOMINAL.as_dict().items()}
    r = backend.client.post(url, json={**body, "duration_s": 3.0, "truth": soft})
    assert r.status_code == 202, r.text
    done, _ = _follow(backend.client, r.json()["id"])
    assert done["status"] == "failed" and done["result"] is None
    assert "beyond the safe limit of 20 mm" in done["error"] and "configuration 2" in done["error"], done["error"]
    assert backend.login("therapist2").get(f"/api/identifications/{done['id']}").status_code == 404
