"""A 1 kHz session against a simulated device over loopback Zenoh, with WebSocket viewers.

Runs the backend and a device node as separate processes (as in production),
starts a session, attaches ``--viewers`` WebSocket clients for ``--duration-s``
and prints frames per second, p50/p99 of the loop's period error and the share
of missed deadlines.  Targets: p99 period error < 0.5 ms, < 0.1 % missed.

    python -m bench.session_loop [--duration-s 60] [--period-s 0.001] [--viewers 10]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import httpx
import websockets

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"


def _free_port() -> int:
    from tests.conftest import free_port  # never the same port twice in one run

    return free_port()


BENCH_PASSWORD = "bench-password-0"


def create_therapist(database_url: str) -> None:
    """A therapist ``bench`` with :data:`BENCH_PASSWORD` in the backend's database."""
    from backend.database.core import Database
    from backend.user.schemas import UserCreate
    from backend.user.service import create_user

    db = Database(database_url)
    with db.session() as session:
        create_user(session, spec=UserCreate(username="bench", password=BENCH_PASSWORD, role="therapist"))
        session.commit()
    db.dispose()


async def _viewer(url: str, cookie: str, duration_s: float, counts: list[int], index: int) -> None:
    deadline = time.monotonic() + duration_s
    async with websockets.connect(url, max_size=None, additional_headers={"Cookie": cookie}) as ws:
        while time.monotonic() < deadline:
            try:
                message = json.loads(await asyncio.wait_for(ws.recv(), timeout=max(0.01, deadline - time.monotonic())))
            except (asyncio.TimeoutError, websockets.ConnectionClosed):
                break
            if message["type"] == "telemetry":
                counts[index] += len(message["samples"]["t_s"])


async def _viewers(url: str, cookie: str, n: int, duration_s: float) -> list[int]:
    counts = [0] * n
    await asyncio.gather(asyncio.sleep(duration_s), *(_viewer(url, cookie, duration_s, counts, i) for i in range(n)))
    return counts


def _device_status(endpoint: str, site: str) -> dict:
    """The device node's own counters (its info queryable): overruns, rejected commands."""
    import zenoh

    from hardware.protocol import keys
    from hardware.zenoh_config import make_config

    session = zenoh.open(make_config(mode="client", connect=[endpoint]))
    try:
        for reply in session.get(keys.device_key(site, "rig-1", "info"), timeout=3.0):
            if reply.ok is not None:
                return json.loads(reply.ok.payload.to_bytes())["status"]
    finally:
        session.close()
    return {}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--period-s", type=float, default=0.001)
    parser.add_argument("--viewers", type=int, default=10)
    args = parser.parse_args(argv)

    site = f"bench{os.getpid()}"
    http_port, zenoh_port = _free_port(), _free_port()
    endpoint = f"tcp/127.0.0.1:{zenoh_port}"
    data_dir = Path(tempfile.mkdtemp(prefix="rehab-bench-"))
    env = dict(os.environ, REHAB_SITE=site, REHAB_ZENOH_LISTEN=endpoint, REHAB_DATA_DIR=str(data_dir))
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": ROOT, "env": env}
    backend = subprocess.Popen([sys.executable, "-m", "backend.cli", "serve", "--port", str(http_port)], **quiet)
    device = subprocess.Popen(
        [sys.executable, "-m", "hardware.node", "--kind", "pneumatic", "--id", "rig-1", "--site", site,
         "--period-s", str(args.period_s), "--connect", endpoint],
        **quiet,
    )
    client = httpx.Client(base_url=f"http://127.0.0.1:{http_port}", timeout=10)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                if client.get("/api/health").status_code == 200:
                    break
            except httpx.TransportError:
                time.sleep(0.2)
        create_therapist(f"sqlite:///{data_dir / 'rehab.db'}")
        client.post("/api/auth/login", json={"username": "bench", "password": BENCH_PASSWORD}).raise_for_status()
        patient = client.post(
            "/api/patients",
            json={"name": "Bench", "birth_date": "1970-01-01", "sex": "other", "height_m": 1.7, "mass_kg": 70},
        )
        patient.raise_for_status()
        while time.monotonic() < deadline:
            try:
                devices = client.get("/api/devices").json()
                if any(d["id"] == "rig-1" and d["online"] and d["kind"] for d in devices):
                    break
            except httpx.TransportError:
                pass
            time.sleep(0.2)
        else:
            raise SystemExit("device did not come online in 30 s")
        body = {
            "patient_id": patient.json()["id"],
            "device_id": "rig-1",
            "mode": "active-assisted",
            "gains": {"K_ad_N_per_m": 15000.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0},
            "trajectory": {"kind": "sine", "amplitude_m": 0.02, "frequency_hz": 0.5},
        }
        r = client.post("/api/sessions", json=body)
        r.raise_for_status()
        session_id = r.json()["id"]
        ws_url = f"ws://127.0.0.1:{http_port}/api/sessions/{session_id}/stream"
        t0 = time.monotonic()
        cookie = "; ".join(f"{k}={v}" for k, v in client.cookies.items())
        counts = asyncio.run(_viewers(ws_url, cookie, args.viewers, args.duration_s))
        elapsed = time.monotonic() - t0
        read = client.get(f"/api/sessions/{session_id}").json()
        client.post(f"/api/sessions/{session_id}/stop")
        device_status = _device_status(endpoint, site)
    finally:
        client.close()
        for p in (device, backend):
            p.terminate()
        for p in (device, backend):
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()

    st = read["stats"]
    expected = st["frames"] + st["rejected"]["gap"]
    result = {
        "benchmark": "session_loop",
        "when_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}",
        "period_s": args.period_s,
        "duration_s": round(elapsed, 2),
        "viewers": args.viewers,
        "session_state_at_end": read["state"],
        "stop_reason": read["stop_reason"],
        "frames_per_s": round(st["frames"] / elapsed, 1),
        "period_error_p50_ms": round(st["period_error_p50_s"] * 1e3, 4),
        "period_error_p99_ms": round(st["period_error_p99_s"] * 1e3, 4),
        "command_latency_p99_ms": round(st["command_latency_p99_s"] * 1e3, 4),
        "missed_deadlines": st["missed_deadlines"],
        "missed_share_percent": round(100.0 * st["missed_deadlines"] / max(1, expected), 4),
        "frames_lost": st["rejected"]["gap"],
        "device": device_status,
        "viewer_samples_per_s": [round(c / elapsed, 1) for c in counts],
        "targets": {"period_error_p99_ms": 0.5, "missed_share_percent": 0.1},
    }
    result["meets_targets"] = (
        result["period_error_p99_ms"] < 0.5 and result["missed_share_percent"] < 0.1
    )
    print(json.dumps(result, indent=2))
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "session_loop.json").write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
