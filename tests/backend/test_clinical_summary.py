"""The clinical summary of recordings written like a session's, and the review routes over them:
the summary's numbers, the progress over visits (stored, read once), access, audit and bad input."""

from __future__ import annotations

import json
import math
import uuid
from datetime import timedelta

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.assist.controller import PassiveTrajectory
from backend.config import Settings
from backend.recording.reader import open_recording
from backend.recording.writer import SessionRecorder
from backend.review.clinical import HEADLINE_KEYS, SUMMARY_VERSION, clinical_summary
from backend.session.models import SessionRecord
from backend.timeutil import utcnow
from backend.user.schemas import UserCreate
from backend.user.service import create_user
from hardware.plants.cable_leg import ReferenceMotion
from hardware.protocol.frames import CommandFrame, StateFlags, StateFrame, encode
from hardware.protocol.schemas import COMMAND_SCHEMAS, STATE_SCHEMAS
from tests.conftest import PASSWORD, USERS, free_port

T0_NS = 1_700_000_000_000_000_000
PERIOD_S = 0.01


def write_recording(path, kind: str, metadata: dict, states, commands, events=()) -> str:
    """A recording as a session writes it: ``states`` are ``(seq, flags, values)`` every
    ``PERIOD_S``, ``commands`` ``(seq, state_seq, values)``, ``events`` ``(kind, fields)``."""
    with SessionRecorder(path, session_id=str(uuid.uuid4()), device_id=f"{kind}-1", device_kind=kind,
                         state_channels=STATE_SCHEMAS[kind], command_channels=COMMAND_SCHEMAS[kind],
                         metadata={"device_kind": kind, "period_s": PERIOD_S, **metadata}, fsync=False) as rec:
        rec.event("start", T0_NS, period_s=PERIOD_S)
        by_state = {}
        for c in commands:
            by_state.setdefault(c[1], []).append(c)
        for seq, flags, values in states:
            frame = StateFrame(seq, T0_NS + seq * 10_000_000, flags, 0, tuple(values))
            rec.state(frame, encode(frame), frame.t_ns)
            for cseq, sseq, cvalues in by_state.get(seq, []):
                command = CommandFrame(cseq, frame.t_ns + 1000, 1, sseq, 0, tuple(cvalues))
                rec.command(command, encode(command), command.t_ns)
        for kind_, fields in events:
            rec.event(kind_, T0_NS + 1, **fields)
        rec.event("stop", T0_NS + 10**10, reason="stopped by user")
    return str(path)


def _values(kind: str, **named) -> list[float]:
    return [float(named.get(name, 0.0)) for name in STATE_SCHEMAS[kind].names]


def _json_ready(summary: dict) -> None:
    json.dumps(summary, allow_nan=False)  # no NaN or infinity anywhere


# -- the pure summary ----------------------------------------------------------------------------
def pneumatic_recording(path) -> str:
    """Frames 1..300; commands answer 11..280 (x_c = x + 1 mm); 150-151 lost; a NaN force at 200."""
    states = []
    for seq in range(1, 301):
        if seq in (150, 151):
            continue
        inside = 11 <= seq <= 280
        x = 0.02 * math.sin(2 * math.pi * 0.5 * seq * PERIOD_S) if inside else 0.09  # outside: not the session's
        force = math.nan if seq == 200 else 30.0 * math.cos(seq / 7.0)
        flags = StateFlags.COMMAND_ACTIVE if inside else StateFlags.SAFE_STATE
        states.append((seq, flags, _values("pneumatic", x_m=x, force_N=force if inside else 900.0, p1_Pa=2e5, p2_Pa=2e5)))
    xs = {s[0]: s[2][0] for s in states}
    commands = [(k + 1, seq, (0.0, xs[seq] + 0.001)) for k, seq in enumerate(s for s in range(11, 281) if s in xs)]
    meta = {"mode": "active-assisted", "trajectory": {"kind": "sine", "amplitude_m": 0.02, "frequency_hz": 0.5},
            "limits": {"x_c_m": [-0.1, 0.1], "max_force_N": 300.0}, "gains": {"K_ad_N_per_m": 15000.0}}
    return write_recording(path, "pneumatic", meta, states, commands, events=[("gain_change", {"K_ad_N_per_m": 1.0})] * 2)


def test_pneumatic_summary_over_the_session_window(tmp_path):
    recording = open_recording(pneumatic_recording(tmp_path / "p.mcap"))
    s = clinical_summary(recording, live_stats={"rejected": {"stale": 3, "nan": 1}, "missed_deadlines": 2})
    _json_ready(s)
    assert s["version"] == SUMMARY_VERSION and s["device_kind"] == "pneumatic" and s["mode"] == "active-assisted"
    assert s["duration_s"] == pytest.approx(269 * PERIOD_S) and s["recording_duration_s"] == pytest.approx(299 * PERIOD_S)
    assert s["window"] == {"first_state_seq": 11, "last_state_seq": 280, "state_frames": 268, "commands": 268}
    x_mm = [1e3 * 0.02 * math.sin(2 * math.pi * 0.5 * q * PERIOD_S) for q in range(11, 281) if q not in (150, 151)]
    stroke = s["range_of_motion"]["stroke"]
    assert stroke["reached_min_mm"] == pytest.approx(min(x_mm)) and stroke["reached_max_mm"] == pytest.approx(max(x_mm))
    assert (stroke["planned_min_mm"], stroke["planned_max_mm"], stroke["planned_source"]) == (-20.0, 20.0, "trajectory")
    assert (stroke["allowed_min_mm"], stroke["allowed_max_mm"], stroke["allowed_source"]) == (-100.0, 100.0, "patient_limits")
    assert stroke["span_of_planned_pct"] == pytest.approx(100 * (max(x_mm) - min(x_mm)) / 40.0)
    forces = [abs(30.0 * math.cos(q / 7.0)) for q in range(11, 281) if q not in (150, 151, 200)]
    force = s["effort"]["interaction_force"]
    assert force["peak_abs_N"] == pytest.approx(max(forces)) and force["mean_abs_N"] == pytest.approx(np.mean(forces))
    assert force["samples"] == len(forces)  # the NaN sample left out, the 900 N outside the session too
    assert s["tracking"]["piston_position"]["rms_mm"] == pytest.approx(1.0)
    assert s["events"] == {"start": 1, "gain_change": 2, "stop": 1}
    safety = s["safety"]
    assert safety["lost_frames"] == 2 and safety["non_finite_frames"] == 1 and safety["frames"] == 298
    assert safety["safe_state_frames"] == 0 and safety["live_rejected"] == {"stale": 3, "nan": 1}
    assert safety["live_missed_deadlines"] == 2 and not safety["truncated"]
    assert tuple(s["headline"]) == HEADLINE_KEYS["pneumatic"]
    assert s["headline"]["tracking_error_rms_mm"] == pytest.approx(1.0) and s["headline"]["lost_frames"] == 2
    assert s["emg"] is None and s["emg_normalisation"] is None and s["shares"] is None


def knee_recording(path, *, mode: str, muscle_N_m: float) -> str:
    """A passive swing followed at +0.01 rad; SEA torque 1 N m, muscle ``muscle_N_m``; carriage 2 mm behind."""
    swing = PassiveTrajectory(1.0, 0.3, 0.35)
    states, commands = [], []
    for seq in range(1, 301):
        t = (seq - 6) * PERIOD_S  # the loop's t: command 1 answers state 6
        angle = (swing.at(t)[0] if seq >= 6 else 0.0) + 0.01
        states.append((seq, 0, _values("knee_exo", knee_angle_rad=angle, sea_torque_N_m=1.0, muscle_torque_N_m=muscle_N_m,
                                       motor_position_m=0.012, x_m_command_m=0.010)))
        if seq >= 6:
            commands.append((seq - 5, seq, (0.01, 1.0, 0.0)))
    assist = {"w_f_rad_s": 10.0, "delta": 0.3, "alpha": 0.9, "beta_s": -0.01, "frequency_rad_s": 1.0, "amplitude_rad": 0.3,
              "mean_rad": 0.35}
    meta = {"mode": mode, "assist": assist, "limits": {"knee_rom_rad": [0.0, 1.6], "max_torque_N_m": 60.0}}
    return write_recording(path, "knee_exo", meta, states, commands)


def test_knee_passive_summary_tracks_the_swing_and_shares_the_torque(tmp_path):
    recording = open_recording(knee_recording(tmp_path / "k.mcap", mode="passive", muscle_N_m=-3.0))
    s = clinical_summary(recording, emg_unavailable="this session has no EMG in its recording")
    _json_ready(s)
    knee = s["range_of_motion"]["knee"]
    assert knee["planned_source"] == "trajectory"
    assert (knee["planned_min_deg"], knee["planned_max_deg"]) == (pytest.approx(math.degrees(0.05)), pytest.approx(math.degrees(0.65)))
    assert (knee["allowed_min_deg"], knee["allowed_max_deg"]) == (0.0, pytest.approx(math.degrees(1.6)))
    # The reference at the loop's time: the angle is 0.01 rad off it all along.
    assert s["tracking"]["knee_angle"]["rms_deg"] == pytest.approx(math.degrees(0.01))
    assert s["tracking"]["carriage"]["rms_mm"] == pytest.approx(2.0)
    assert s["effort"]["exo_torque"]["peak_abs_N_m"] == 1.0 and s["effort"]["muscle_torque"]["mean_abs_N_m"] == 3.0
    assert s["shares"]["assistance_share_pct"] == pytest.approx(25.0)  # 1 of 1 + 3 N m
    assert s["shares"]["assisting_time_pct"] == 0.0  # the two torques push against each other
    assert s["emg"] is None and s["emg_normalisation"] == "none"
    assert any("no EMG" in n for n in s["notes"])
    assert tuple(s["headline"]) == HEADLINE_KEYS["knee_exo"] and s["headline"]["emg_rectus_femoris_rms_V"] is None


def test_knee_active_summary_without_muscle_torque_says_so(tmp_path):
    recording = open_recording(knee_recording(tmp_path / "k.mcap", mode="active-assisted", muscle_N_m=0.0))
    emg = {"channels": [{"name": "rectus_femoris", "rms": 1e-4, "peak_envelope": 2e-4, "mean_envelope": 5e-5}], "fs_hz": 1000.0}
    s = clinical_summary(recording, emg=emg)
    knee = s["range_of_motion"]["knee"]
    assert knee["planned_source"] == "patient_limits" and knee["planned_max_deg"] == pytest.approx(math.degrees(1.6))
    assert s["tracking"]["knee_angle"] is None  # the active modes have no reference angle
    assert s["shares"]["assistance_share_pct"] is None and s["effort"]["muscle_torque"] is None
    assert any("muscle torque" in n for n in s["notes"])
    assert s["emg"]["channels"]["rectus_femoris"] == {"rms_V": 1e-4, "peak_envelope_V": 2e-4, "mean_envelope_V": 5e-5}
    assert s["headline"]["emg_rectus_femoris_rms_V"] == 1e-4 and s["headline"]["emg_vastus_medialis_rms_V"] is None


def cable_recording(path, *, mode: str, resist: dict | None = None) -> str:
    """The leg exactly on eq. 43's reference at the controller's t = k T (k = command number - 1)."""
    reference = ReferenceMotion()
    states, commands = [], []
    for seq in range(1, 201):
        k = seq - 4
        (t1, t2), (w1, w2), _ = reference.at(max(k, 0) * PERIOD_S)
        states.append((seq, 0, _values("cable", t_s=seq * PERIOD_S, theta_hip_rad=t1, theta_knee_rad=t2, omega_hip_rad_per_s=w1,
                                       omega_knee_rad_per_s=w2, f1_N=5.0, f2_N=6.0, f3_N=7.0, f4_N=8.0)))
        if k >= 0:
            commands.append((k + 1, seq, (5.0, 6.0, 7.0, 8.0)))
    rom = [[math.radians(-120.0), math.radians(20.0)], [0.0, math.radians(135.0)]]
    meta = {"mode": mode, "resist": resist or {}, "limits": {"rom_rad": rom, "f_min_N": 0.1, "f_max_N": 100.0}, "calibration_id": None}
    return write_recording(path, "cable", meta, states, commands)


def test_cable_summary_tracks_the_reference_in_passive_mode_and_names_its_ranges(tmp_path):
    s = clinical_summary(open_recording(cable_recording(tmp_path / "c.mcap", mode="passive")))
    _json_ready(s)
    hip, knee = s["range_of_motion"]["hip"], s["range_of_motion"]["knee"]
    # Clinical convention: hip flexion positive (the robot's theta_hip swings 0 -> -60 deg).
    assert (hip["planned_min_deg"], hip["planned_max_deg"], hip["planned_source"]) == (0.0, pytest.approx(60.0), "trajectory")
    assert (knee["planned_min_deg"], knee["planned_max_deg"]) == (0.0, pytest.approx(45.0))
    assert (hip["allowed_min_deg"], hip["allowed_max_deg"]) == (pytest.approx(-20.0), pytest.approx(120.0))
    assert 0.0 <= hip["reached_min_deg"] < hip["reached_max_deg"] <= 60.0 + 1e-9
    assert s["tracking"]["hip_angle"]["rms_deg"] == pytest.approx(0.0, abs=1e-9)
    assert s["tracking"]["knee_angle"]["rms_deg"] == pytest.approx(0.0, abs=1e-9)
    assert s["effort"]["cable_tension"]["peak_abs_N"] == 8.0
    assert s["effort"]["cable_torque_hip"]["samples"] == 197 and s["shares"]["samples"] <= 2 * 196
    assert tuple(s["headline"]) == HEADLINE_KEYS["cable"]

    s = clinical_summary(open_recording(cable_recording(tmp_path / "r.mcap", mode="active-resistive",
                                                        resist={"hip_rom_deg": [-20.0, 120.0], "knee_rom_deg": None})))
    assert s["range_of_motion"]["hip"]["planned_source"] == "session_settings"
    assert s["range_of_motion"]["knee"]["planned_source"] == "patient_limits"
    assert s["tracking"] == {"hip_angle": None, "knee_angle": None}  # it follows its own delayed state


def test_a_session_that_never_ran_has_an_empty_window(tmp_path):
    path = write_recording(tmp_path / "e.mcap", "pneumatic", {"mode": "passive"},
                           [(q, StateFlags.SAFE_STATE, _values("pneumatic")) for q in range(1, 20)], [])
    s = clinical_summary(open_recording(path))
    _json_ready(s)
    assert s["duration_s"] == 0.0 and s["window"]["state_frames"] == 0
    assert s["range_of_motion"]["stroke"]["reached_span_mm"] is None and any("never ran" in n for n in s["notes"])


# -- the routes ----------------------------------------------------------------------------------
class World:
    def __init__(self, app, tmp):
        self.app, self.tmp = app, tmp
        self.clients: dict[str, TestClient] = {}

    def client(self, name: str) -> TestClient:
        if name not in self.clients:
            c = TestClient(self.app, client=(f"10.0.2.{len(self.clients) + 10}", 50000))
            assert c.post("/api/auth/login", json={"username": name, "password": PASSWORD}).status_code == 200
            self.clients[name] = c
        return self.clients[name]

    def row(self, patient_id: int, path: str | None, *, kind: str, state: str = "stopped", days: int = 0, mode="passive") -> str:
        sid = str(uuid.uuid4())
        with self.app.state.db.session() as db:
            db.add(SessionRecord(id=sid, patient_id=patient_id, therapist_id=1, device_id=f"{kind}-1", device_kind=kind, mode=mode,
                                 gains={}, trajectory={}, state=state, recording_path=path,
                                 started_at=utcnow() - timedelta(days=30) + timedelta(days=days)))
            db.commit()
        return sid

    def stored(self, session_id: str):
        with self.app.state.db.session() as db:
            return db.get(SessionRecord, session_id).clinical_summary

    def audits(self, action: str) -> int:
        return self.client("admin").get("/api/audit", params={"action": action}).json()["total"]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("clinical")
    settings = Settings(site=f"c{uuid.uuid4().hex[:8]}", zenoh_listen=[f"tcp/127.0.0.1:{free_port()}"], data_dir=tmp / "data",
                        database_url=f"sqlite:///{tmp / 'rehab.db'}")
    app = create_app(settings)
    with TestClient(app):
        with app.state.db.session() as db:
            for name, role in USERS.items():
                create_user(db, spec=UserCreate(username=name, password=PASSWORD, role=role))
            db.commit()
        w = World(app, tmp)
        body = {"name": "Ada", "birth_date": "1960-02-03", "sex": "female", "height_m": 1.6, "mass_kg": 60}
        therapist = w.client("therapist")
        w.patient = therapist.post("/api/patients", json=body).json()["id"]
        w.empty_patient = therapist.post("/api/patients", json={**body, "name": "Bea"}).json()["id"]
        w.others_patient = w.client("therapist2").post("/api/patients", json={**body, "name": "Cy"}).json()["id"]
        # Added newest first: progress orders by start, not by insertion.
        w.knee = w.row(w.patient, knee_recording(tmp / "k.mcap", mode="passive", muscle_N_m=-3.0), kind="knee_exo", days=2,
                       state="faulted")
        w.pneumatic = w.row(w.patient, pneumatic_recording(tmp / "p.mcap"), kind="pneumatic", days=1, mode="active-assisted")
        w.cable = w.row(w.patient, cable_recording(tmp / "c.mcap", mode="passive"), kind="cable", days=0)
        w.no_file = w.row(w.patient, None, kind="pneumatic", days=3)
        (tmp / "junk.mcap").write_bytes(b"not an mcap file at all")
        w.junk = w.row(w.patient, str(tmp / "junk.mcap"), kind="pneumatic", days=4)
        w.running = w.row(w.patient, cable_recording(tmp / "live.mcap", mode="passive"), kind="cable", days=5, state="running")
        w.elsewhere = w.row(w.others_patient, pneumatic_recording(tmp / "o.mcap"), kind="pneumatic")
        yield w
        for c in w.clients.values():
            c.close()


def test_progress_lists_ended_sessions_oldest_first_and_reads_stored_summaries(world):
    therapist = world.client("therapist")
    assert world.stored(world.pneumatic) is None  # ended before summaries were stored: computed on first read
    before = world.audits("patient.progress.read")
    r = therapist.get(f"/api/patients/{world.patient}/progress")
    assert r.status_code == 200, r.text
    rows = r.json()
    assert [p["session_id"] for p in rows] == [world.cable, world.pneumatic, world.knee, world.no_file, world.junk]
    assert world.running not in [p["session_id"] for p in rows]  # not ended
    assert [p["device_kind"] for p in rows] == ["cable", "pneumatic", "knee_exo", "pneumatic", "pneumatic"]
    assert rows[1]["mode"] == "active-assisted" and rows[2]["state"] == "faulted" and rows[0]["device_id"] == "cable-1"
    for p, kind in zip(rows[:3], ("cable", "pneumatic", "knee_exo")):
        assert p["summary_error"] is None and tuple(p["metrics"]) == HEADLINE_KEYS[kind]
        assert world.stored(p["session_id"])["headline"] == p["metrics"]  # stored on the row
    assert rows[1]["metrics"]["tracking_error_rms_mm"] == pytest.approx(1.0)
    assert rows[2]["metrics"]["assistance_share_pct"] == pytest.approx(25.0)
    assert rows[3]["metrics"] is None and "no recording" in rows[3]["summary_error"]
    assert rows[4]["metrics"] is None and "cannot be read" in rows[4]["summary_error"]
    assert world.audits("patient.progress.read") == before + 1

    # The stored summaries are read, not the recordings again: they may even be gone.
    moved = world.tmp / "p.moved"
    (world.tmp / "p.mcap").rename(moved)
    try:
        again = therapist.get(f"/api/patients/{world.patient}/progress").json()
        assert again == rows
        s = therapist.get(f"/api/sessions/{world.pneumatic}/clinical-summary")
        assert s.status_code == 200 and s.json()["headline"] == rows[1]["metrics"]
    finally:
        moved.rename(world.tmp / "p.mcap")


def test_clinical_summary_route_is_audited_and_refuses_bad_input(world):
    therapist = world.client("therapist")
    before = world.audits("session.review")
    r = therapist.get(f"/api/sessions/{world.cable}/clinical-summary")
    assert r.status_code == 200, r.text
    assert r.json()["device_kind"] == "cable" and r.json()["tracking"]["hip_angle"]["rms_deg"] == pytest.approx(0.0, abs=1e-9)
    assert world.audits("session.review") == before + 1
    # A running session: from its recording so far, not stored.
    assert therapist.get(f"/api/sessions/{world.running}/clinical-summary").status_code == 200
    assert world.stored(world.running) is None
    # An older summary version is recomputed and replaced.
    with world.app.state.db.session() as db:
        db.get(SessionRecord, world.knee).clinical_summary = {"version": 0, "headline": {}}
        db.commit()
    assert therapist.get(f"/api/sessions/{world.knee}/clinical-summary").json()["version"] == SUMMARY_VERSION
    assert world.stored(world.knee)["version"] == SUMMARY_VERSION

    assert therapist.get(f"/api/sessions/{uuid.uuid4()}/clinical-summary").status_code == 404
    assert therapist.get(f"/api/sessions/{world.elsewhere}/clinical-summary").status_code == 404  # not their patient
    assert therapist.get(f"/api/sessions/{world.no_file}/clinical-summary").status_code == 404
    assert therapist.get(f"/api/sessions/{world.junk}/clinical-summary").status_code == 409
    assert world.client("therapist2").get(f"/api/sessions/{world.cable}/clinical-summary").status_code == 404


def test_progress_of_a_patient_without_sessions_is_empty_and_others_are_not_found(world):
    therapist = world.client("therapist")
    r = therapist.get(f"/api/patients/{world.empty_patient}/progress")
    assert r.status_code == 200 and r.json() == []
    assert therapist.get(f"/api/patients/{world.others_patient}/progress").status_code == 404
    assert therapist.get("/api/patients/999999/progress").status_code == 404
    assert therapist.get("/api/patients/0/progress").status_code == 422
    assert world.client("admin").get(f"/api/patients/{world.others_patient}/progress").status_code == 200
