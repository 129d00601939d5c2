"""Fault: the backend process is killed in the middle of a session.

The device alone brings itself to its safe state: it holds the last command
for its kind's watchdog time and then falls to the safe state, as its own
stamps show (the node's ``info``: the last command's arrival and the safe
state's start, in device time: the periods the node ran)."""

from __future__ import annotations

import time

import pytest

from tests.faults.conftest import KINDS, device_peer, device_status, start, widen_knee_range


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_the_device_is_safe_within_its_watchdog_time_after_the_backend_dies(backend, device_process, kind):
    device_id = KINDS[kind]
    device_process(device_id, kind=kind)
    widen_knee_range(backend)
    peer = device_peer(backend)
    try:
        session = start(backend, kind)
        time.sleep(1.0)
        assert backend.client.get(f"/api/sessions/{session['id']}").json()["state"] == "running"
        before = device_status(peer, backend.site, device_id)["status"]
        assert not before["safe_state"] and before["commands_applied"] > 0
        backend.kill()
        time.sleep(1.0)
        info = device_status(peer, backend.site, device_id)
    finally:
        peer.close()
    st, watchdog_s, period_s = info["status"], info["watchdog_s"], info["period_s"]
    assert st["safe_state"] and st["watchdog_tripped"], st
    delay_s = st["safe_state_since_device_s"] - st["last_command_device_s"]
    print(f"{kind}: safe state {delay_s * 1e3:.1f} ms after the last command (watchdog {watchdog_s * 1e3:.0f} ms)")
    # Never before the watchdog time; at the first tick after it runs out.
    assert watchdog_s - 1e-4 * period_s <= delay_s <= watchdog_s + period_s, delay_s
