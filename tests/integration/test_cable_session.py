"""Sessions on the simulated cable robot over loopback Zenoh: the tensions stay
within the limits at every sample, the cables oppose the patient, and bad
limits are refused before any motion."""

from __future__ import annotations

import time

import numpy as np

from backend.recording.reader import open_recording
from tests.integration.helpers import collect


def _create(backend, mode: str, **resist):
    body = {"patient_id": backend.patient_id, "device_id": "cable-1", "mode": mode}
    if resist:
        body["resist"] = resist
    return backend.client.post("/api/sessions", json=body)


def test_resistive_session_keeps_every_tension_in_its_limits_and_opposes_the_patient(backend, start_device):
    start_device("cable-1", kind="cable")
    r = _create(backend, "active-resistive")
    assert r.status_code == 201, r.text
    s = r.json()
    assert s["device_kind"] == "cable" and s["resist"]["alpha"] == 0.8 and s["gains"] is None
    columns, _ = collect(backend, s["id"], 4.0)
    live = backend.client.get(f"/api/sessions/{s['id']}").json()
    assert live["state"] == "running", live["stop_reason"]
    # Fig. 6c-d: the cables' torque against the patient's, most of the time.
    assert columns["opposition_share"][-1] > 0.9, columns["opposition_share"][-1]
    assert np.all(columns["f1_N"] >= 0.1 - 1e-9)
    backend.client.post(f"/api/sessions/{s['id']}/stop")
    time.sleep(0.5)
    recording = open_recording(backend.data_dir / "recordings" / f"{s['id']}.mcap")
    forces = np.array([frame.values for frame, _raw in recording.frames("command")])
    assert len(forces) > 250  # 100 Hz for about 4 s
    assert forces.min() >= 0.1 - 1e-9 and forces.max() <= 100.0 + 1e-9
    assert np.abs(np.diff(forces, axis=0)).max() <= 2.0 + 1e-9


def test_cable_sessions_refuse_infeasible_limits_before_any_motion(backend, start_device):
    start_device("cable-1", kind="cable")
    r = _create(backend, "active-resistive", f_min_N=50.0, f_max_N=10.0)
    assert r.status_code == 422 and "F_min" in r.json()["detail"][0]["msg"], r.text
    r = _create(backend, "active-resistive", df_max_N=0.0)
    assert r.status_code == 422
    # a patient whose knee range does not contain the reference motion of eq. 43
    limits = backend.client.get(f"/api/patients/{backend.patient_id}").json()["limits"]
    limits["rom_deg"]["knee"] = [0.0, 20.0]
    assert backend.client.put(f"/api/patients/{backend.patient_id}/limits", json=limits).status_code == 200
    r = _create(backend, "passive")
    assert r.status_code == 422 and "range of motion" in r.json()["detail"][0]["msg"], r.text
    assert backend.client.get("/api/devices/cable-1").json()["busy_session_id"] is None
