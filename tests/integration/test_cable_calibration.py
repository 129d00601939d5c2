"""The cable robot's calibration manoeuvre over loopback Zenoh, with the device in a
process of its own: the run is a session (mode ``calibration``), the patient is
relaxed through it, the stored fit follows the simulator's true tau_m on the
held-out motion, an active session then uses it, a stopped run stores a failed
calibration, and a viewer cannot start one."""

from __future__ import annotations

import time

import numpy as np

from backend.calibration.analysis import samples_from_frames
from backend.recording.reader import open_recording
from backend.resist.calibration import InnateTorqueFit
from hardware.plants.cable_leg import InnateTorqueModel, innate_torque


def _calibrations(backend):
    return f"/api/patients/{backend.patient_id}/cable-calibrations"


def _wait_finished(backend, calibration_id: int, timeout_s: float = 90.0) -> tuple[dict, list[float]]:
    fractions = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        r = backend.client.get(f"{_calibrations(backend)}/{calibration_id}")
        assert r.status_code == 200, r.text
        row = r.json()
        if row["status"] != "running":
            return row, fractions
        fractions.append(row["progress"]["fraction"])
        time.sleep(0.5)
    raise AssertionError(f"calibration {calibration_id} still running after {timeout_s} s")


def test_calibration_on_the_device_fits_tau_m_and_the_next_active_session_uses_it(backend, device_process):
    device_process("cable-1", kind="cable")  # patient "none": effort unless told to relax

    viewer = backend.login("viewer")
    r = viewer.post(_calibrations(backend), json={"device_id": "cable-1"})
    assert r.status_code in (403, 404), r.text
    assert backend.client.post(_calibrations(backend), json={"device_id": "nope"}).status_code == 404
    assert backend.client.post(_calibrations(backend), json={"device_id": ""}).status_code == 422
    assert backend.client.post(_calibrations(backend), json={}).status_code == 422

    r = backend.client.post(_calibrations(backend), json={"device_id": "cable-1"})
    assert r.status_code == 202, r.text
    started = r.json()
    assert started["status"] == "running" and started["relax"]["confirmed"] is True
    session_id = started["session_id"]
    live = backend.client.get(f"/api/sessions/{session_id}").json()
    assert live["mode"] == "calibration" and live["state"] == "running", live
    assert live["resist"]["alpha"] == 0.0 and live["resist"]["K_tau"] == 0.0
    # The device is the manoeuvre's: no second run, no session.
    assert backend.client.post(_calibrations(backend), json={"device_id": "cable-1"}).status_code == 409
    assert backend.client.post("/api/sessions", json={"patient_id": backend.patient_id, "device_id": "cable-1",
                                                      "mode": "active-resistive"}).status_code == 409

    done, fractions = _wait_finished(backend, started["id"])
    assert done["status"] == "done", done["error"]
    assert fractions and max(fractions) > 0.5 and fractions == sorted(fractions)
    ended = backend.client.get(f"/api/sessions/{session_id}").json()
    assert ended["state"] == "stopped" and ended["stop_reason"] == "calibration manoeuvre complete", ended
    result = done["result"]
    assert abs(result["duration_s"] - 20.0) < 0.05 and result["n_held_out"] > 300
    series = result["series"]
    assert len(series["t_s"]) >= 400 and len(series["tau_m_fit_knee_Nm"]) == len(series["t_s"])

    # The stored fit against the simulator's true tau_m (its eq. 19 model without the 5 % tolerance)
    # on the held-out samples of the recorded manoeuvre.
    recording = open_recording(backend.data_dir / "recordings" / f"{session_id}.mcap")
    frames = [frame for frame, _raw in recording.frames("state")]
    samples = samples_from_frames([f.seq for f in frames], [int(f.flags) for f in frames], [f.values for f in frames],
                                  period_s=0.01, duration_s=20.0)
    held = samples.t_s >= result["held_out_from_s"]
    fit = InnateTorqueFit.from_dict(done["fit"])
    predicted = fit.evaluate_many(samples.theta_rad[held], samples.omega_rad_per_s[held])
    true = np.array([innate_torque(t, w, InnateTorqueModel())
                     for t, w in zip(samples.theta_rad[held], samples.omega_rad_per_s[held])])
    rms_true = np.sqrt(np.mean(true**2, axis=0))
    rms_error = np.sqrt(np.mean((predicted - true) ** 2, axis=0))
    print(f"held-out tau_m: true RMS {rms_true} N m, fit error vs truth {rms_error} N m, "
          f"vs measured {done['held_out_rms_Nm']} N m; passive tracking RMS {result['tracking_rms_rad']} rad; "
          f"fit in the compute pool {result['fit_s']} s")
    assert rms_true[1] > 0.1  # the knee meets its stiff end on the held-out cycles
    assert rms_error[1] < 0.15 * rms_true[1] and rms_error[0] < 0.05
    assert done["held_out_rms_Nm"]["knee"] < 0.15 * rms_true[1]
    # The patient stayed relaxed: tau_m measured = eq. 17 explains tau_net to the 5 % tolerance.
    assert done["held_out_rms_Nm"]["hip"] < 0.05

    # The next active session uses it ...
    r = backend.client.post("/api/sessions", json={"patient_id": backend.patient_id, "device_id": "cable-1",
                                                   "mode": "active-resistive"})
    assert r.status_code == 201, r.text
    active = r.json()
    assert active["calibration_id"] == started["id"]
    time.sleep(0.5)
    backend.client.post(f"/api/sessions/{active['id']}/stop")
    assert backend.client.get(f"/api/sessions/{active['id']}").json()["calibration_id"] == started["id"]
    # ... and drives the robot: the device applied its commands (a session after a long one
    # numbers its commands from 1 again; the node takes them once the old owner is gone).
    time.sleep(0.5)
    flags = [int(f.flags) for f, _ in open_recording(backend.data_dir / "recordings" / f"{active['id']}.mcap").frames("state")]
    assert sum(1 for v in flags if v & 8) > 25, flags

    # A stopped run stores a failed calibration (no fit), and so does an e-stopped one (the device
    # then stays latched until re-armed). Both stop early: the simulated leg is lightly damped
    # (Table 2: C = 0.2 N m s/rad) and, limp in the safe state, swings for seconds from where it was.
    runs = []
    for action, reason in (("stop", "stopped by user"), ("estop", "estopped")):
        r = backend.client.post(_calibrations(backend), json={"device_id": "cable-1"})
        assert r.status_code == 202, r.text
        runs.append(r.json())
        time.sleep(0.3)
        assert backend.client.post(f"/api/sessions/{runs[-1]['session_id']}/{action}").status_code == 200
        failed, _ = _wait_finished(backend, runs[-1]["id"])
        assert failed["status"] == "failed" and reason in failed["error"] and failed["fit"] is None, failed
    second, third = runs
    assert backend.client.post(_calibrations(backend), json={"device_id": "cable-1"}).status_code == 409  # latched
    assert backend.client.post("/api/devices/cable-1/rearm").status_code == 200

    history = backend.client.get(_calibrations(backend)).json()
    assert [c["id"] for c in history] == [third["id"], second["id"], started["id"]]  # newest first
    assert "series" not in (history[2]["result"] or {}) and history[2]["held_out_rms_Nm"] == done["held_out_rms_Nm"]

    # Exactly one create entry per run; reads are audited.
    admin = backend.login("admin")
    entries = admin.get("/api/audit", params={"action": "patient.calibration.create", "patient_id": backend.patient_id}).json()["entries"]
    assert sorted(int(e["target_id"]) for e in entries) == sorted([started["id"], second["id"], third["id"]])
    reads = admin.get("/api/audit", params={"action": "patient.calibration.read", "patient_id": backend.patient_id}).json()
    assert reads["total"] >= 3

    # The viewer of the patient reads, never starts.
    assert viewer.get(_calibrations(backend)).status_code in (200, 404)


def test_a_session_without_calibration_says_so(backend, start_device):
    start_device("cable-1", kind="cable")
    r = backend.client.post("/api/sessions", json={"patient_id": backend.patient_id, "device_id": "cable-1",
                                                   "mode": "active-resistive"})
    assert r.status_code == 201, r.text
    assert r.json()["calibration_id"] is None
    backend.client.post(f"/api/sessions/{r.json()['id']}/stop")


def test_calibration_is_refused_before_motion_on_a_device_that_is_no_cable_robot_or_outside_the_patients_range(
        backend, start_device):
    start_device("rig-1", kind="pneumatic")
    # Another therapist's patient does not exist for this one (nothing is started, nothing told).
    other = backend.login("therapist2")
    assert other.post(_calibrations(backend), json={"device_id": "cable-1"}).status_code == 404
    assert other.get(_calibrations(backend)).status_code == 404
    r = backend.client.post(_calibrations(backend), json={"device_id": "rig-1"})
    assert r.status_code == 409 and "not a cable robot" in r.json()["detail"], r.text
    cable = start_device("cable-1", kind="cable")
    limits = backend.client.get(f"/api/patients/{backend.patient_id}").json()["limits"]
    limits["rom_deg"]["hip"] = [-20.0, 30.0]  # the manoeuvre flexes the hip to 36 deg
    assert backend.client.put(f"/api/patients/{backend.patient_id}/limits", json=limits).status_code == 200
    r = backend.client.post(_calibrations(backend), json={"device_id": "cable-1"})
    assert r.status_code == 422 and "range of motion" in r.json()["detail"][0]["msg"], r.text
    assert backend.client.get(_calibrations(backend)).json() == []
    assert cable.status.commands_applied == 0 and cable.plant._relax_until_s is None  # nothing moved, nobody asked
