"""`rehab run`, what `make run` starts: the backend and one simulated device of each kind.

How long they take to come up is printed, not asserted (about 5 s on a quiet
2-core machine; a timed assertion here failed on a machine busy with CPU hogs)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import httpx

from tests.conftest import PASSWORD, ROOT, free_port


def test_rehab_run_lists_one_simulated_device_of_each_kind(site, tmp_path):
    http_port, zenoh_port = free_port(), free_port()
    env = dict(os.environ, REHAB_SITE=site, REHAB_ZENOH_LISTEN=f"tcp/127.0.0.1:{zenoh_port}", REHAB_DATA_DIR=str(tmp_path))
    # What the README tells a new user to do first: create the first admin.
    created = subprocess.run(
        [sys.executable, "-m", "backend.cli", "users", "create", "--username", "admin", "--role", "admin", "--password-stdin"],
        cwd=ROOT, env=env, input=PASSWORD + "\n", capture_output=True, text=True, timeout=60,
    )
    assert created.returncode == 0, created.stderr
    process = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "run", "--port", str(http_port)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    started = time.monotonic()
    client = httpx.Client(base_url=f"http://127.0.0.1:{http_port}", timeout=2)
    try:
        lines = [process.stdout.readline().strip() for _ in range(2)]
        assert f"Rehab console: http://127.0.0.1:{http_port}" in lines
        online: dict[str, str] = {}
        kinds = {"pneumatic", "knee_exo", "cable"}
        while time.monotonic() - started < 90.0 and set(online) != kinds:  # listed and their info read
            try:
                if not client.cookies:
                    client.post("/api/auth/login", json={"username": "admin", "password": PASSWORD})
                online = {d["kind"]: d["id"] for d in client.get("/api/devices").json() if d["online"]}
            except (httpx.TransportError, TypeError, KeyError):
                pass
            time.sleep(0.1)
        # One simulated device of each kind.
        print(f"devices online {time.monotonic() - started:.1f} s after `rehab run` started")
        assert online == {"pneumatic": "rig-1", "knee_exo": "exo-1", "cable": "cable-1"}, f"within 90 s: {online}"
        page = httpx.get(f"http://127.0.0.1:{http_port}/", timeout=2)
        assert page.status_code == 200 and "<div id=\"root\"" in page.text
    finally:
        client.close()
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=10)
    # The simulated devices go with it.
    time.sleep(0.5)
    deadline = time.monotonic() + 5.0
    while True:
        # "--" ends pgrep's options: the pattern itself starts with a dash.
        leftover = subprocess.run(["pgrep", "-f", "--", f"--site {site}"], capture_output=True, text=True)
        assert leftover.returncode in (0, 1), leftover.stderr
        if leftover.stdout.strip() == "" or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert leftover.stdout.strip() == "", "the simulated device outlived `rehab run`"
