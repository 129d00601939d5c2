"""A backend whose 3-D viewer listens on a port of the test's own."""

from __future__ import annotations

import pytest

from tests.conftest import Backend, free_port


@pytest.fixture
def backend(site):
    # Overrides the shared fixture (start_device attaches to it): never the default 8081,
    # which a `make run` on this machine may hold.
    b = Backend(site, extra_env={"REHAB_VISER_PORT": str(free_port())})
    yield b
    b.close()


def start_cable_session(backend, attempts: int = 1) -> str:
    """Start an active-resistive session on ``cable-1`` and return its id once it runs.

    Sessions hold on a loaded machine now (issue 12), so a session that faults
    is a failure here too: one attempt unless a caller asks for more.
    """
    import time

    # The default patient's knee range starts at 0 deg, where the leg rests: a loaded
    # machine's tracking error then ends the session (the law's range check, with
    # its 3 deg margin). A wider range keeps the session, not the view, out of the test.
    limits = backend.client.get(f"/api/patients/{backend.patient_id}").json()["limits"]
    limits["rom_deg"]["knee"] = [-20.0, 135.0]
    r = backend.client.put(f"/api/patients/{backend.patient_id}/limits", json=limits)
    assert r.status_code == 200, r.text
    reasons = []
    for _ in range(attempts):
        r = backend.client.post(
            "/api/sessions", json={"patient_id": backend.patient_id, "device_id": "cable-1", "mode": "active-resistive"}
        )
        assert r.status_code == 201, r.text
        sid = r.json()["id"]
        time.sleep(1.0)  # a loaded machine's session faults in its first second, if at all
        s = backend.client.get(f"/api/sessions/{sid}").json()
        if s["state"] == "running":
            return sid
        deadline = time.monotonic() + 10.0
        while s["state"] not in ("stopped", "estopped", "faulted") and time.monotonic() < deadline:
            time.sleep(0.2)
            s = backend.client.get(f"/api/sessions/{sid}").json()
        reasons.append(s["stop_reason"])
        while backend.client.get("/api/devices/cable-1").json()["busy_session_id"] and time.monotonic() < deadline + 10.0:
            time.sleep(0.2)  # the session lets go of the device once its recorder closed
        backend.client.post("/api/devices/cable-1/rearm")
    raise AssertionError(f"no cable session kept running: {reasons}")


@pytest.fixture
def cable_device_process(backend):
    """The simulated cable robot as its own process (as `rehab run` starts it).

    In the test's process it would share the GIL with Playwright, whose event
    traffic with a WebGL page delayed the 10 ms loop past its 3-period watchdog.
    """
    import subprocess
    import sys

    from tests.conftest import ROOT

    log = open(backend.data_dir / "cable-device.log", "wb")
    process = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "device", "--kind", "cable", "--id", "cable-1", "--site", backend.site,
         "--connect", backend.zenoh_endpoint],
        cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
    )
    try:
        backend.wait_device("cable-1", timeout_s=30.0)
        yield process
    finally:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
        log.close()
