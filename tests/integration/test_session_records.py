"""Sessions belong to a patient and a therapist, are audited, and the backend's
log holds no secrets."""

from __future__ import annotations

import time

from tests.conftest import PASSWORD
from tests.integration.helpers import start_session
from tests.integration.stream_watcher import StreamWatcher


def _count(admin, action: str) -> int:
    return admin.get("/api/audit", params={"action": action, "limit": 1}).json()["total"]


def test_session_actions_are_audited_once_and_logs_hold_no_secrets(backend, start_device):
    start_device()
    admin = backend.login("admin")
    s = start_session(backend)
    assert s["patient_id"] == backend.patient_id and s["therapist_id"] == backend.user_ids["therapist"]
    assert _count(admin, "session.start") == 1
    watcher = StreamWatcher(backend.url, backend.client, s["id"])
    try:
        assert _count(admin, "session.watch") == 1  # each stream opened on a live session
    finally:
        watcher.close()
    backend.client.post(f"/api/sessions/{s['id']}/stop")
    assert _count(admin, "session.stop") == 1
    s2 = start_session(backend)
    backend.login("viewer").post(f"/api/sessions/{s2['id']}/estop")  # not shared with this viewer: 404
    assert _count(admin, "session.estop") == 0
    backend.client.post(f"/api/sessions/{s2['id']}/estop")
    assert _count(admin, "session.estop") == 1
    assert backend.client.post("/api/devices/rig-1/rearm").status_code == 200
    assert _count(admin, "device.rearm") == 1
    # the finished sessions are in the database and the patient's timeline
    time.sleep(0.3)
    timeline = backend.client.get(f"/api/patients/{backend.patient_id}/timeline").json()
    assert [t["session_id"] for t in timeline if t["kind"] == "session"] == [s2["id"], s["id"]]
    assert backend.client.get(f"/api/sessions/{s['id']}").json()["state"] == "stopped"
    # The access log line is written once the response has gone out: wait for it.
    deadline = time.monotonic() + 5.0
    while "GET /api/sessions/{session_id}" not in (log := backend.log_text()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert "GET /api/sessions/{session_id}" in log  # the access log is there, as route templates
    for secret in (PASSWORD, "Test Patient", "1970-05-01", *[c.cookies.get("rehab_session") for c in (backend.client, admin)]):
        assert secret not in log, secret


def test_a_sessions_stroke_is_the_patients_narrowed_to_the_device(backend, start_device):
    start_device()
    limits = backend.client.get(f"/api/patients/{backend.patient_id}").json()["limits"]
    r = backend.client.put(f"/api/patients/{backend.patient_id}/limits", json={**limits, "stroke_m": [-0.02, 0.03]})
    assert r.status_code == 200
    body = {
        "patient_id": backend.patient_id,
        "device_id": "rig-1",
        "mode": "active-assisted",
        "gains": {"K_ad_N_per_m": 15000.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0},
        "trajectory": {"kind": "sine", "amplitude_m": 0.05, "frequency_hz": 0.2},
    }
    r = backend.client.post("/api/sessions", json=body)
    assert r.status_code == 422 and "stroke range" in r.json()["detail"][0]["msg"]
    assert backend.client.get("/api/devices/rig-1").json()["busy_session_id"] is None


def _capture(backend, topics):
    """Collect the raw payloads published on the device's topics, by sequence number."""
    import zenoh

    from hardware.protocol import keys
    from hardware.protocol.frames import decode
    from hardware.zenoh_config import make_config

    session = zenoh.open(make_config(mode="peer", connect=[backend.zenoh_endpoint]))
    seen: dict[str, dict[int, bytes]] = {t: {} for t in topics}

    def make(topic):
        def on_sample(sample):
            raw = sample.payload.to_bytes()
            seen[topic][decode(raw).seq] = raw
        return on_sample

    subs = [session.declare_subscriber(keys.device_key(backend.site, "rig-1", t), make(t)) for t in topics]
    time.sleep(1.0)  # let the subscriptions reach the publishers
    return session, subs, seen


def test_recording_gives_back_the_published_frames_bit_for_bit_and_is_reviewable(backend, start_device):
    from backend.recording.reader import open_recording

    start_device()
    watcher, _subs, seen = _capture(backend, ("state", "command"))
    try:
        s = start_session(backend, trajectory={"kind": "sine", "amplitude_m": 0.02, "frequency_hz": 0.5})
        time.sleep(3.0)
        backend.client.post(f"/api/sessions/{s['id']}/stop")
        time.sleep(0.3)
    finally:
        watcher.close()
    path = backend.data_dir / "recordings" / f"{s['id']}.mcap"
    recording = open_recording(path)
    for kind in ("state", "command"):
        frames = list(recording.frames(kind))
        assert len(frames) > 150, kind
        seqs = [f.seq for f, _ in frames]
        for frame, raw in frames:
            assert seen[kind][frame.seq] == raw, (kind, frame.seq)
        published = [q for q in seen[kind] if seqs[0] <= q <= seqs[-1]]
        assert len(published) == len(frames), kind  # nothing published in the window is missing
    assert not recording.truncated
    read = backend.client.get(f"/api/sessions/{s['id']}").json()
    assert read["recording"]["available"]
    summary = backend.client.get(f"/api/sessions/{s['id']}/recording/summary").json()
    # the recorder listens from just before the worker starts: a little more than the 3 s run
    assert 2.5 < summary["duration_s"] < 6.0 and summary["lost_frames"] == 0 and summary["tracking_error_rms_mm"] < 5
    series = backend.client.get(f"/api/sessions/{s['id']}/recording/series", params={"channels": "x_m,x_c_m,u_c_N", "max_points": 100}).json()
    assert len(series["t_s"]) == 100 and series["channels"]["x_m"]["unit"] == "m"
    kinds = [e["kind"] for e in backend.client.get(f"/api/sessions/{s['id']}/recording/events").json()]
    assert kinds[0] == "start" and kinds[-1] == "stop"
    csv_text = backend.client.get(f"/api/sessions/{s['id']}/export.csv").text
    assert csv_text.count("\n") == summary["frames"] + 1
    mcap = backend.client.get(f"/api/sessions/{s['id']}/recording.mcap")
    assert mcap.status_code == 200 and mcap.content == path.read_bytes()
    admin = backend.login("admin")
    for action in ("session.review", "session.export.csv", "session.export.mcap"):
        assert _count(admin, action) == 1, action
    assert backend.login("therapist2").get(f"/api/sessions/{s['id']}/recording/summary").status_code == 404


def test_a_worker_killed_mid_session_leaves_a_readable_recording_short_by_at_most_a_second(backend, start_device):
    import signal
    import subprocess

    from backend.recording.reader import open_recording

    start_device()
    watcher, _subs, seen = _capture(backend, ("state",))
    try:
        s = start_session(backend)
        time.sleep(3.0)
        # The session's worker and recorder are the fork server's children, so
        # grandchildren of the backend: kill every descendant.
        descendants, parents = [], [str(backend.process.pid)]
        while parents:
            found = subprocess.run(["pgrep", "-P", ",".join(parents)], capture_output=True, text=True).stdout.split()
            descendants += found
            parents = found
        assert len(descendants) >= 2, "no session worker process"
        killed_at = time.time_ns()
        for pid in descendants:
            os_kill(int(pid), signal.SIGKILL)
        time.sleep(1.0)
    finally:
        watcher.close()
    recording = open_recording(backend.data_dir / "recordings" / f"{s['id']}.mcap")
    frames = [f for f, _ in recording.frames("state")]
    assert recording.truncated
    published_before_kill = [seq for seq, raw in seen["state"].items() if frames[0].seq <= seq and _t_ns(raw) <= killed_at]
    missing_s = (len(published_before_kill) - len(frames)) * 0.016
    assert len(frames) > 100 and missing_s <= 1.0, missing_s
    # the backend saw its worker die and says so
    time.sleep(0.5)
    assert backend.client.get(f"/api/sessions/{s['id']}").json()["state"] == "faulted"


def os_kill(pid: int, sig) -> None:
    import os

    os.kill(pid, sig)


def _t_ns(raw: bytes) -> int:
    from hardware.protocol.frames import decode

    return decode(raw).t_ns
