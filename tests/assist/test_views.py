"""``POST /api/assist/design``: the design with Bode curves, checked against eq. 33-35 and 38."""

from __future__ import annotations

import uuid

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.assist.admittance import TABLE2_PARAMS, admittance, pointwise_assistance
from backend.assist.design import design
from backend.config import Settings
from backend.user.schemas import UserCreate
from backend.user.service import create_user
from tests.conftest import PASSWORD, USERS, free_port


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("assist-views")
    settings = Settings(site=f"a{uuid.uuid4().hex[:8]}", zenoh_listen=[f"tcp/127.0.0.1:{free_port()}"], data_dir=tmp / "data",
                        database_url=f"sqlite:///{tmp / 'rehab.db'}")
    app = create_app(settings)
    with TestClient(app) as c:
        with app.state.db.session() as db:
            for name, role in USERS.items():
                create_user(db, spec=UserCreate(username=name, password=PASSWORD, role=role))
            db.commit()
        assert c.post("/api/auth/login", json={"username": "viewer", "password": PASSWORD}).status_code == 200
        yield c


def test_table2_design_with_bode_curves(client):
    r = client.post("/api/assist/design", json={})  # the defaults are Table 2, w_f 10 rad/s, delta 0.3
    assert r.status_code == 200, r.text
    out = r.json()
    ref = design(TABLE2_PARAMS, 10.0, 0.3)
    assert [b["name"] for b in out["bands"]] == ["slow", "normal", "fast"]
    assert out["ofac"]["alpha"] == pytest.approx(ref.ofac.alpha)
    assert out["assistance_ratio"]["fuzzy_ofac"] >= out["assistance_ratio"]["ofac"] > 0
    b = out["bode"]
    w = np.array(b["w_rad_s"])
    assert len(w) >= 400 and w[0] == pytest.approx(0.1) and w[-1] == pytest.approx(10.0) and np.all(np.diff(w) > 0)
    for edge in out["membership"]["edges_rad_s"][1:-1]:
        assert np.min(np.abs(w - edge)) < 1e-12  # band edges are on the grid
    # independent evaluation of eq. 33 / 35 at the grid
    y_u = admittance(TABLE2_PARAMS, w)
    assert np.allclose(b["magnitude_rad_per_N_m"]["unassisted"], np.abs(y_u))
    assert np.allclose(b["phase_rad"]["unassisted"], np.angle(y_u))  # no wrap below -pi for a 2nd order
    y_o = admittance(TABLE2_PARAMS, w, ref.ofac.alpha, ref.ofac.beta)
    assert np.allclose(b["magnitude_rad_per_N_m"]["ofac"], np.abs(y_o))
    a, beta = np.array(b["alpha"]), np.array(b["beta_s"])
    assert np.allclose(b["pointwise_assistance"]["fuzzy_ofac"], pointwise_assistance(TABLE2_PARAMS, w, a, beta))
    pa_f = np.array(b["pointwise_assistance"]["fuzzy_ofac"])
    pa_o = np.array(b["pointwise_assistance"]["ofac"])
    assert pa_f.min() >= -1e-9 and pa_o.min() >= -1e-9  # eq. 36: never less admittance than unassisted
    # near resonance fuzzy OFAC assists more than single-band OFAC (Fig. 11)
    near = (w > 3.7) & (w < 4.0)
    assert np.all(pa_f[near] > pa_o[near])
    # the phase is a second-order lag: 0 to -180 degrees
    assert -np.pi < min(b["phase_rad"]["fuzzy_ofac"]) and max(b["phase_rad"]["fuzzy_ofac"]) < 0


def test_infeasible_and_invalid_input_is_422_with_the_message(client):
    r = client.post("/api/assist/design", json={"B_h_N_m_s_per_rad": 0.0})
    assert r.status_code == 422
    assert "no gains satisfy" in r.json()["detail"][0]["msg"] and "no damping" in r.json()["detail"][0]["msg"]
    r = client.post("/api/assist/design", json={"K_h_N_m_per_rad": -1})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "K_h_N_m_per_rad"]
    r = client.post("/api/assist/design", json={"delta": 0.6})
    assert r.status_code == 422
    r = client.post("/api/assist/design", json={"w_f_rad_s": 10, "surprise": 1})
    assert r.status_code == 422
    # found by the schema fuzz: a denormal limb stiffness is a 422, not a 500
    r = client.post("/api/assist/design", json={"K_h_N_m_per_rad": 5e-324, "K_s_N_m_per_rad": 9614146.4})
    assert r.status_code == 422


def test_needs_a_login(client):
    anonymous = TestClient(client.app)
    assert anonymous.post("/api/assist/design", json={}).status_code == 401


def test_a_knee_sessions_stored_design_follows_the_patients_access(client):
    from backend.session.models import SessionRecord

    app = client.app
    therapist = TestClient(app, client=("10.0.2.10", 50000))
    assert therapist.post("/api/auth/login", json={"username": "therapist", "password": PASSWORD}).status_code == 200
    body = {"name": "Ada", "birth_date": "1960-02-03", "sex": "female", "height_m": 1.6, "mass_kg": 60}
    patient = therapist.post("/api/patients", json=body).json()["id"]
    stored = {"assist": {"w_f_rad_s": 10.0, "delta": 0.3}, "design": {"bands": [{"name": "slow", "w_lo_rad_s": 0.0}]}}
    with app.state.db.session() as db:
        for sid, kind, gains in (("k1", "knee_exo", stored), ("p1", "pneumatic", {"K_ad_N_per_m": 1.0})):
            db.add(SessionRecord(id=sid, patient_id=patient, therapist_id=1, device_id="d", device_kind=kind,
                                 mode="active-assisted", gains=gains, trajectory={}, state="stopped"))
        db.commit()
    r = therapist.get("/api/sessions/k1/assist")
    assert r.status_code == 200 and r.json() == {"mode": "active-assisted", **stored}
    assert therapist.get("/api/sessions/p1/assist").status_code == 404
    assert client.get("/api/sessions/k1/assist").status_code == 404  # the viewer is not on the care team


def test_the_design_answer_draws_each_bands_feasible_set(client):
    from backend.assist.feasible_set import inside_band

    r = client.post("/api/assist/design", json={})
    assert r.status_code == 200, r.text
    out = r.json()
    sets = out["feasible_sets"]
    assert [s["name"] for s in sets] == [b["name"] for b in out["bands"]]
    for s, band in zip(sets, out["bands"]):
        assert s["designed"] == {"alpha": band["alpha"], "beta": band["beta"]} and s["unassisted"] == {"alpha": 1.0, "beta": 0.0}
        assert len(s["boundary"]["alpha"]) == len(s["boundary"]["beta"]) > 90
        assert inside_band(TABLE2_PARAMS, band["alpha"], band["beta"], tuple(s["constraint_range_rad_s"]), out["delta"])
        path = s["schedule_path"]
        assert len(path["w_rad_s"]) == len(path["alpha"]) == len(path["beta"]) > 10
    # a device's own knee model needs a device this app knows (none here)
    assert client.post("/api/assist/design", json={"device_id": "exo-9"}).status_code == 404
    r = client.post("/api/assist/design", json={"device_id": "exo-9", "K_h_N_m_per_rad": 9.0})
    assert r.status_code == 422 and "not both" in r.json()["detail"][0]["msg"]


def test_a_knee_sessions_feasible_set_at_its_current_settings(client):
    from backend.assist.controller import knee_design_params
    from backend.session.models import SessionRecord

    app = client.app
    admin = TestClient(app, client=("10.0.2.11", 50000))
    assert admin.post("/api/auth/login", json={"username": "admin", "password": PASSWORD}).status_code == 200
    body = {"name": "Bea", "birth_date": "1961-02-03", "sex": "female", "height_m": 1.6, "mass_kg": 60}
    patient = admin.post("/api/patients", json=body).json()["id"]
    params = knee_design_params().as_dict()
    rows = {
        "k-live": ("active-assisted", {"assist": {"w_f_rad_s": 10.0, "delta": 0.3, "assist_scale": 0.5}, "design": {"params": params}}),
        "k-old": ("active-assisted", {"assist": {"w_f_rad_s": 10.0, "delta": 0.3}, "design": {"bands": []}}),
        "k-res": ("active-resistive", {"assist": {"alpha": 0.9, "beta_s": -0.01}, "design": {"resistive": {}}}),
    }
    with app.state.db.session() as db:
        for sid, (mode, gains) in rows.items():
            db.add(SessionRecord(id=sid, patient_id=patient, therapist_id=1, device_id="d", device_kind="knee_exo",
                                 mode=mode, gains=gains, trajectory={}, state="stopped"))
        db.commit()
    out = admin.get("/api/sessions/k-live/assist", params={"feasible_set": "true"}).json()
    fs = out["feasible_set"]
    assert fs["assist_scale"] == 0.5 and fs["delta"] == 0.3 and fs["max_assist_scale"] == pytest.approx(1.0, abs=0.05)
    (region,) = fs["feasible_sets"]
    assert region["current"]["alpha"] == pytest.approx(1 + 0.5 * (region["designed"]["alpha"] - 1))
    assert "feasible_set" not in admin.get("/api/sessions/k-live/assist").json()  # only when asked: it costs a design
    for sid in ("k-old", "k-res"):  # no design model kept, or no schedule at all
        assert admin.get(f"/api/sessions/{sid}/assist", params={"feasible_set": "true"}).json()["feasible_set"] is None
