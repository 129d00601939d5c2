"""Patient profiles: creation with estimated anthropometrics, validated edits, limits."""

from __future__ import annotations

PATIENT = {"name": "Ada Lovelace", "birth_date": "1960-02-03", "sex": "female", "height_m": 1.65, "mass_kg": 58.0}


def _create(api):
    r = api.client("therapist").post("/api/patients", json=PATIENT)
    assert r.status_code == 201, r.text
    return r.json()


def test_new_patient_gets_winter_anthropometrics_and_default_limits(api):
    p = _create(api)
    seg = p["anthropometrics"]["segments"]
    assert p["anthropometrics"]["source"] == "Winter 2009"
    assert abs(seg["thigh"]["length_m"] - 0.245 * 1.65) < 1e-3 and abs(seg["thigh"]["mass_kg"] - 5.8) < 1e-3
    assert abs(seg["shank"]["mass_kg"] - 0.0465 * 58) < 1e-3 and seg["foot"]["com_ratio"] == 0.5
    assert p["limits"]["stroke_m"] == [-0.1, 0.1]
    assert p["therapist_ids"]  # the creating therapist treats them


def test_bad_edits_are_refused_and_change_nothing(api):
    p = _create(api)
    client = api.client("therapist")
    for bad in ({"height_m": 3.1}, {"mass_kg": -5}, {"birth_date": "2999-01-01"}, {"sex": "x"}, {"name": ""}, {"shoe": 42}):
        r = client.patch(f"/api/patients/{p['id']}", json=bad)
        assert r.status_code == 422, (bad, r.text)
    assert client.get(f"/api/patients/{p['id']}").json()["height_m"] == 1.65


def test_height_change_updates_estimates_but_not_edited_values(api):
    p = _create(api)
    client = api.client("therapist")
    r = client.patch(f"/api/patients/{p['id']}", json={"height_m": 1.80})
    assert abs(r.json()["anthropometrics"]["segments"]["shank"]["length_m"] - 0.246 * 1.80) < 1e-3
    edited = {"thigh": {"length_m": 0.40, "mass_kg": 6.0, "com_ratio": 0.43}, "shank": {"length_m": 0.40, "mass_kg": 3.0, "com_ratio": 0.43}, "foot": {"length_m": 0.25, "mass_kg": 1.0, "com_ratio": 0.5}}
    assert client.put(f"/api/patients/{p['id']}/anthropometrics", json={"segments": edited}).status_code == 200
    r = client.patch(f"/api/patients/{p['id']}", json={"height_m": 1.70})
    assert r.json()["anthropometrics"]["source"] == "edited"
    assert r.json()["anthropometrics"]["segments"]["thigh"]["length_m"] == 0.40


def test_limits_only_narrow_the_devices_and_must_be_ordered(api):
    p = _create(api)
    client = api.client("therapist")
    limits = dict(p["limits"])
    r = client.put(f"/api/patients/{p['id']}/limits", json={**limits, "stroke_m": [-0.2, 0.1]})
    assert r.status_code == 422 and "stroke_m must lie within" in r.text
    r = client.put(f"/api/patients/{p['id']}/limits", json={**limits, "max_interaction_force_N": 5000})
    assert r.status_code == 422 and "cannot exceed" in r.text
    r = client.put(f"/api/patients/{p['id']}/limits", json={**limits, "rom_deg": {**limits["rom_deg"], "knee": [100, 10]}})
    assert r.status_code == 422 and "above maximum" in r.text
    assert client.get(f"/api/patients/{p['id']}").json()["limits"] == limits
    r = client.put(f"/api/patients/{p['id']}/limits", json={**limits, "stroke_m": [-0.05, 0.08]})
    assert r.status_code == 200 and r.json()["limits"]["stroke_m"] == [-0.05, 0.08]
    kinds = [item["kind"] for item in client.get(f"/api/patients/{p['id']}/timeline").json()]
    assert kinds == ["limits_changed", "created"]


def test_search_and_therapist_scoping(api):
    _create(api)
    api.client("therapist").post("/api/patients", json={**PATIENT, "name": "Charles Babbage", "sex": "male"})
    therapist = api.client("therapist")
    assert [p["name"] for p in therapist.get("/api/patients", params={"q": "babb"}).json()] == ["Charles Babbage"]
    assert api.client("therapist2").get("/api/patients").json() == []
    assert len(api.client("admin").get("/api/patients").json()) == 2
