"""The pneumatic rig's gains are checked against the patient's identified leg:
gains stable for the rig profile's leg are refused for a patient whose
identified leg makes them unstable, at start and on a live change."""

from __future__ import annotations

from backend.database.core import Database
from backend.database.models import Identification  # every model, so the foreign keys resolve

GAINS = {"K_ad_N_per_m": 15000.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0}
# A heavy, barely damped leg (m_f, c_f, k_f): K_ad = 15 kN/m, C_ad = 15 N s/m
# is stable for seed 002's leg (18.1 kg, 211 N s/m, 1987 N/m) but not for it.
HEAVY_LEG = {"mass_kg": 60.0, "damping_N_s_per_m": 10.0, "stiffness_N_per_m": 1987.0}


def _body(backend):
    return {"patient_id": backend.patient_id, "device_id": "rig-1", "mode": "active-assisted", "gains": GAINS,
            "trajectory": {"kind": "hold", "amplitude_m": 0.0, "frequency_hz": 0.0}}


def _identify(backend, leg: dict) -> None:
    db = Database(backend.database_url)
    try:
        with db.session() as session:
            std = {k: 0.0 for k in leg}
            session.add(Identification(patient_id=backend.patient_id, created_by=backend.user_ids["therapist"],
                                       source="upload", status="done", configurations=["1"],
                                       result={"equivalent": {**leg, "configuration": "1", "std": std}}))
            session.commit()
    finally:
        db.dispose()


def test_gains_are_checked_against_the_latest_identified_leg(backend, start_device):
    start_device()
    r = backend.client.post("/api/sessions", json=_body(backend))
    assert r.status_code == 201, r.text  # stable for the rig profile's leg
    backend.client.post(f"/api/sessions/{r.json()['id']}/stop")
    _identify(backend, HEAVY_LEG)
    r = backend.client.post("/api/sessions", json=_body(backend))
    assert r.status_code == 422, r.text
    assert "Nearest stable gains" in r.json()["detail"][0]["msg"]
    assert backend.client.get("/api/devices/rig-1").json()["busy_session_id"] is None
