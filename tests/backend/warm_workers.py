"""What the warm-worker tests share: a loopback router, a rig session that never starts, a wait for a message."""

from __future__ import annotations

import time

import pytest
import zenoh

from backend.session.admittance import AdmittanceGains, InnerPdGains
from backend.session.pneumatic_law import PneumaticAdmittanceSpec
from backend.session.trajectory import Trajectory
from backend.session.worker import WorkerSpec
from hardware.plants.pneumatic_cylinder import CylinderGeometry
from hardware.zenoh_config import make_config
from tests.conftest import free_port


@pytest.fixture
def router():
    """A Zenoh router on a free loopback port; yields its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = zenoh.open(make_config(mode="router", listen=[endpoint]))
    yield endpoint
    session.close()


def rig_spec(session_id: str, endpoint: str, tmp_path) -> WorkerSpec:
    """A rig session on a device that does not exist: it stays ``starting`` until stopped."""
    law = PneumaticAdmittanceSpec(
        gains=AdmittanceGains(15000.0, 15.0), inner_pd=InnerPdGains(8000.0, 40.0), x_c_limits_m=(-0.05, 0.05),
        max_force_N=500.0, trajectory=Trajectory(), geometry=CylinderGeometry(),
    )
    return WorkerSpec(
        session_id=session_id, site="pooltest", device_id="nobody", period_s=0.016, law=law, link_timeout_s=30.0,
        command_window_fraction=0.5, zenoh_connect=(endpoint,), recording_path=str(tmp_path / f"{session_id}.mcap"),
        device_info={"kind": "pneumatic"}, metadata={},
    )


def next_message(conn, kind: str, timeout_s: float = 20.0) -> dict:
    """The worker's next message of type ``kind`` (statuses come every 0.25 s)."""
    deadline = time.monotonic() + timeout_s
    while conn.poll(max(0.0, deadline - time.monotonic())):
        message = conn.recv()
        if message.get("type") == kind:
            return message
    raise AssertionError(f"no {kind!r} from the worker within {timeout_s} s")
