"""Fault: the recording's disk fills up in the middle of a session.

The backend's recordings folder is a small tmpfs (a real file system that
really runs out of space). A knee session (EMG included, the most data per
second) runs until its recording can no longer be written. Then:

* the session ends as faulted, with "recording failed" and the system's own
  "No space left on device" as its reason, and its device reaches its safe state;
* the recording up to that point opens and reads, with its state frames;
* with the disk still full a new session is refused before any motion, with
  a clear 507; once space is back, a session starts and runs on the same device.

Every session of one backend records to the same folder, so a full disk ends
each of them that is recording; a session of another backend (another disk) is
not touched. Needs root (``mount``); skipped otherwise.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time

import pytest

from backend.recording.reader import open_recording
from tests.conftest import Backend, free_port
from tests.faults.conftest import device_peer, device_status, start, widen_knee_range

TMPFS_SIZE = "384k"


@pytest.fixture
def backend(site):
    # A free-space floor for a disk this small (the default, 100 MB, would refuse every session).
    b = Backend(site, extra_env={"REHAB_VISER_PORT": str(free_port()), "REHAB_MIN_FREE_RECORDING_MB": "0.05"})
    yield b
    b.close()


@pytest.fixture
def small_disk(backend):
    folder = backend.data_dir / "recordings"
    folder.mkdir(exist_ok=True)
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("needs root to mount a tmpfs")
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={TMPFS_SIZE}", "tmpfs", str(folder)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    yield folder
    subprocess.run(["umount", "-l", str(folder)], check=False)


def test_a_full_disk_ends_the_session_safely_and_keeps_what_was_recorded(backend, device_process, small_disk):
    device_process("exo-1", kind="knee_exo")
    widen_knee_range(backend)
    peer = device_peer(backend)
    try:
        session = start(backend, "knee_exo")
        started = time.monotonic()
        deadline = started + 90.0
        while (row := backend.client.get(f"/api/sessions/{session['id']}").json())["state"] == "running":
            assert time.monotonic() < deadline, "the session still runs 90 s into a full disk"
            time.sleep(0.2)
        print(f"session ended after {time.monotonic() - started:.1f} s: {row['state']}, {row['stop_reason']!r}")
        assert row["state"] == "faulted", row
        assert row["stop_reason"].startswith("recording failed") and "No space left on device" in row["stop_reason"], row
        status = device_status(peer, backend.site, "exo-1")["status"]
        deadline = time.monotonic() + 5.0
        while not status["safe_state"]:
            assert time.monotonic() < deadline, status
            time.sleep(0.1)
            status = device_status(peer, backend.site, "exo-1")["status"]

        # What was written before the disk filled reads back.
        recording = open_recording(small_disk / f"{session['id']}.mcap")
        states = sum(1 for _ in recording.frames("state"))
        print(f"recording: {states} state frames readable, truncated={recording.truncated} "
              f"({recording.truncation_reason})")
        assert states > 100

        # Still full: refused before any motion, and says why.
        r = backend.client.post("/api/sessions", json={"patient_id": backend.patient_id, "device_id": "exo-1",
                                                       "mode": "active-assisted"})
        assert r.status_code == 507 and "disk space" in r.json()["detail"], r.text
        # Space again (the folder emptied): the same device runs a session.
        for path in small_disk.iterdir():
            path.unlink()
        again = start(backend, "knee_exo")
        time.sleep(1.0)
        assert backend.client.get(f"/api/sessions/{again['id']}").json()["state"] == "running"
        backend.client.post(f"/api/sessions/{again['id']}/stop")
    finally:
        peer.close()
