"""The device's watchdog: a time per device kind, the last valid command held
until it runs out, late commands never taken.

The node runs in this process against a loopback Zenoh router; times are read
from the node's own clock stamps (its events and counters), not from the
test's wall clock."""

from __future__ import annotations

import time

import pytest

from hardware.node.plant import make_plant
from hardware.node.runtime import DeviceNode
from hardware.node.watchdog import FRESH_COMMAND_PERIODS, MAX_WATCHDOG_S, WATCHDOG_S, watchdog_s_for
from hardware.profiles import load_rig_profile
from hardware.zenoh_config import make_config

PERIOD_S = 0.016  # the rig of the rig_link fixture (conftest.py)
TAG = 0xC0FFEE


def test_every_kind_has_a_watchdog_time_within_the_bound():
    for kind, period_s in (("pneumatic", 0.016), ("knee_exo", 0.010), ("cable", 0.010)):
        assert kind in WATCHDOG_S
        value = watchdog_s_for(kind, period_s)
        assert 2 * period_s <= value <= MAX_WATCHDOG_S, (kind, value)
    assert watchdog_s_for("unknown", 0.001) == pytest.approx(0.003)
    assert watchdog_s_for("unknown", 0.050) == MAX_WATCHDOG_S


def test_a_watchdog_beyond_100_ms_is_refused():
    plant = make_plant("pneumatic", period_s=PERIOD_S, profile=load_rig_profile("seed-002"))
    with pytest.raises(ValueError, match="watchdog"):
        DeviceNode(plant, device_id="rig-1", site="wd", zenoh_config=make_config(mode="peer"), watchdog_s=0.2)


@pytest.fixture
def node_and_link(rig_link):
    def send(state_seq: int) -> None:
        rig_link.command(TAG, state_seq)

    return rig_link.node, rig_link.latest, send


def test_the_last_command_is_held_for_the_watchdog_time_then_the_safe_state(node_and_link):
    node, latest, send = node_and_link
    deadline = time.monotonic() + 10.0
    while node.status.commands_applied < 5:  # answer the newest state until the node takes some
        assert time.monotonic() < deadline, node.status
        send(latest["seq"])
        time.sleep(PERIOD_S / 2)
    applied_at_last = node.status.commands_applied
    time.sleep(node.watchdog_s + 0.5)  # commands stop
    st = node.status
    assert st.safe_state and st.watchdog_tripped
    # Held: applied in the ticks after the last command, for the watchdog time (6 periods at 16 ms) ...
    assert st.commands_applied - applied_at_last >= int(node.watchdog_s / PERIOD_S) - 2
    # ... and the safe state came from the node alone, no sooner than the watchdog time
    # after the last command's arrival and within one period after it, in device time.
    delay_s = st.safe_state_since_device_s - st.last_command_device_s
    assert node.watchdog_s - 1e-4 * PERIOD_S <= delay_s <= node.watchdog_s + PERIOD_S, delay_s


def test_a_late_command_is_counted_and_not_taken(node_and_link):
    node, latest, send = node_and_link
    for _ in range(20):
        send((latest["seq"] - FRESH_COMMAND_PERIODS - 3) % (1 << 32))  # answers a state 5 periods old
        time.sleep(PERIOD_S)
    st = node.status
    assert st.commands_late >= 15 and st.commands_applied == 0 and st.safe_state, st
