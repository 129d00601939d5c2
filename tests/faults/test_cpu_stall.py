"""Fault: the CPU under a session stops.

This VM's host now and then deschedules one vCPU for a whole 100 ms quota
period (``hardware.realtime``). A simulated device and its session's worker are
pinned to one CPU, so such a stall stops both. Here the stall is made with
SIGSTOP/SIGCONT:

* both processes stopped for 200 ms (the CPU they share stopped): the device
  counts no time meanwhile and the session goes on;
* the worker alone stopped for 200 ms (the backend froze, the device did not):
  the device reaches its safe state within its watchdog time, on its own
  clock, and the session faults with the watchdog as its reason.
"""

from __future__ import annotations

import os
import signal
import time

import pytest

from tests.faults.conftest import device_peer, device_status, start

pytestmark = pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs to pin to one")

STOP_S = 0.2


def _children(pid: int) -> set[int]:
    """Every descendant of ``pid``."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    stat = f.read()
            except OSError:
                continue
            parents[int(entry)] = int(stat[stat.rindex(")") + 2:].split()[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _cpus_of_threads(pid: int) -> set[str]:
    out = set()
    for tid in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{tid}/status") as f:
            out |= {line.split()[1] for line in f if line.startswith("Cpus_allowed_list")}
    return out


def _worker_pid(backend, cpu: int) -> int:
    """The session worker: the backend's one descendant whose threads are all on ``cpu``
    (the recorder, the compute pool and the forkserver are not pinned)."""
    pinned = [pid for pid in _children(backend.process.pid) if _cpus_of_threads(pid) == {str(cpu)}]
    assert len(pinned) == 1, pinned
    return pinned[0]


def _freeze(pids: list[int], seconds: float) -> None:
    for pid in pids:
        os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)
    finally:
        for pid in pids:
            os.kill(pid, signal.SIGCONT)


def test_a_device_and_its_worker_share_a_cpu_and_its_stalls(backend, device_process):
    device = device_process("rig-1", kind="pneumatic")
    peer = device_peer(backend)
    try:
        info = device_status(peer, backend.site, "rig-1")
        cpu = info["placement"]["cpu"]
        assert _cpus_of_threads(device.pid) == {str(cpu)}  # every thread of the node, Zenoh's too
        session = start(backend, "pneumatic")
        time.sleep(1.0)
        worker = _worker_pid(backend, cpu)

        # The CPU they share stops: neither counts the time, the session goes on.
        _freeze([device.pid, worker], STOP_S)
        time.sleep(1.0)
        row = backend.client.get(f"/api/sessions/{session['id']}").json()
        assert row["state"] == "running", row["stop_reason"]
        status = device_status(peer, backend.site, "rig-1")["status"]
        assert not status["watchdog_tripped"], status
        print(f"both stopped {STOP_S * 1e3:.0f} ms: session running, "
              f"{row['stats']['missed_deadlines']} deadlines missed, longest command gap at the device "
              f"{status['command_gap_max_s'] * 1e3:.0f} ms on the clock")

        # The worker alone stops: the device falls to its safe state within its watchdog, on its clock.
        _freeze([worker], STOP_S)
        deadline = time.monotonic() + 10.0
        while (row := backend.client.get(f"/api/sessions/{session['id']}").json())["state"] == "running":
            assert time.monotonic() < deadline, "the session did not end after its worker stopped"
            time.sleep(0.1)
        assert row["state"] == "faulted" and "watchdog" in row["stop_reason"], row
        status = device_status(peer, backend.site, "rig-1")["status"]
        to_safe_s = status["safe_state_since_device_s"] - status["last_command_device_s"]
        # The node looks at its watchdog once a period, as test_backend_killed reads it.
        assert status["safe_state"] and to_safe_s <= info["watchdog_s"] + info["period_s"], status
        print(f"worker alone stopped {STOP_S * 1e3:.0f} ms: safe state {to_safe_s * 1e3:.1f} ms of device time "
              f"after the last command (watchdog {info['watchdog_s'] * 1e3:.0f} ms)")
    finally:
        peer.close()
