"""A simulated rig's node in this process against a loopback Zenoh router, and a
client that sees its state and sends it commands (any session tag)."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import pytest
import zenoh

from hardware.node.plant import make_plant
from hardware.node.runtime import DeviceNode
from hardware.profiles import load_rig_profile
from hardware.protocol import keys
from hardware.protocol.frames import CommandFrame, decode, encode
from hardware.zenoh_config import make_config
from tests.conftest import free_port

RIG_PERIOD_S = 0.016


@pytest.fixture
def rig_link():
    """``node``, ``client``, ``site``, ``latest`` (``{"seq"}`` of the newest state) and
    ``command(tag, state_seq, flags=0)``, which numbers all frames in one sequence (the
    node's validator checks the order of every command frame, whatever its tag)."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = zenoh.open(make_config(mode="router", listen=[endpoint]))
    site = f"rl{port}"
    plant = make_plant("pneumatic", period_s=RIG_PERIOD_S, profile=load_rig_profile("seed-002"))
    node = DeviceNode(plant, device_id="rig-1", site=site, zenoh_config=make_config(mode="peer", connect=[endpoint]))
    node.start()
    client = zenoh.open(make_config(mode="peer", connect=[endpoint]))
    latest = {"seq": None}
    seen = threading.Event()

    def on_state(sample):
        latest["seq"] = decode(sample.payload.to_bytes()).seq
        seen.set()

    sub = client.declare_subscriber(keys.device_key(site, "rig-1", "state"), on_state)
    pub = client.declare_publisher(keys.device_key(site, "rig-1", "command"))
    assert seen.wait(10.0), "no state frame from the node"
    seq = {"n": 0}

    def command(tag: int, state_seq: int, flags: int = 0) -> None:
        seq["n"] += 1
        pub.put(encode(CommandFrame(seq["n"], time.time_ns(), tag, state_seq, flags, (0.0, 0.0))))

    yield SimpleNamespace(node=node, client=client, site=site, latest=latest, command=command)
    sub.undeclare()
    client.close()
    node.stop()
    router.close()
