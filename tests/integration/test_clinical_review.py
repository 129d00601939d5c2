"""Clinical summaries and a patient's progress over real sessions of each device kind.

One short session per kind on one backend, one device node at a time. The
summary's numbers are checked against figures computed here from the MCAP
file read with the ``mcap`` package (its JSON channels, which carry every
value by name), not through ``backend.recording.reader``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from sqlalchemy import select

from backend.database.core import Database
from backend.review.clinical import SUMMARY_VERSION
from backend.session.models import SessionRecord
from hardware.plants.cable_leg import TABLE2_PATIENT, cable_jacobian, gravity_torque
from tests.integration.helpers import start_session

RUN_S = 2.5


def _read_mcap(path: Path) -> dict:
    """State and command frames (by seq) and events from the file's JSON channels."""
    out = {"state": {}, "command": {}, "events": [], "metadata": {}}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for record in reader.iter_metadata():
            if record.name == "rehab.metadata":
                out["metadata"] = {k: json.loads(v) for k, v in record.metadata.items()}
        for _schema, channel, message in reader.iter_messages(topics=["/state", "/command", "/events"]):
            data = json.loads(message.data)
            if channel.topic == "/events":
                out["events"].append(data)
            else:
                out[channel.topic[1:]][data["seq"]] = data
    return out


class Frames:
    """The session window as the summary defines it: state frames from the first command's to the last's."""

    def __init__(self, path: Path):
        raw = _read_mcap(path)
        self.commands = [raw["command"][k] for k in sorted(raw["command"])]
        answered = [c["state_seq"] for c in self.commands]
        lo, hi = min(answered), max(answered)
        self.all_states = raw["state"]
        self.states = [raw["state"][k] for k in sorted(raw["state"]) if lo <= k <= hi]
        self.events = raw["events"]
        self.metadata = raw["metadata"]

    def col(self, name: str) -> np.ndarray:
        return np.array([s.get(name, math.nan) for s in self.states])

    @property
    def duration_s(self) -> float:
        return (self.states[-1]["t_ns"] - self.states[0]["t_ns"]) * 1e-9

    @property
    def lost_frames(self) -> int:
        seqs = sorted(self.all_states)
        return int(sum(b - a - 1 for a, b in zip(seqs, seqs[1:]) if b - a > 1))

    def event_counts(self) -> dict[str, int]:
        counts: dict[str, int] = {}
        for e in self.events:
            counts[e["kind"]] = counts.get(e["kind"], 0) + 1
        return counts


def _approx(value):
    return pytest.approx(value, rel=1e-9, abs=1e-9)


def _run(backend, body: dict | None = None, *, pneumatic: bool = False) -> str:
    if pneumatic:
        s = start_session(backend, trajectory={"kind": "sine", "amplitude_m": 0.02, "frequency_hz": 0.5})
    else:
        r = backend.client.post("/api/sessions", json=body)
        assert r.status_code == 201, r.text
        s = r.json()
    time.sleep(RUN_S)
    stopped = backend.client.post(f"/api/sessions/{s['id']}/stop").json()
    assert stopped["state"] == "stopped", stopped["stop_reason"]
    return s["id"]


def _stored(backend, session_id: str, timeout_s: float = 60.0) -> dict:
    """The summary the backend stored on the row when the session ended."""
    db = Database(backend.database_url)
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with db.session() as s:
                row = s.scalars(select(SessionRecord).where(SessionRecord.id == session_id)).one()
                if row.clinical_summary is not None:
                    return row.clinical_summary
            time.sleep(0.2)
    finally:
        db.dispose()
    raise AssertionError(f"no clinical summary stored for {session_id}; backend log:\n{backend.log_text()[-3000:]}")


def _check_common(summary: dict, frames: Frames, kind: str) -> None:
    assert summary["device_kind"] == kind and summary["version"] == SUMMARY_VERSION
    assert summary["duration_s"] == _approx(frames.duration_s)
    assert summary["headline"]["duration_s"] == _approx(frames.duration_s)
    assert summary["window"]["state_frames"] == len(frames.states)
    assert summary["window"]["commands"] == len(frames.commands)
    assert summary["events"] == frames.event_counts()
    assert summary["events"]["start"] == 1 and summary["events"]["stop"] == 1
    assert summary["safety"]["lost_frames"] == frames.lost_frames == summary["headline"]["lost_frames"]
    assert summary["safety"]["frames"] == len(frames.all_states)
    assert isinstance(summary["safety"]["live_rejected"], dict) and "stale" in summary["safety"]["live_rejected"]


def _check_pneumatic(summary: dict, frames: Frames) -> None:
    x_mm = frames.col("x_m") * 1e3
    stroke = summary["range_of_motion"]["stroke"]
    assert stroke["reached_min_mm"] == _approx(x_mm.min()) and stroke["reached_max_mm"] == _approx(x_mm.max())
    assert stroke["planned_source"] == "trajectory" and stroke["planned_span_mm"] == _approx(40.0)
    force = np.abs(frames.col("force_N"))
    effort = summary["effort"]["interaction_force"]
    assert effort["peak_abs_N"] == _approx(force.max()) and effort["mean_abs_N"] == _approx(force.mean())
    by_seq = {s["seq"]: s for s in frames.states}
    err = np.array([by_seq[c["state_seq"]]["x_m"] - c["x_c_m"] for c in frames.commands if c["state_seq"] in by_seq])
    rms_mm = math.sqrt(np.mean(err**2)) * 1e3
    assert summary["tracking"]["piston_position"]["rms_mm"] == _approx(rms_mm)
    assert summary["headline"]["tracking_error_rms_mm"] == _approx(rms_mm)
    assert summary["emg"] is None and summary["shares"] is None


def _check_knee(summary: dict, frames: Frames, emg_review: dict) -> None:
    angle = np.degrees(frames.col("knee_angle_rad"))
    knee = summary["range_of_motion"]["knee"]
    assert knee["reached_min_deg"] == _approx(angle.min()) and knee["reached_max_deg"] == _approx(angle.max())
    # active-assisted: planned is the enforced range, the patient's (0..135 deg) narrowed to the device's
    lo, hi = np.degrees(frames.metadata["limits"]["knee_rom_rad"])
    assert knee["planned_source"] == "patient_limits" and (knee["planned_min_deg"], knee["planned_max_deg"]) == (_approx(lo), _approx(hi))
    assert 0.0 <= lo < hi <= 135.0
    sea, muscle = frames.col("sea_torque_N_m"), frames.col("muscle_torque_N_m")
    exo = summary["effort"]["exo_torque"]
    assert exo["peak_abs_N_m"] == _approx(np.abs(sea).max()) and exo["mean_abs_N_m"] == _approx(np.abs(sea).mean())
    assert summary["effort"]["muscle_torque"]["peak_abs_N_m"] == _approx(np.abs(muscle).max())
    share = 100 * np.abs(sea).sum() / (np.abs(sea).sum() + np.abs(muscle).sum())
    assert summary["shares"]["assistance_share_pct"] == _approx(share) == summary["headline"]["assistance_share_pct"]
    carriage = (frames.col("motor_position_m") - frames.col("x_m_command_m")) * 1e3
    assert summary["tracking"]["carriage"]["rms_mm"] == _approx(math.sqrt(np.mean(carriage**2)))
    assert summary["tracking"]["knee_angle"] is None  # active-assisted: the knee is its own reference
    # EMG in volts, the review's own figures, not normalised
    assert summary["emg_normalisation"] == "none" and summary["emg"]["unit"] == "V"
    for channel in emg_review["channels"]:
        assert summary["emg"]["channels"][channel["name"]]["rms_V"] == _approx(channel["rms"])
        assert summary["headline"][f"emg_{channel['name']}_rms_V"] == _approx(channel["rms"])


def _check_cable(summary: dict, frames: Frames) -> None:
    hip = -np.degrees(frames.col("theta_hip_rad"))  # flexion positive
    knee = np.degrees(frames.col("theta_knee_rad"))
    rom = summary["range_of_motion"]
    assert rom["hip"]["reached_min_deg"] == _approx(hip.min()) and rom["hip"]["reached_max_deg"] == _approx(hip.max())
    assert rom["knee"]["reached_span_deg"] == _approx(knee.max() - knee.min())
    # active-resistive: planned is the enforced range (the patient's, hip flexion positive)
    (hip_lo, hip_hi), (knee_lo, knee_hi) = np.degrees(frames.metadata["limits"]["rom_rad"])
    assert rom["knee"]["planned_source"] == "patient_limits" and rom["knee"]["planned_max_deg"] == _approx(knee_hi)
    assert (rom["hip"]["planned_min_deg"], rom["hip"]["planned_max_deg"]) == (_approx(-hip_hi), _approx(-hip_lo))
    # Cable torque B(theta) f of each command, and the law's estimate of the patient's torque (eq. 14, no tau_m).
    by_seq = {s["seq"]: s for s in frames.states}
    leg = TABLE2_PATIENT
    tau_cable, opposed = [], []  # opposed: (torque vector, hip, knee) per step
    previous = None
    for c in frames.commands:
        state = by_seq.get(c["state_seq"])
        f_cmd = np.array([c[f"f{i}_N"] for i in range(1, 5)])
        if state is not None:
            theta = np.array([state["theta_hip_rad"], state["theta_knee_rad"]])
            tc = cable_jacobian(theta) @ f_cmd
            tau_cable.append(tc)
            if previous is not None and previous[0]["seq"] == c["seq"] - 1:
                p = previous[1]
                tp_, wp = np.array([p["theta_hip_rad"], p["theta_knee_rad"]]), np.array([p["omega_hip_rad_per_s"], p["omega_knee_rad_per_s"]])
                f_applied = np.array([state[f"f{i}_N"] for i in range(1, 5)])
                tau_p = (np.array([state["tau_net_hip_Nm"], state["tau_net_knee_Nm"]])
                         + np.array([leg.C1_Nms_per_rad, leg.C2_Nms_per_rad]) * wp
                         + np.array([leg.K1_Nm_per_rad, leg.K2_Nm_per_rad]) * tp_
                         + gravity_torque(tp_) - cable_jacobian(tp_) @ f_applied)
                prev_tc = previous[2]  # tau_p_hat(k) is the torque of step k-1: against that step's cables
                opposed.append((tau_p @ prev_tc < 0, tau_p[0] * prev_tc[0] < 0, tau_p[1] * prev_tc[1] < 0))
        previous = (c, state, tc) if state is not None else None
    tau_cable = np.abs(np.array(tau_cable))
    effort = summary["effort"]
    assert effort["cable_torque_hip"]["peak_abs_N_m"] == _approx(tau_cable[:, 0].max())
    assert effort["cable_torque_knee"]["mean_abs_N_m"] == _approx(tau_cable[:, 1].mean())
    share, share_hip, share_knee = 100 * np.mean(np.array(opposed), axis=0)
    assert summary["shares"]["opposition_share_pct"] == _approx(share) == summary["headline"]["opposition_share_pct"]
    assert summary["shares"]["opposition_share_hip_pct"] == _approx(share_hip)
    assert summary["shares"]["opposition_share_knee_pct"] == _approx(share_knee)
    assert share > 90  # Fig. 6c-d: the cables oppose the patient almost all the time
    tension = np.stack([frames.col(f"f{i}_N") for i in range(1, 5)])
    assert effort["cable_tension"]["peak_abs_N"] == _approx(tension.max())
    assert summary["tracking"] == {"hip_angle": None, "knee_angle": None}  # resistive: no reference motion


def test_clinical_summaries_match_the_recordings_and_make_the_patients_progress(backend, start_device):
    ids: dict[str, str] = {}
    node = start_device("rig-1")
    ids["pneumatic"] = _run(backend, pneumatic=True)
    node.stop()
    node = start_device("exo-1", kind="knee_exo", patient="swing:3.8:0.5")
    ids["knee_exo"] = _run(backend, {"patient_id": backend.patient_id, "device_id": "exo-1", "mode": "active-assisted"})
    node.stop()
    start_device("cable-1", kind="cable")
    ids["cable"] = _run(backend, {"patient_id": backend.patient_id, "device_id": "cable-1", "mode": "active-resistive"})

    recordings = backend.data_dir / "recordings"
    for kind, session_id in ids.items():
        stored = _stored(backend, session_id)  # computed when the session ended, not on first read
        r = backend.client.get(f"/api/sessions/{session_id}/clinical-summary")
        assert r.status_code == 200, r.text
        summary = r.json()
        assert summary == stored
        frames = Frames(recordings / f"{session_id}.mcap")
        _check_common(summary, frames, kind)
        if kind == "pneumatic":
            _check_pneumatic(summary, frames)
        elif kind == "knee_exo":
            _check_knee(summary, frames, backend.client.get(f"/api/sessions/{session_id}/emg/summary").json())
        else:
            _check_cable(summary, frames)

    # Progress: the three ended sessions, oldest first, read from the rows (the files may be gone).
    for path in recordings.glob("*.mcap"):
        path.rename(path.with_suffix(".moved"))
    r = backend.client.get(f"/api/patients/{backend.patient_id}/progress")
    assert r.status_code == 200, r.text
    progress = r.json()
    assert [p["session_id"] for p in progress] == list(ids.values())
    assert [p["device_kind"] for p in progress] == ["pneumatic", "knee_exo", "cable"]
    assert [p["device_id"] for p in progress] == ["rig-1", "exo-1", "cable-1"]
    assert [p["mode"] for p in progress] == ["active-assisted", "active-assisted", "active-resistive"]
    for p in progress:
        assert p["summary_error"] is None and p["state"] == "stopped"
        assert p["metrics"] == backend.client.get(f"/api/sessions/{p['session_id']}/clinical-summary").json()["headline"]
    assert progress[0]["metrics"]["tracking_error_rms_mm"] is not None
    assert progress[1]["metrics"]["emg_rectus_femoris_rms_V"] > 0
    assert progress[2]["metrics"]["opposition_share_pct"] > 90
    assert sorted(progress, key=lambda p: p["started_at"]) == progress
    assert backend.login("therapist2").get(f"/api/patients/{backend.patient_id}/progress").status_code == 404
