"""A patient's identifications over HTTP: records in, validated, fitted off the
web process, stored in the history and the timeline, audited, access-checked."""

from __future__ import annotations

import time

from backend.identification.records import record_to_csv
from backend.identification.simulation import simulate_record
from backend.identification.subject import TABLE2_SUBJECT
from hardware.plants.leg3dof import TABLE3_NOMINAL

# The subject of the paper's Table 2 (the profile's Winter estimates would do too;
# these match the simulated truth's geometry).
SUBJECT = {"thigh_length_m": 0.45, "shank_length_m": 0.45, "foot_length_m": 0.15,
           "thigh_mass_kg": 10.0, "shank_mass_kg": 4.0, "foot_mass_kg": 1.5,
           "thigh_com_ratio": 0.5, "shank_com_ratio": 0.5, "foot_com_ratio": 0.5}


def _records(duration_s: float = 6.0) -> list[dict]:
    return [
        {"configuration": str(c), "csv": record_to_csv(simulate_record(TABLE3_NOMINAL, c, subject=TABLE2_SUBJECT,
                                                                       duration_s=duration_s, seed=c))}
        for c in (1, 2, 3, 4)
    ]


def _wait_done(client, identification_id: int, timeout_s: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        body = client.get(f"/api/identifications/{identification_id}").json()
        if body["status"] != "running":
            return body
        time.sleep(0.5)
    raise AssertionError("identification still running")


def test_pooled_identification_is_stored_with_its_intervals_and_shows_in_the_timeline(backend):
    pid = backend.patient_id
    r = backend.client.post(f"/api/patients/{pid}/identifications", json={"records": _records(), "subject": SUBJECT})
    assert r.status_code == 202, r.text
    assert r.json()["status"] == "running" and r.json()["configurations"] == ["1", "2", "3", "4"]
    done = _wait_done(backend.client, r.json()["id"])
    assert done["status"] == "done", done["error"]
    params = done["result"]["parameters"]
    for name, true in (("K1", 200.0), ("K2", 100.0), ("C1", 40.0), ("C2", 20.0)):
        p = params[name]
        assert abs(p["value"] - true) <= 2.5 * p["std"] + 0.05 * true, (name, p)
    eq = done["result"]["equivalent"]
    assert eq["mass_kg"] > 0 and eq["stiffness_N_per_m"] > 0 and eq["damping_N_s_per_m"] > 0
    assert done["result"]["fit"]["records"][0]["traces"]["t_s"]  # the fit's traces, for the plot
    assert set(done["result"]["foot_model"]) == {"1", "2", "3", "4"}  # eq. 1 per configuration
    assert done["result"]["foot_model"]["1"]["parameters"]
    history = backend.client.get(f"/api/patients/{pid}/identifications").json()
    assert [h["id"] for h in history] == [done["id"]] and "records" not in history[0]["result"]["fit"]
    timeline = backend.client.get(f"/api/patients/{pid}/timeline").json()
    assert any(t["kind"] == "identification" and t["identification_id"] == done["id"] for t in timeline)


def test_bad_records_are_refused_naming_the_row_and_nothing_is_stored(backend):
    pid = backend.patient_id
    good = _records(duration_s=2.0)[0]["csv"].splitlines()
    cases = {
        "missing column": "t_s,force_N\n0,1\n0.001,2\n",
        "NaN": "\n".join(good[:5] + [good[5].split(",")[0] + ",nan,0.0"] + good[6:]),
        "time not increasing": "\n".join(good[:4] + [good[2]] + good[5:]),
        "beyond the safe limit": "\n".join(good[:3] + [good[3].rsplit(",", 1)[0] + ",0.5"] + good[4:]),
    }
    for why, text in cases.items():
        r = backend.client.post(f"/api/patients/{pid}/identifications", json={"records": [{"configuration": "2", "csv": text}]})
        assert r.status_code == 422, (why, r.text)
        msg = r.json()["detail"][0]["msg"]
        assert "record 1" in msg and (why == "missing column" or "row" in msg), (why, msg)
    r = backend.client.post(f"/api/patients/{pid}/identifications", json={"records": [{"configuration": "9", "csv": good[0]}]})
    assert r.status_code == 422
    assert backend.client.get(f"/api/patients/{pid}/identifications").json() == []


def test_identification_access_follows_the_patient(backend):
    pid = backend.patient_id
    body = {"records": _records(duration_s=2.0)[:1], "subject": SUBJECT}
    assert backend.login("viewer").post(f"/api/patients/{pid}/identifications", json=body).status_code in (403, 404)
    assert backend.login("therapist2").post(f"/api/patients/{pid}/identifications", json=body).status_code == 404
    r = backend.client.post(f"/api/patients/{pid}/identifications", json=body)
    assert r.status_code == 202
    ident = r.json()["id"]
    assert backend.login("therapist2").get(f"/api/identifications/{ident}").status_code == 404
    assert backend.login("therapist2").get(f"/api/patients/{pid}/identifications").status_code == 404
    _wait_done(backend.client, ident)
