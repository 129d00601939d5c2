"""Shared pieces of the fault suite: real faults injected into running processes."""

from __future__ import annotations

import json
import time

import pytest
import zenoh

from bench.clinic_soak import session_body
from hardware.protocol import keys
from hardware.zenoh_config import make_config
from tests.conftest import Backend, free_port

KINDS = {"pneumatic": "rig-1", "knee_exo": "exo-1", "cable": "cable-1"}


def widen_knee_range(backend) -> None:
    """A knee range that includes the simulated leg's rest at 0 deg with room to spare:
    the faults, not the law's range check, should end these sessions."""
    limits = backend.client.get(f"/api/patients/{backend.patient_id}").json()["limits"]
    limits["rom_deg"]["knee"] = [-20.0, 135.0]
    r = backend.client.put(f"/api/patients/{backend.patient_id}/limits", json=limits)
    assert r.status_code == 200, r.text


def start(backend, kind: str, device_id: str | None = None) -> dict:
    """Start a session of ``kind`` with the seeds' nominal settings; return it once running."""
    r = backend.client.post("/api/sessions", json=session_body(kind, device_id or KINDS[kind], backend.patient_id))
    assert r.status_code == 201, r.text
    return r.json()


def device_peer(backend) -> zenoh.Session:
    """A Zenoh peer of the test's own: gossip links it to the device nodes directly,
    so it still reaches them after the backend (the router) is gone."""
    return zenoh.open(make_config(mode="peer", connect=[backend.zenoh_endpoint]))


def device_status(session: zenoh.Session, site: str, device_id: str, timeout_s: float = 10.0) -> dict:
    """The node's own counters and clock stamps (its ``info`` queryable)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for reply in session.get(keys.device_key(site, device_id, "info"), timeout=2.0):
            if reply.ok is not None:
                return json.loads(reply.ok.payload.to_bytes())
        time.sleep(0.2)
    raise AssertionError(f"{device_id} did not answer its info within {timeout_s} s")


@pytest.fixture
def backend(site):
    """The shared fixture's backend, with the 3-D viewer (started by a cable session) on a
    port of the test's own rather than the default 8081, which a `make run` may hold."""
    b = Backend(site, extra_env={"REHAB_VISER_PORT": str(free_port())})
    yield b
    b.close()
