"""The device arbitrates who controls it (its ``claim`` queryable, hardware.node.runtime).

Two backends of a mesh may start sessions on one device at once; neither knows
of the other's start. The node grants the device to one session at a time: a
claim while another session holds a claim or commands the device is refused,
commands of another session while a claim is pending are foreign, and a
released or lapsed owner frees the device.
"""

from __future__ import annotations

import json
import time

import pytest

from backend.device.service import claim_device
from hardware.protocol import keys
from hardware.protocol.frames import CommandFlags

A, B = 0xA, 0xB


@pytest.fixture
def link(rig_link):
    def command(tag: int, flags: int = 0) -> None:
        rig_link.command(tag, rig_link.latest["seq"], flags)

    def claim(tag: int, release: bool = False) -> str | None:
        for _ in range(50):  # the queryable may not have reached the client yet
            answer = claim_device(rig_link.client, site=rig_link.site, device_id="rig-1", session_tag=tag, release=release,
                                  attempts=1)
            if answer != "the device did not answer its claim":
                return answer
            time.sleep(0.1)
        raise AssertionError("the device never answered its claim")

    return rig_link.node, claim, command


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
