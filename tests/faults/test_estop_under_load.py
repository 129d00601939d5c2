"""Fault: an e-stop while two CPU-bound processes load the machine.

One session per device kind runs, two CPU hogs at normal priority start, and
an e-stop frame goes to each device as the session's e-stop sends it. The
device latches and reaches its safe state within 100 ms, measured on the
machine's monotonic clock from just before the frame was sent to the node's
own ``safe_state_since_monotonic`` stamp; the session ends ``estopped``.
"""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
import zenoh

from hardware.protocol import keys
from hardware.protocol.frames import EstopAction, EstopFrame, encode
from tests.faults.conftest import KINDS, device_peer, device_status, start, widen_knee_range

ESTOP_BOUND_S = 0.100


@pytest.fixture
def hogs():
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    yield
    for p in procs:
        p.kill()
        p.wait()


def test_an_estop_stops_each_device_within_100_ms_with_two_cpu_hogs(backend, device_process, hogs):
    for kind, device_id in KINDS.items():
        device_process(device_id, kind=kind)
    widen_knee_range(backend)
    sessions = {kind: start(backend, kind)["id"] for kind in KINDS}
    peer = device_peer(backend)
    try:
        time.sleep(2.0)  # the sessions run under the load for a while first
        for kind, device_id in KINDS.items():
            assert backend.client.get(f"/api/sessions/{sessions[kind]}").json()["state"] == "running", kind
            sent = time.monotonic()
            peer.put(keys.device_key(backend.site, device_id, "estop"),
                     encode(EstopFrame(1, time.time_ns(), EstopAction.TRIGGER, 0)),
                     priority=zenoh.Priority.REAL_TIME, express=True)
            deadline = time.monotonic() + 5.0
            while not (status := device_status(peer, backend.site, device_id)["status"])["safe_state"]:
                assert time.monotonic() < deadline, f"{device_id} not safe 5 s after its e-stop"
                time.sleep(0.02)
            latency_s = status["safe_state_since_monotonic"] - sent
            print(f"{kind}: e-stop to safe state {latency_s * 1e3:.1f} ms (two CPU hogs)")
            assert status["estop_latched"], status
            assert 0.0 <= latency_s <= ESTOP_BOUND_S, (kind, latency_s)
        for kind, sid in sessions.items():
            deadline = time.monotonic() + 10.0
            while (row := backend.client.get(f"/api/sessions/{sid}").json())["state"] == "running":
                assert time.monotonic() < deadline, f"{kind} session still running after its device's e-stop"
                time.sleep(0.1)
            assert row["state"] == "estopped", (kind, row["state"], row["stop_reason"])
    finally:
        peer.close()
