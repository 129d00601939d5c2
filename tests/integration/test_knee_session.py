"""Sessions on the simulated knee exoskeleton over loopback Zenoh: designed at
start, checked, run, recorded with EMG, and refused when they break a bound."""

from __future__ import annotations

import time

import numpy as np

from backend.recording.reader import open_recording


def _create(backend, mode: str, **assist):
    body = {"patient_id": backend.patient_id, "device_id": "exo-1", "mode": mode}
    if assist:
        body["assist"] = assist
    return backend.client.post("/api/sessions", json=body)


def test_fuzzy_ofac_session_runs_and_records_state_commands_and_emg(backend, start_device):
    start_device("exo-1", kind="knee_exo", patient="swing:3.8:0.5")
    r = _create(backend, "active-assisted")
    assert r.status_code == 201, r.text
    s = r.json()
    assert s["device_kind"] == "knee_exo" and s["gains"] is None and s["assist"]["delta"] == 0.3
    time.sleep(3.0)
    live = backend.client.get(f"/api/sessions/{s['id']}").json()
    assert live["state"] == "running", live
    assert backend.client.post(f"/api/sessions/{s['id']}/stop").json()["state"] == "stopped"
    time.sleep(0.5)
    row = backend.client.get(f"/api/sessions/{s['id']}").json()
    assert row["device_kind"] == "knee_exo" and row["assist"]["w_f_rad_s"] == 10.0
    recording = open_recording(backend.data_dir / "recordings" / f"{s['id']}.mcap")
    states = list(recording.frames("state"))
    commands = list(recording.frames("command"))
    emg = list(recording.frames("emg"))
    # The recorder starts before the loop: count the states from the first command on.
    first = commands[0][0].state_seq
    in_session = [frame for frame, _raw in states if frame.seq >= first]
    assert len(in_session) > 250 and len(commands) > 0.9 * len(in_session)  # 100 Hz for about 3 s
    # 3 channels at 1 kHz for the whole session (blocks of 20 ms)
    emg_samples = sum(frame.samples.shape[1] for frame, _raw in emg)
    assert emg and emg[0][0].samples.shape[0] == 3 and emg_samples > 2500
    # the schedule's gains were applied: alpha leaves 1 once the frequency is known
    alphas = np.array([frame.values[1] for frame, _raw in commands])
    assert np.ptp(alphas) > 0 or abs(alphas[-1] - 1.0) > 1e-3


def test_knee_sessions_refuse_bad_settings_before_any_motion(backend, start_device):
    start_device("exo-1", kind="knee_exo")
    # resistive gains beyond the stability bound (alpha far above 1 is assistive and unstable)
    r = _create(backend, "active-resistive", alpha=4.0, beta_s=-0.01)
    assert r.status_code == 422, r.text
    # a passive swing beyond the patient's knee range (0..135 deg by default)
    r = _create(backend, "passive", mean_rad=0.2, amplitude_rad=0.5)
    assert r.status_code == 422 and "range" in r.json()["detail"][0]["msg"], r.text
    # pneumatic gains on the exoskeleton
    body = {"patient_id": backend.patient_id, "device_id": "exo-1", "mode": "active-assisted",
            "gains": {"K_ad_N_per_m": 1000.0, "C_ad_N_s_per_m": 15.0}}
    assert backend.client.post("/api/sessions", json=body).status_code == 422
    assert backend.client.get("/api/devices/exo-1").json()["busy_session_id"] is None
