"""Seed 003's identification on the pneumatic rig over real loopback Zenoh, the rig a process of its own
(``rehab device --kind pneumatic --leg ...``): per configuration a session of mode ``identification``,
recorded, the rig's force commands seen by an independent subscriber, the fit read from the recordings.

Bad input is refused before any motion: an unknown configuration, a device that is not a pneumatic
rig, a duration outside its bounds, an unstable force gain, an excitation the patient's force limit
would clip, a busy rig. A run stopped half-way leaves a failed identification with the reason, and
its recordings stay readable.
"""

from __future__ import annotations

import time

import zenoh

from backend.recording.reader import open_recording
from hardware.protocol import keys
from hardware.protocol.frames import CommandFlags, CommandFrame, decode
from hardware.zenoh_config import make_config

TRUTH = {"K1": 230.0, "C2": 18.0}  # the simulated patient's leg, off Table 3's nominal


def _run_url(backend) -> str:
    return f"/api/patients/{backend.patient_id}/identifications/device-run"


def _wait_done(backend, identification_id: int, timeout_s: float = 240.0) -> tuple[dict, list[dict]]:
    seen = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        r = backend.client.get(f"/api/identifications/{identification_id}")
        assert r.status_code == 200, r.text
        row = r.json()
        if row["status"] != "running":
            return row, seen
        if row["progress"]:
            seen.append(row["progress"])
        time.sleep(0.5)
    raise AssertionError(f"identification {identification_id} still running after {timeout_s} s")


def _wait_online(backend, device_id: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        devices = {d["id"]: d for d in backend.client.get("/api/devices").json()}
        if devices.get(device_id, {}).get("online"):
            return
        time.sleep(0.2)
    raise AssertionError(f"{device_id} not online")


def test_a_device_run_identifies_the_leg_from_its_recordings(backend, device_process):
    therapist = backend.client
    leg = ",".join(f"{k}={v:g}" for k, v in TRUTH.items())
    device_process("rig-1", kind="pneumatic", extra_args=("--leg", leg))
    device_process("exo-1", kind="knee_exo")
    _wait_online(backend, "rig-1")
    _wait_online(backend, "exo-1")
    info = therapist.get("/api/devices").json()
    rig = next(d for d in info if d["id"] == "rig-1")
    assert rig["info"]["leg_model"]["K1"] == TRUTH["K1"] and rig["info"]["setup"]["name"] == "admittance"

    # -- bad input, each refused before any motion ------------------------------------------------
    body = {"device_id": "rig-1", "configurations": [2, 3], "duration_s": 6.0}
    r = therapist.post(_run_url(backend), json={**body, "configurations": [5]})
    assert r.status_code == 422 and "configuration '5'" in r.text, r.text
    r = therapist.post(_run_url(backend), json={**body, "device_id": "exo-1"})
    assert r.status_code == 409 and "not a pneumatic rig" in r.json()["detail"], r.text
    assert therapist.post(_run_url(backend), json={**body, "device_id": "nope"}).status_code == 404
    for duration in (1.0, 600.0):
        r = therapist.post(_run_url(backend), json={**body, "duration_s": duration})
        assert r.status_code == 422 and "duration_s" in r.text, r.text
    r = therapist.post(_run_url(backend), json={**body, "force_gain": 40.0})
    assert r.status_code == 422 and "stable region" in r.text and "Nearest stable gain" in r.text, r.text
    patient = therapist.get(f"/api/patients/{backend.patient_id}").json()
    limits = patient["limits"]
    assert therapist.put(f"/api/patients/{backend.patient_id}/limits",
                         json={**limits, "max_interaction_force_N": 5.0}).status_code == 200
    r = therapist.post(_run_url(backend), json=body)
    assert r.status_code == 422 and "would clip" in r.text, r.text
    assert therapist.put(f"/api/patients/{backend.patient_id}/limits", json=limits).status_code == 200
    # Nothing moved: no session, no identification.
    assert therapist.get(f"/api/patients/{backend.patient_id}/identifications").json() == []

    # -- the run, watched by an independent Zenoh subscriber ---------------------------------------
    force_commands = []
    watcher = zenoh.open(make_config(mode="peer", connect=[backend.zenoh_endpoint]))
    try:
        def on_command(sample):
            frame = decode(sample.payload.to_bytes())
            if isinstance(frame, CommandFrame) and frame.flags & CommandFlags.FORCE:
                force_commands.append(frame.values[0])

        sub = watcher.declare_subscriber(keys.device_key(backend.site, "rig-1", "command"), on_command)
        r = therapist.post(_run_url(backend), json=body)
        assert r.status_code == 202, r.text
        started = r.json()
        assert started["status"] == "running" and started["source"] == "device"
        # The rig is the run's from the start, between its sessions too: a second run is refused.
        busy = therapist.post(_run_url(backend), json=body)
        assert busy.status_code == 409 and "busy with identification" in busy.text, busy.text
        time.sleep(1.0)
        assert therapist.post(_run_url(backend), json=body).status_code == 409
        done, seen = _wait_done(backend, started["id"])
        sub.undeclare()
    finally:
        watcher.close()

    assert done["status"] == "done", done["error"]
    assert len(done["session_ids"]) == 2 and done["configurations"] == ["2", "3"]
    assert set(done["parameters"]) == {"K1", "K2", "K3", "C1", "C2", "C3", "J1", "J2", "J3"}
    for p in done["parameters"].values():
        assert p["value"] > 0 and p["std"] is not None and isinstance(p["identifiable"], bool)
    # No accuracy claim here: two 6 s records leave K1 and K2 entangled (one run gave K1 144 against
    # 230 at z = -5, its linearised std too small), and the 5 % of the 4 x 20 s protocol is
    # tests/identification/test_device_protocol.py's and bench/identification_device_run.py's. What
    # this test shows is the path: the records read from the recordings fit the model (fit %).
    quality = done["result"]["device"]["quality"]
    assert [q["configuration"] for q in quality] == ["2", "3"] and all(q["fit_percent"] > 80.0 for q in quality), quality
    stages = {p["stage"] for p in seen}
    assert "exciting" in stages, stages
    assert any(p.get("angles_deg") == [90.0, 50.0, -90.0] for p in seen)

    # The rig's force commands went over Zenoh: the designed excitation, several periods of it.
    assert len(force_commands) > 0.8 * 2 * 6.0 / 0.016, len(force_commands)
    assert max(abs(v) for v in force_commands) > 1.0

    # The sessions are listed with mode identification, and their recordings hold the 1 kHz samples.
    for sid in done["session_ids"]:
        s = therapist.get(f"/api/sessions/{sid}").json()
        assert s["mode"] == "identification" and s["device_kind"] == "pneumatic" and s["state"] == "stopped", s
    listed = therapist.get("/api/sessions", params={"patient_id": backend.patient_id}).json()
    assert {s["id"] for s in listed if s["mode"] == "identification"} >= set(done["session_ids"])
    rec = open_recording(next(backend.data_dir.rglob(f"{done['session_ids'][0]}.mcap")))
    assert sum(1 for _ in rec.frames("samples")) > 0

    # The rig is back in its admittance set-up, so an admittance session can follow.
    rig = next(d for d in therapist.get("/api/devices").json() if d["id"] == "rig-1")
    assert rig["info"]["setup"]["name"] == "admittance" and rig["busy_session_id"] is None


def test_a_run_waits_for_the_pose_and_stopped_half_way_fails_with_the_reason_and_keeps_its_recordings(backend, device_process):
    therapist = backend.client
    device_process("rig-1", kind="pneumatic")
    _wait_online(backend, "rig-1")
    # As on a real rig: nothing moves until the therapist confirms the leg is set to the angles.
    r = therapist.post(_run_url(backend), json={"device_id": "rig-1", "configurations": [1, 2], "duration_s": 10.0,
                                                "confirm_pose": True})
    assert r.status_code == 202, r.text
    run_id = r.json()["id"]
    deadline = time.monotonic() + 60.0
    while therapist.get(f"/api/identifications/{run_id}").json()["progress"]["stage"] != "confirm-pose":
        assert time.monotonic() < deadline, "the run never asked for the pose"
        time.sleep(0.2)
    time.sleep(1.0)
    row = therapist.get(f"/api/identifications/{run_id}").json()
    assert row["progress"]["stage"] == "confirm-pose" and row["session_ids"] == [], row  # still waiting, nothing started
    assert backend.login("viewer").post(f"/api/identifications/{run_id}/confirm-pose").status_code in (403, 404)
    confirmed = therapist.post(f"/api/identifications/{run_id}/confirm-pose")
    assert confirmed.status_code == 200, confirmed.text
    assert therapist.post(f"/api/identifications/{run_id}/confirm-pose").status_code == 409  # not waiting now
    session_id = None
    while time.monotonic() < deadline and session_id is None:
        progress = therapist.get(f"/api/identifications/{run_id}").json().get("progress") or {}
        if progress.get("stage") == "exciting" and progress.get("fraction", 0.0) > 0.2:
            session_id = progress["session_id"]
        time.sleep(0.2)
    assert session_id, "the first configuration never ran"
    stopped = therapist.post(f"/api/sessions/{session_id}/stop").json()
    assert stopped["state"] == "stopped"
    done, _ = _wait_done(backend, run_id)
    assert done["status"] == "failed" and "configuration 1" in done["error"] and "did not complete" in done["error"], done
    assert done["session_ids"] == [session_id] and done["result"]["device"]["device_id"] == "rig-1"
    rec = open_recording(next(backend.data_dir.rglob(f"{session_id}.mcap")))
    assert rec.summary()["frames"] > 0 and sum(1 for _ in rec.frames("samples")) > 0
    assert therapist.get(f"/api/sessions/{session_id}").json()["mode"] == "identification"
