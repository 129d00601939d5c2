"""Helpers of the integration tests: start a session, collect its telemetry."""

from __future__ import annotations

import json
import time

import numpy as np
from websockets.sync.client import connect


def start_session(backend, *, K_ad=15000.0, C_ad=15.0, trajectory=None, device_id="rig-1", mode="active-assisted"):
    body = {
        "patient_id": backend.patient_id,
        "device_id": device_id,
        "mode": mode,
        "gains": {"K_ad_N_per_m": K_ad, "C_ad_N_s_per_m": C_ad, "M_ad_kg": 0.0},
        "trajectory": trajectory or {"kind": "hold", "amplitude_m": 0.0, "frequency_hz": 0.0},
    }
    r = backend.client.post("/api/sessions", json=body)
    assert r.status_code == 201, r.text
    return r.json()


def collect(backend, session_id: str, duration_s: float) -> tuple[dict[str, np.ndarray], list[dict]]:
    """Read the session's WebSocket stream for ``duration_s``; return columns and status messages."""
    url = backend.url.replace("http", "ws") + f"/api/sessions/{session_id}/stream"
    cookie = "; ".join(f"{k}={v}" for k, v in backend.client.cookies.items())
    columns: dict[str, list[float]] = {}
    statuses = []
    deadline = time.monotonic() + duration_s
    with connect(url, open_timeout=10, additional_headers={"Cookie": cookie}) as ws:
        while time.monotonic() < deadline:
            try:
                message = json.loads(ws.recv(timeout=max(0.01, deadline - time.monotonic())))
            except TimeoutError:
                break
            if message["type"] == "telemetry":
                for name, values in message["samples"].items():
                    columns.setdefault(name, []).extend(values)
            elif message["type"] == "session":
                statuses.append(message["session"])
                if message["session"]["state"] not in ("starting", "running"):
                    break
    return {k: np.asarray(v) for k, v in columns.items()}, statuses
