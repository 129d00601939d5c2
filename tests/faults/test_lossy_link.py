"""Fault: a lossy, reordering, duplicating link between a device and its session's worker.

The cable robot's node is a Zenoh client over UDP, and its only way to the
router (the backend's) is an impairing relay (``tests/faults/impair.py``). With
the session running, the relay drops 10 % of the datagrams each way, reorders
5 % and duplicates 5 %, and once a second holds the commands for 30 ms (3
periods) and lets them go late, in order. Then:

- the frames lost are counted, on both sides (the worker's state gaps, the
  device's command gaps);
- no command answering a state older than 2 periods is taken (the device's
  ``command_age_max_periods``), and late ones are counted, not applied;
- no duplicate is taken twice: the device takes no more commands than the
  worker sent, the worker no more states than the device published;
- the session either runs on, or faults with a reason that names the link or
  the watchdog.
"""

from __future__ import annotations

import socket
import time

import pytest

from tests.conftest import Backend, free_port
from tests.faults.conftest import device_peer, device_status, start
from tests.faults.impair import Impairment, ImpairingUdpRelay

IMPAIRED_S = 6.0
LINK_FAULT_REASONS = ("device link lost", "device watchdog tripped")


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def router_udp_port():
    return _free_udp_port()


@pytest.fixture
def backend(site, router_udp_port):
    """A backend whose router also listens on UDP, where the relay delivers the device."""
    b = Backend(site, extra_env={"REHAB_VISER_PORT": str(free_port())},
                extra_listen=(f"udp/127.0.0.1:{router_udp_port}",))
    yield b
    b.close()


@pytest.fixture
def relay(router_udp_port):
    r = ImpairingUdpRelay(("127.0.0.1", router_udp_port), seed=12)
    yield r
    r.close()


def _read(backend, sid):
    return backend.client.get(f"/api/sessions/{sid}").json()


def test_a_lossy_reordering_link_is_counted_and_no_stale_command_is_taken(backend, device_process, relay):
    device_process("cable-1", kind="cable", connect=relay.endpoint, extra_args=("--zenoh-mode", "client"))
    sid = start(backend, "cable", "cable-1")["id"]
    time.sleep(1.0)
    before = _read(backend, sid)
    assert before["state"] == "running", before["stop_reason"]

    relay.impair(Impairment(loss=0.10, reorder=0.05, duplicate=0.05, spike_every_s=1.0, spike_s=0.030))
    impaired_at = time.monotonic()
    while time.monotonic() - impaired_at < IMPAIRED_S and _read(backend, sid)["state"] == "running":
        time.sleep(0.2)
    ran_s = time.monotonic() - impaired_at
    relay.impair(Impairment())  # clean again: the device's counters must be readable
    time.sleep(0.5)

    after = _read(backend, sid)
    if after["state"] == "running":
        backend.client.post(f"/api/sessions/{sid}/stop")
    end = _read(backend, sid)
    link = relay.counters()
    peer = device_peer(backend)
    try:
        status = device_status(peer, backend.site, "cable-1")["status"]
    finally:
        peer.close()

    states, commands = link["device_to_router"], link["router_to_device"]
    stats = end["stats"]
    print(f"\nrelay: states {vars(states)}\nrelay: commands {vars(commands)}")
    print(f"session {after['state']} after {ran_s:.1f} s of the impaired link ({after['stop_reason']});"
          f" worker: frames {stats['frames']}, commands {stats['commands']}, missed {stats['missed_deadlines']},"
          f" rejects {stats['rejected']}")
    print(f"device: late {status['commands_late']}, age max {status['command_age_max_periods']} periods,"
          f" rejects {status['command_rejects']}, gap max {status['command_gap_max_s'] * 1e3:.1f} ms")

    # Whatever the outcome: none taken answers a state older than 2 periods, no duplicate is
    # taken twice, and a session that ended says why.
    assert status["command_age_max_periods"] <= 2
    assert status["command_rejects"]["accepted"] <= stats["commands"]
    if after["state"] != "running":
        assert after["state"] == "faulted" and after["stop_reason"].startswith(LINK_FAULT_REASONS), after
        return
    # It ran through the whole impairment (hundreds of datagrams each way), so the relay
    # dropped, reordered, duplicated and delayed some; what was lost is counted where it was
    # missed, and the late commands were counted, not taken.
    for d in (states, commands):
        assert d.dropped > 0 and d.reordered > 0 and d.duplicated > 0
    assert commands.delayed > 0 and states.delayed == 0
    assert stats["rejected"]["gap"] > 0, "the worker did not count the states it never got"
    assert status["command_rejects"]["gap"] > 0, "the device did not count the commands it never got"
    assert status["commands_late"] + status["command_rejects"]["stale"] > 0
