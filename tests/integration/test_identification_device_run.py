"""Seed 003's identification on the pneumatic rig over real loopback Zenoh, the rig a process of its own
(``rehab device --kind pneumatic --leg ...``): a session of mode ``identification`` per configuration,
recorded, the rig's force commands seen by an independent subscriber, the fit read from the recording.

Bad input is refused before any motion: an unknown configuration, a device that is not a pneumatic
rig, a duration outside its bounds, an unstable force gain, an excitation the patient's force limit
would clip, a busy rig (busy from the run's start to its last fit, sessions or not). A run waits for
each pose to be confirmed, and a therapist's stop during its excitation fails it with the reason; its
recording stays readable.

One configuration of 5 s (the shortest) per run: the path is the same for each configuration, and
the pipeline over several (the next excitation designed while the previous record is fitted, the
pooled fit of several recordings) is tests/browser/test_identification_device_run.py's over the real
rig and tests/identification/test_device_run_stop.py's with fakes; where a stop may come (between
configurations, during the fit) is the latter's. Both runs share one backend (its start takes seconds),
each with its own rig.
"""

from __future__ import annotations

import time
import uuid
from concurrent.futures import ThreadPoolExecutor

import pytest
import zenoh

from backend.recording.reader import open_recording
from hardware.protocol import keys
from hardware.protocol.frames import CommandFlags, CommandFrame, decode
from hardware.zenoh_config import make_config
from tests.conftest import Backend

TRUTH = {"K1": 230.0, "C2": 18.0}  # the simulated patient's leg, off Table 3's nominal
DURATION_S = 5.0  # the shortest excitation the API takes
POLL_S = 0.1
BACKGROUND = {"X-Rehab-Background": "1"}  # polls are not the user's activity


@pytest.fixture(scope="module")
def backend():
    b = Backend(f"t{uuid.uuid4().hex[:10]}")  # one BLAS thread per process: hardware/__init__.py
    yield b
    b.close()


def _run_url(backend) -> str:
    return f"/api/patients/{backend.patient_id}/identifications/device-run"


def _row(backend, identification_id: int) -> dict:
    r = backend.client.get(f"/api/identifications/{identification_id}", headers=BACKGROUND)
    assert r.status_code == 200, r.text
    return r.json()


def _wait_progress(backend, identification_id: int, ready, timeout_s: float = 60.0) -> dict:
    """The run's first progress for which ``ready(progress)`` holds (the run must still be running)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        row = _row(backend, identification_id)
        assert row["status"] == "running", row
        if row["progress"] and ready(row["progress"]):
            return row["progress"]
        time.sleep(POLL_S)
    raise AssertionError(f"identification {identification_id}: no such progress within {timeout_s} s")


def _wait_done(backend, identification_id: int, timeout_s: float = 240.0) -> tuple[dict, list[dict]]:
    seen = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        row = _row(backend, identification_id)
        if row["status"] != "running":
            return row, seen
        if row["progress"]:
            seen.append(row["progress"])
        time.sleep(POLL_S)
    raise AssertionError(f"identification {identification_id} still running after {timeout_s} s")


def _start_together(device_process, *devices: tuple[str, dict]) -> None:
    """Start device processes at once: each takes seconds to import and come online."""
    with ThreadPoolExecutor(len(devices)) as pool:
        list(pool.map(lambda d: device_process(d[0], **d[1]), devices))


def test_a_device_run_identifies_the_leg_from_its_recording(backend, device_process):
    therapist = backend.client
    leg = ",".join(f"{k}={v:g}" for k, v in TRUTH.items())
    _start_together(device_process, ("rig-1", {"kind": "pneumatic", "extra_args": ("--leg", leg)}),
                    ("exo-1", {"kind": "knee_exo"}))
    rig = next(d for d in therapist.get("/api/devices").json() if d["id"] == "rig-1")
    assert rig["info"]["leg_model"]["K1"] == TRUTH["K1"] and rig["info"]["setup"]["name"] == "admittance"
    before = therapist.get(f"/api/patients/{backend.patient_id}/identifications").json()

    # -- bad input, each refused before any motion ------------------------------------------------
    body = {"device_id": "rig-1", "configurations": [2], "duration_s": DURATION_S}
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
    assert therapist.get(f"/api/patients/{backend.patient_id}/identifications").json() == before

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
        # The rig is the run's from the start to its last fit: a second run is refused at once, and
        # once its session has ended (the rig free of sessions) while the recording is fitted.
        busy = therapist.post(_run_url(backend), json=body)
        assert busy.status_code == 409 and "busy with identification" in busy.text, busy.text
        seen = [_wait_progress(backend, started["id"], lambda p: p["stage"] == "exciting")]
        seen.append(_wait_progress(backend, started["id"], lambda p: p["stage"] == "fitting", timeout_s=120.0))
        rig = next(d for d in therapist.get("/api/devices").json() if d["id"] == "rig-1")
        assert rig["busy_session_id"] is None, rig
        busy = therapist.post(_run_url(backend), json=body)
        assert busy.status_code == 409 and "busy with identification" in busy.text, busy.text
        done, rest = _wait_done(backend, started["id"])
        seen += rest
        sub.undeclare()
    finally:
        watcher.close()

    assert done["status"] == "done", done["error"]
    assert len(done["session_ids"]) == 1 and done["configurations"] == ["2"]
    assert set(done["parameters"]) == {"K1", "K2", "K3", "C1", "C2", "C3", "J1", "J2", "J3"}
    for p in done["parameters"].values():
        assert p["value"] > 0 and isinstance(p["identifiable"], bool)
    # No accuracy claim here: one 5 s record leaves K1 and K2 entangled, and the 5 % of the 4 x 20 s
    # protocol is tests/identification/test_device_protocol.py's and bench/identification_device_run.py's.
    # What this test shows is the path: the record read from the recording fits the model (fit %).
    quality = done["result"]["device"]["quality"]
    assert [q["configuration"] for q in quality] == ["2"] and all(q["fit_percent"] > 80.0 for q in quality), quality
    assert quality[0]["session_id"] == done["session_ids"][0]
    assert any(p.get("angles_deg") == [90.0, 50.0, -90.0] for p in seen)

    # The rig's force commands went over Zenoh: the designed excitation, every period of it.
    assert len(force_commands) > 0.8 * DURATION_S / 0.016, len(force_commands)
    assert max(abs(v) for v in force_commands) > 1.0

    # The session is listed with mode identification, and its recording holds the 1 kHz samples.
    sid = done["session_ids"][0]
    s = therapist.get(f"/api/sessions/{sid}").json()
    assert s["mode"] == "identification" and s["device_kind"] == "pneumatic" and s["state"] == "stopped", s
    listed = therapist.get("/api/sessions", params={"patient_id": backend.patient_id}).json()
    assert sid in {s["id"] for s in listed if s["mode"] == "identification"}
    rec = open_recording(next(backend.data_dir.rglob(f"{sid}.mcap")))
    assert sum(1 for _ in rec.frames("samples")) > 0
    # What the session ran with, for its review: the configuration, the force gain, the design.
    excitation = therapist.get(f"/api/sessions/{sid}/identification").json()
    assert excitation["configuration"] == {"label": "2", "angles_deg": [90.0, 50.0, -90.0]}, excitation
    assert excitation["force_gain_kp"] == 10.0 and excitation["duration_s"] == DURATION_S and excitation["source"] == "recording"
    assert excitation["design"]["peak_force_N"] > 1.0 and excitation["run"]["identification_id"] == done["id"]

    # The rig is back in its admittance set-up, so an admittance session can follow.
    rig = next(d for d in therapist.get("/api/devices").json() if d["id"] == "rig-1")
    assert rig["info"]["setup"]["name"] == "admittance" and rig["busy_session_id"] is None


def test_a_run_waits_for_the_pose_and_a_stop_during_its_excitation_fails_it_keeping_its_recording(backend, device_process):
    therapist = backend.client
    device_process("rig-2", kind="pneumatic")
    # As on a real rig: nothing moves until the therapist confirms the leg is set to the angles.
    r = therapist.post(_run_url(backend), json={"device_id": "rig-2", "configurations": [1, 2], "duration_s": DURATION_S,
                                                "confirm_pose": True})
    assert r.status_code == 202, r.text
    run_id = r.json()["id"]
    stop_url, confirm_url = f"/api/identifications/{run_id}/stop", f"/api/identifications/{run_id}/confirm-pose"
    _wait_progress(backend, run_id, lambda p: p["stage"] == "confirm-pose")
    viewer = backend.login("viewer")  # may neither confirm nor stop (E-STOP is the session's, for everyone)
    assert viewer.post(confirm_url).status_code in (403, 404)
    assert viewer.post(stop_url).status_code in (403, 404)
    row = _row(backend, run_id)  # still waiting all this while, nothing started
    assert row["progress"]["stage"] == "confirm-pose" and row["session_ids"] == [], row
    confirmed = therapist.post(confirm_url)
    assert confirmed.status_code == 200, confirmed.text
    assert therapist.post(confirm_url).status_code == 409  # not waiting now
    progress = _wait_progress(backend, run_id, lambda p: p["stage"] == "exciting" and p["fraction"] > 0.1)
    session_id = progress["session_id"]

    # The stop answers once the run has ended: failed, with who stopped it and where.
    stopped = therapist.post(stop_url)
    assert stopped.status_code == 200, stopped.text
    done = stopped.json() if stopped.json()["status"] != "running" else _wait_done(backend, run_id)[0]
    assert done["status"] == "failed", done
    assert done["error"] == ("stopped by therapist during configuration 1 (record 1 of 2): its excitation was stopped; "
                             "its 1 session recording is kept"), done["error"]
    assert done["session_ids"] == [session_id] and done["result"]["device"]["device_id"] == "rig-2"
    assert therapist.post(stop_url).status_code == 409  # nothing left to stop
    session = therapist.get(f"/api/sessions/{session_id}").json()
    assert session["mode"] == "identification" and session["state"] == "stopped", session
    assert session["stop_reason"] == "stopped by therapist", session
    rec = open_recording(next(backend.data_dir.rglob(f"{session_id}.mcap")))
    assert rec.summary()["frames"] > 0 and sum(1 for _ in rec.frames("samples")) > 0
