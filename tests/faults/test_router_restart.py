"""Fault: the Zenoh router restarts while sessions run.

The router is embedded in the backend's web process (``make run``), so the
backend is killed and started again on the same ports and data. Then:

* each device reaches its safe state on its own (no commands, its watchdog)
  and its session's row ends as faulted with that reason, not "running";
* each device is listed online again within 5 s of the router answering;
* no device moves until a therapist starts a new session: its applied-command
  counter stays put and it stays in its safe state; a new session then runs.
"""

from __future__ import annotations

import time

from tests.faults.conftest import KINDS, device_peer, device_status, start, widen_knee_range

BACK_ONLINE_S = 5.0


def test_after_a_router_restart_devices_are_safe_back_within_5_s_and_still(backend, device_process):
    for kind, device_id in KINDS.items():
        device_process(device_id, kind=kind)
    widen_knee_range(backend)
    sessions = {kind: start(backend, kind)["id"] for kind in KINDS}
    peer = device_peer(backend)  # linked to the nodes directly: it outlives the router
    try:
        time.sleep(1.0)
        backend.restart()
        up = time.monotonic()
        for kind, device_id in KINDS.items():
            backend.wait_device(device_id, timeout_s=BACK_ONLINE_S - (time.monotonic() - up))
        print(f"all three devices online {time.monotonic() - up:.2f} s after the router answered")

        applied = {}
        for kind, device_id in KINDS.items():
            status = device_status(peer, backend.site, device_id)["status"]
            assert status["safe_state"] and status["watchdog_tripped"], (kind, status)
            applied[kind] = status["commands_applied"]
            row = backend.client.get(f"/api/sessions/{sessions[kind]}").json()
            assert row["state"] == "faulted" and "backend stopped" in row["stop_reason"], (kind, row)
        time.sleep(2.0)
        for kind, device_id in KINDS.items():
            status = device_status(peer, backend.site, device_id)["status"]
            assert status["safe_state"] and status["commands_applied"] == applied[kind], (kind, status)

        again = start(backend, "pneumatic")
        time.sleep(1.0)
        assert backend.client.get(f"/api/sessions/{again['id']}").json()["state"] == "running"
        assert device_status(peer, backend.site, "rig-1")["status"]["commands_applied"] > applied["pneumatic"]
        backend.client.post(f"/api/sessions/{again['id']}/stop")
    finally:
        peer.close()
