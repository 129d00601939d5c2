"""The device arbitrates who controls it (its ``claim`` queryable, hardware.node.runtime).

Two backends of a mesh may start sessions on one device at once; neither knows
of the other's start. The node grants the device to one session at a time: a
claim while another session holds a claim or commands the device is refused,
commands of another session while a claim is pending are foreign, and a
released or lapsed owner frees the device.
"""

from __future__ import annotations

import json
import threading
import time

import pytest
import zenoh

from backend.device.service import claim_device
from hardware.node.plant import make_plant
from hardware.node.runtime import DeviceNode
from hardware.profiles import load_rig_profile
from hardware.protocol import keys
from hardware.protocol.frames import CommandFlags, CommandFrame, decode, encode
from hardware.zenoh_config import make_config
from tests.conftest import free_port

PERIOD_S = 0.016
A, B = 0xA, 0xB


@pytest.fixture
def link():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(make_config(mode="router", listen=[endpoint]))
    site = f"cl{free_port()}"
    plant = make_plant("pneumatic", period_s=PERIOD_S, profile=load_rig_profile("seed-002"))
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

    def command(tag: int, flags: int = 0) -> None:
        # One sequence for both tags: the node's validator checks the order of all command frames.
        seq["n"] += 1
        pub.put(encode(CommandFrame(seq["n"], time.time_ns(), tag, latest["seq"], flags, (0.0, 0.0))))

    def claim(tag: int, release: bool = False) -> str | None:
        for _ in range(50):  # the queryable may not have reached the client yet
            answer = claim_device(client, site=site, device_id="rig-1", session_tag=tag, release=release, attempts=1)
            if answer != "the device did not answer its claim":
                return answer
            time.sleep(0.1)
        raise AssertionError("the device never answered its claim")

    yield node, claim, command
    sub.undeclare()
    client.close()
    node.stop()
    router.close()


def _until(predicate, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def test_one_claim_at_a_time_and_commands_of_another_session_are_foreign(link):
    node, claim, command = link
    assert claim(A) is None  # granted
    assert claim(A) is None  # again: still A's
    assert "another session" in claim(B)
    foreign = node.status.commands_foreign
    command(B)  # B never got the device: its command is not taken
    _until(lambda: node.status.commands_foreign > foreign)
    assert node.status.owner_tag is None
    command(A)
    _until(lambda: node.status.owner_tag == A)
    assert "controlled by another session" in claim(B)  # A commands it now
    assert node.status.claims_refused >= 2


def test_a_released_owner_or_a_given_back_claim_frees_the_device(link):
    node, claim, command = link
    assert claim(A) is None
    assert claim(A, release=True) is None  # A's start failed: it gives the claim back
    assert claim(B) is None
    command(B)
    _until(lambda: node.status.owner_tag == B)
    command(B, int(CommandFlags.RELEASE))  # B's session ended normally
    _until(lambda: node.status.released)
    assert claim(A) is None


def test_a_bad_claim_is_answered_with_the_reason(link):
    node, _claim, _command = link
    key = keys.device_key(node.site, "rig-1", "claim")
    # Asked through the node's own Zenoh session: its queryable answers it locally at once.
    replies = list(node._session.get(key, payload=json.dumps({"action": "grab"}).encode(), timeout=5.0))
    answers = [json.loads(r.ok.payload.to_bytes()) for r in replies if r.ok is not None]
    assert answers and not answers[0]["granted"] and "bad claim" in answers[0]["error"], answers
