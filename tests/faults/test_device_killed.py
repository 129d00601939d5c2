"""Fault: one device process is killed while three sessions run (one per kind).

Only its session ends, with the lost link as its reason; the other two keep
running. The deadlines they missed meanwhile are printed (a figure, not an
assertion: this VM's own stalls are not the fault's)."""

from __future__ import annotations

import time

from tests.faults.conftest import KINDS, start, widen_knee_range


def _read(backend, sid):
    return backend.client.get(f"/api/sessions/{sid}").json()


def test_killing_one_device_ends_only_its_session(backend, device_process):
    procs = {kind: device_process(device_id, kind=kind) for kind, device_id in KINDS.items()}
    widen_knee_range(backend)
    sessions = {kind: start(backend, kind)["id"] for kind in KINDS}
    time.sleep(1.0)
    missed_before = {k: _read(backend, sid)["stats"]["missed_deadlines"] for k, sid in sessions.items()}
    procs["cable"].kill()
    deadline = time.monotonic() + 10.0
    while (s := _read(backend, sessions["cable"]))["state"] == "running":
        assert time.monotonic() < deadline, "the cable session did not notice its device was gone"
        time.sleep(0.1)
    assert s["state"] == "faulted" and "device link lost" in s["stop_reason"], s
    time.sleep(1.0)
    for kind in ("pneumatic", "knee_exo"):
        r = _read(backend, sessions[kind])
        assert r["state"] == "running", (kind, r["stop_reason"])
        print(f"{kind}: {r['stats']['missed_deadlines'] - missed_before[kind]} deadlines missed while cable-1 died")
        backend.client.post(f"/api/sessions/{sessions[kind]}/stop")
    # The registry follows the node's liveliness token: the device is listed offline.
    deadline = time.monotonic() + 10.0
    while backend.client.get("/api/devices/cable-1").json()["online"]:
        assert time.monotonic() < deadline, "cable-1 still listed online 10 s after its process died"
        time.sleep(0.2)
