"""The whole loop over real loopback Zenoh: device node <-> backend session.

The backend runs in its own process (as in production), the device node in
the test process so its watchdog and flags can be read directly.
"""

from __future__ import annotations

import time

import numpy as np
import zenoh

from hardware.protocol import keys
from hardware.protocol.frames import StateFlags, decode
from hardware.zenoh_config import make_config
from tests.integration.helpers import collect, start_session

PERIOD_S = 0.016


def test_device_is_listed_with_kind_and_limits(backend, start_device):
    start_device()
    d = backend.wait_device("rig-1")
    assert d["kind"] == "pneumatic" and d["online"] and d["period_s"] == PERIOD_S
    assert d["info"]["hard_limits"]["x_m"] == [-0.125, 0.125]


def test_stable_gains_follow_the_desired_path(backend, start_device):
    start_device()
    sine = {"kind": "sine", "amplitude_m": 0.03, "frequency_hz": 0.25}
    s = start_session(backend, K_ad=15000.0, C_ad=15.0, trajectory=sine)
    data, statuses = collect(backend, s["id"], 6.0)
    backend.client.post(f"/api/sessions/{s['id']}/stop")
    assert statuses[-1]["state"] == "running", (statuses[-1]["stop_reason"], statuses[-1]["stats"])
    x, x_d, x_c, force = data["x_m"], data["x_d_m"], data["x_c_m"], data["force_N"]
    assert len(x) > 100
    late = slice(len(x) // 4, None)  # past the start-up transient
    # The admittance yields to the leg's passive force (x_c = x_d + F/K_ad approx.),
    # and the inner loop makes the piston follow x_c.
    assert np.corrcoef(x[late], x_d[late])[0, 1] > 0.95
    gain = np.std(x[late]) / np.std(x_d[late])
    assert 0.6 < gain < 1.2, gain
    assert np.sqrt(np.mean((x - x_c)[late] ** 2)) < 0.004
    assert np.max(np.abs(x)) < 0.05 and np.all(np.isfinite(force))


def test_unstable_gains_are_refused_with_the_nearest_stable_ones(backend, start_device):
    start_device()
    body = {"patient_id": backend.patient_id, "device_id": "rig-1", "mode": "active-assisted",
            "gains": {"K_ad_N_per_m": 100.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0}}
    r = backend.client.post("/api/sessions", json=body)
    assert r.status_code == 422 and "Nearest stable gains: K_ad =" in r.json()["detail"][0]["msg"], r.text
    assert backend.client.get("/api/devices/rig-1").json()["busy_session_id"] is None


def test_admittance_below_the_lower_boundary_diverges(unguarded_backend, start_device):
    # Seed 002: at C_ad = 15 N s/m the loop is unstable for K_ad below ~969 N/m,
    # through a real pole on the negative axis (a growing period-2 oscillation).
    # The backend refuses such gains; this one lets the simulator run them.
    backend = unguarded_backend
    start_device()
    s = start_session(backend, K_ad=100.0, C_ad=15.0)
    data, statuses = collect(backend, s["id"], 4.0)
    backend.client.post(f"/api/sessions/{s['id']}/stop")
    dx = np.abs(data["x_c_m"] - data["x_d_m"])
    n = len(dx)
    # From sensor noise (under a millimetre) at rest, the admittance offset grows by
    # a factor of about three a period until the valves' flow limits it at
    # centimetres, and stays there: an unstable loop, really closed through the rig.
    assert dx[0] < 0.002, dx[:3]
    assert np.max(dx[:10]) > 10 * dx[0]
    assert np.sqrt(np.mean(dx[n // 2 :] ** 2)) > 0.005


def _watch_state(backend, device_id, flags_seen):
    session = zenoh.open(make_config(mode="peer", connect=[backend.zenoh_endpoint]))

    def on_state(sample):
        frame = decode(sample.payload.to_bytes())
        flags_seen.append((time.monotonic(), frame.flags))

    sub = session.declare_subscriber(keys.device_key(backend.site, device_id, "state"), on_state)
    return session, sub


def test_estop_reaches_the_device_within_100_ms_and_latches(backend, start_device):
    node = start_device()
    flags_seen: list = []
    watcher, _sub = _watch_state(backend, "rig-1", flags_seen)
    try:
        s = start_session(backend)
        time.sleep(1.0)
        t_press = time.monotonic()
        r = backend.client.post(f"/api/sessions/{s['id']}/estop")
        assert r.status_code == 200 and r.json()["state"] == "estopped"
        time.sleep(0.5)
        latched = [t for t, f in flags_seen if t >= t_press and f & StateFlags.ESTOP_LATCHED]
        assert latched and latched[0] - t_press < 0.100, latched[:1]
        after = [f for t, f in flags_seen if t > latched[0]]
        assert all(f & StateFlags.ESTOP_LATCHED and f & StateFlags.SAFE_STATE for f in after)
        # Latched: a new session is refused until someone re-arms the device.
        r = backend.client.post(
            "/api/sessions",
            json={
                "patient_id": backend.patient_id,
                "device_id": "rig-1",
                "mode": "passive",
                "gains": {"K_ad_N_per_m": 15000, "C_ad_N_s_per_m": 15},
            },
        )
        assert r.status_code == 409 and "re-arm" in r.json()["detail"]
        assert node.status.estop_latched
        assert backend.client.post("/api/devices/rig-1/rearm").status_code == 200
        time.sleep(0.1)
        assert not node.status.estop_latched
        s2 = start_session(backend)
        assert backend.client.post(f"/api/sessions/{s2['id']}/stop").json()["state"] == "stopped"
    finally:
        watcher.close()


def test_killing_the_backend_puts_the_device_in_its_safe_state(backend, start_device):
    node = start_device()
    start_session(backend)
    time.sleep(1.0)
    assert not node.status.safe_state
    backend.kill()
    time.sleep(0.5)
    st = node.status
    assert st.safe_state and st.watchdog_tripped
    # Commands stopped with the backend (its session worker sees the pipe close);
    # the device's watchdog times its hold from the last command. Checked on the
    # device's own time stamps (device time: its periods run), not the test's clock.
    delay_s = st.safe_state_since_device_s - st.last_command_device_s
    assert node.watchdog_s - 1e-4 <= delay_s <= node.watchdog_s + PERIOD_S, delay_s


def test_live_gain_changes_are_checked_like_the_start(backend, start_device):
    start_device()
    s = start_session(backend, K_ad=15000.0, C_ad=15.0)
    r = backend.client.patch(f"/api/sessions/{s['id']}/gains", json={"K_ad_N_per_m": 8000.0, "C_ad_N_s_per_m": 20.0, "M_ad_kg": 0.0})
    assert r.status_code == 200 and r.json()["gains"]["K_ad_N_per_m"] == 8000.0
    r = backend.client.patch(f"/api/sessions/{s['id']}/gains", json={"K_ad_N_per_m": 100.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0})
    assert r.status_code == 422 and "Nearest stable gains" in r.json()["detail"][0]["msg"]
    time.sleep(0.3)
    read = backend.client.get(f"/api/sessions/{s['id']}").json()
    assert read["state"] == "running" and read["gains"]["K_ad_N_per_m"] == 8000.0
    backend.client.post(f"/api/sessions/{s['id']}/stop")
    assert backend.client.patch(f"/api/sessions/{s['id']}/gains", json={"K_ad_N_per_m": 9000.0, "C_ad_N_s_per_m": 20.0}).status_code == 409
    events = backend.client.get(f"/api/sessions/{s['id']}/recording/events").json()
    changes = [e for e in events if e["kind"] == "gain_change"]
    assert len(changes) == 1 and changes[0]["detail"]["K_ad_N_per_m"] == 8000.0


def test_a_normal_stop_releases_the_device_at_once_and_quietly(backend, start_device, caplog):
    import logging

    node = start_device()
    s = start_session(backend)
    time.sleep(0.5)
    assert not node.status.safe_state
    with caplog.at_level(logging.INFO, logger="hardware.node.runtime"):
        assert backend.client.post(f"/api/sessions/{s['id']}/stop").json()["state"] == "stopped"
        deadline = time.monotonic() + 5.0
        while not node.status.safe_state and time.monotonic() < deadline:
            time.sleep(0.01)
    st = node.status
    # The session's last command said so (RELEASE): the safe state follows at once, not
    # after the watchdog's hold, and the device logs an end, not a lost controller.
    assert st.safe_state and st.released and st.releases == 1
    assert "released by its session" in caplog.text and "watchdog tripped" not in caplog.text
    assert st.safe_state_since_device_s - st.last_command_device_s < node.watchdog_s
    # Released, the device takes the next session at once.
    s2 = start_session(backend)
    assert backend.client.post(f"/api/sessions/{s2['id']}/stop").json()["state"] == "stopped"
    assert node.status.releases == 2
