"""``rehab deploy demo`` as deploy/README.md runs it: two meshed sites on loopback.

One demo for the whole test (it takes tens of seconds to come up): read its JSON
line, sign in as admin on both backends, see each site's three devices; a
therapist signed in on site b's backend, with the patient assigned to them,
watches a session on site a's rig live over the WebSocket (relayed across the
mesh) and e-stops it through site b's API, and the rig latches within 200 ms
by its own clock stamps; then run a session on site a's rig, kill site b's
router and check the session does not notice, then SIGTERM the demo and check
that nothing it started is left.
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import zenoh

from backend.deploy import acl
from tests.conftest import ROOT
from tests.faults.conftest import device_status
from tests.integration.stream_watcher import StreamWatcher

DEVICES = {"rig-1", "exo-1", "cable-1"}
# Positive waits are generous: a busy 2-core VM starts PostgreSQL, two routers, two
# backends and six devices, each a Python process importing numpy, scipy and zenoh.
START_TIMEOUT_S = 240.0
STOP_TIMEOUT_S = 90.0
WINDOW_S = 3.0
PERIOD_S = 0.016  # the simulated pneumatic rig's
# Issue 15: a therapist on site b e-stops a site-a session; the device latches within this.
ESTOP_BOUND_S = 0.200
SESSION_BODY = {
    "device_id": "rig-1", "mode": "active-assisted",
    "gains": {"K_ad_N_per_m": 15000.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0},
    "trajectory": {"kind": "sine", "amplitude_m": 0.02, "frequency_hz": 0.25},
}


def _json_line(process: subprocess.Popen, timeout_s: float) -> dict:
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: lines.put(process.stdout.readline()), daemon=True).start()
    try:
        line = lines.get(timeout=timeout_s)
    except queue.Empty:
        raise AssertionError(f"no JSON line within {timeout_s} s") from None
    assert line, f"the demo exited ({process.poll()}) without its JSON line"
    return json.loads(line)


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state != "Z"  # a zombie has ended; its parent has yet to collect it


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return any(_alive(int(p.name)) for p in Path("/proc").iterdir() if p.name.isdigit() and _pgid(p) == pgid)


def _pgid(proc: Path) -> int | None:
    try:
        return int(proc.joinpath("stat").read_text().rsplit(")", 1)[1].split()[2])
    except (OSError, IndexError, ValueError):
        return None


def _processes_naming(text: str) -> list[str]:
    found = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit() or int(p.name) == os.getpid():
            continue
        try:
            cmdline = p.joinpath("cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmdline and _alive(int(p.name)):
            found.append(f"{p.name}: {cmdline}")
    return found


def _pids(directory: Path) -> dict:
    return json.loads((directory / "pids.json").read_text())


def _all_pids(pids: dict) -> list[int]:
    found = [pids["demo"]] + ([pids["postgres"]] if pids.get("postgres") else [])
    return found + [pid for site in pids["sites"].values() for pid in site.values()]


def _cleanup(process: subprocess.Popen, directory: Path) -> None:
    """After a failure: end whatever the demo left, so later tests are not disturbed."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    try:
        pids = _pids(directory)
    except (OSError, ValueError):
        return
    for pgid in pids.get("process_groups", []):
        try:
            os.killpg(pgid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    if pids.get("postgres") and _alive(pids["postgres"]):
        os.kill(pids["postgres"], signal.SIGQUIT)  # PostgreSQL's immediate shutdown


def _stats(client: httpx.Client, session_id: str) -> dict:
    r = client.get(f"/api/sessions/{session_id}")
    assert r.status_code == 200, r.text
    return r.json()


def _wait_running(client: httpx.Client, session_id: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while (state := _stats(client, session_id)["state"]) != "running":
        assert time.monotonic() < deadline and state == "starting", _stats(client, session_id)
        time.sleep(0.1)


def _backend_peer(info: dict, site: str) -> zenoh.Session:
    """A Zenoh client of ``site``'s router with that site's backend certificate: what may ask a device its info."""
    tls = Path(info["certs_dir"]) / site
    config = acl.client_config(connect=[info["sites"][site]["router"]], ca_certificate=info["ca"],
                               certificate=str(tls / "backend-1.crt"), private_key=str(tls / "backend-1.key"))
    return zenoh.open(zenoh.Config.from_json5(json.dumps(config)))


def _watch_and_estop_from_site_b(info: dict, admin: dict[str, httpx.Client], patient_id: int, clients: list) -> None:
    """A therapist on site b, assigned the patient, watches a site-a session live and e-stops it."""
    a, b = admin["a"], admin["b"]
    r = b.post("/api/users", json={"username": "bea", "password": "bea-long-password", "role": "therapist"})
    assert r.status_code == 201, r.text
    r = a.put(f"/api/patients/{patient_id}/assignments", json={"therapist_ids": [r.json()["id"]], "viewer_ids": []})
    assert r.status_code == 200, r.text
    bea = httpx.Client(base_url=info["sites"]["b"]["backend"], timeout=30.0)
    clients.append(bea)
    assert bea.post("/api/auth/login", json={"username": "bea", "password": "bea-long-password"}).status_code == 200

    r = a.post("/api/sessions", json={"patient_id": patient_id, **SESSION_BODY})
    assert r.status_code == 201, r.text
    session_id = r.json()["id"]
    _wait_running(a, session_id)
    peer = _backend_peer(info, "a")
    try:
        watcher = StreamWatcher(info["sites"]["b"]["backend"], bea, session_id)
        try:
            deadline = time.monotonic() + 20.0
            while len(watcher.samples()) < 2.0 / PERIOD_S:  # two seconds of samples, through both routers
                assert time.monotonic() < deadline, ("no telemetry on site b's stream", watcher.messages[:3])
                time.sleep(0.1)
            assert not device_status(peer, "a", "rig-1")["status"]["estop_latched"]
            sent = time.monotonic()
            r = bea.post(f"/api/sessions/{session_id}/estop")
            answered_s = time.monotonic() - sent
            assert r.status_code == 200, r.text
            assert r.json()["state"] == "estopped", r.json()
            assert watcher.join(15.0), "site b's stream did not close after the e-stop"
        finally:
            watcher.close()
        status = device_status(peer, "a", "rig-1")["status"]
    finally:
        peer.close()
    # The device's own stamps (CLOCK_MONOTONIC, which this machine's processes share), as tests/faults/ measure.
    latched = [t for t, event in status["events"] if event == "estop" and t >= sent]
    assert status["estop_latched"] and latched, status
    latched_s = latched[0] - sent
    safe_s = status["safe_state_since_monotonic"] - sent
    arrivals, batches = watcher.telemetry(until=sent)
    samples = sum(len(batch["t_s"]) for batch in batches)
    rate_hz = samples / max(1e-9, arrivals[-1] - arrivals[0])
    print(f"site a's session watched on site b: {samples} samples ({rate_hz:.1f}/s); e-stop from site b: "
          f"rig latched {latched_s * 1e3:.1f} ms, safe state {safe_s * 1e3:.1f} ms after the request was sent "
          f"(the API answered in {answered_s * 1e3:.0f} ms)")
    assert 0.0 <= latched_s <= ESTOP_BOUND_S, latched_s
    assert watcher.sessions()[-1]["state"] == "estopped", watcher.sessions()[-1]
    assert rate_hz >= 0.5 / PERIOD_S, rate_hz
    # Re-armed between sessions, for the next one.
    assert a.post("/api/devices/rig-1/rearm").status_code == 200
    deadline = time.monotonic() + 10.0
    while a.get("/api/devices/rig-1").json()["info"].get("status", {}).get("estop_latched"):
        assert time.monotonic() < deadline, "rig-1 still latched after its re-arm"
        time.sleep(0.2)
        a.post("/api/devices/rig-1/rearm")


def test_two_sites_on_loopback():
    base = Path(tempfile.mkdtemp(prefix="rehab-demo-"))
    # Not pytest's tmp_path: as root, PostgreSQL runs as its own user, which must reach D.
    base.chmod(0o711)
    directory = base / "demo"
    stderr = open(base / "demo.stderr", "wb")
    # As deploy/README.md: `rehab deploy demo --dir D`.
    process = subprocess.Popen([sys.executable, "-m", "backend.cli", "deploy", "demo", "--dir", str(directory)],
                               cwd=ROOT, stdout=subprocess.PIPE, stderr=stderr, text=True)
    clients: list[httpx.Client] = []
    passed = False
    try:
        try:
            info = _json_line(process, START_TIMEOUT_S)
        except AssertionError as exc:
            raise AssertionError(f"{exc}\n{(base / 'demo.stderr').read_text(errors='replace')}") from None
        assert set(info) == {"ca", "certs_dir", "sites", "admin_password_file"}
        assert Path(info["ca"]).is_file() and Path(info["certs_dir"]).is_dir()
        assert set(info["sites"]) == {"a", "b"}
        for site in info["sites"].values():
            assert site["router"].startswith("tls/127.0.0.1:") and site["backend"].startswith("http://127.0.0.1:")
        password_file = Path(info["admin_password_file"])
        assert stat.S_IMODE(password_file.stat().st_mode) == 0o600
        password = password_file.read_text().strip()

        # The admin signs in on both backends; each sees its own site's three devices online.
        admin = {}
        for name, site in info["sites"].items():
            client = httpx.Client(base_url=site["backend"], timeout=30.0)
            clients.append(client)
            r = client.post("/api/auth/login", json={"username": "admin", "password": password})
            assert r.status_code == 200, r.text
            devices = client.get("/api/devices").json()
            assert {d["id"] for d in devices if d["online"] and d["kind"]} == DEVICES, devices
            assert {d["site"] for d in devices} == {name}
            admin[name] = client

        a = admin["a"]
        r = a.post("/api/patients", json={"name": "Demo Patient", "birth_date": "1970-05-01", "sex": "female",
                                          "height_m": 1.70, "mass_kg": 65.0})
        assert r.status_code == 201, r.text
        patient_id = r.json()["id"]
        _watch_and_estop_from_site_b(info, admin, patient_id, clients)

        # A session on site a's rig.
        r = a.post("/api/sessions", json={"patient_id": patient_id, **SESSION_BODY})
        assert r.status_code == 201, r.text
        session_id = r.json()["id"]
        _wait_running(a, session_id)
        time.sleep(1.0)  # past the start-up
        s0 = _stats(a, session_id)
        time.sleep(WINDOW_S)
        s1 = _stats(a, session_id)
        assert s1["state"] == "running", (s1["stop_reason"], s1["stats"])  # before anything is killed

        # Site b's router dies; site a's session does not notice.
        os.kill(_pids(directory)["sites"]["b"]["router"], signal.SIGKILL)
        time.sleep(WINDOW_S)
        s2 = _stats(a, session_id)
        assert s2["state"] == "running", (s2["stop_reason"], s1["stats"], s2["stats"])
        before = {k: s1["stats"][k] - s0["stats"][k] for k in ("frames", "missed_deadlines")}
        after = {k: s2["stats"][k] - s1["stats"][k] for k in ("frames", "missed_deadlines")}
        print(f"site a's session, {WINDOW_S:.0f} s before site b's router was killed: {before}; after: {after}")
        # The rig kept sending (a stall of a second would be 60 frames fewer) ...
        assert after["frames"] > 0.6 * WINDOW_S / PERIOD_S, (before, after)
        # ... and the loop kept its deadlines as well as before the kill.
        assert after["missed_deadlines"] <= before["missed_deadlines"] + max(3, 0.02 * after["frames"]), (before, after)
        assert a.get("/api/devices/rig-1").json()["online"]
        assert a.post(f"/api/sessions/{session_id}/stop").status_code == 200

        # SIGTERM stops everything it started.
        pids = _pids(directory)
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=STOP_TIMEOUT_S) == 0, (base / "demo.stderr").read_text(errors="replace")
        assert [pid for pid in _all_pids(pids) if _alive(pid)] == []
        assert [pgid for pgid in pids["process_groups"] if _group_alive(pgid)] == []
        assert _processes_naming(str(directory)) == []
        passed = True
    finally:
        for client in clients:
            client.close()
        _cleanup(process, directory)
        stderr.close()
        if passed:  # a failure's logs stay: D/logs, demo.stderr
            shutil.rmtree(base, ignore_errors=True)
