"""A running knee session's assistance raised and lowered over loopback Zenoh: a change
inside eq. 36's feasible set is applied and recorded, one outside is refused with the
nearest feasible setting, which itself is accepted."""

from __future__ import annotations

import time

import numpy as np
import pytest

from backend.assist.controller import knee_design_params
from backend.assist.design import design
from backend.recording.reader import open_recording


def _start(backend, mode="active-assisted", **assist):
    body = {"patient_id": backend.patient_id, "device_id": "exo-1", "mode": mode}
    if assist:
        body["assist"] = assist
    r = backend.client.post("/api/sessions", json=body)
    assert r.status_code == 201, r.text
    return r.json()


def _patch(backend, session_id, **body):
    return backend.client.patch(f"/api/sessions/{session_id}/gains", json=body)


def _wait_running(backend, session_id, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        s = backend.client.get(f"/api/sessions/{session_id}").json()
        if s["state"] != "starting":
            return s
        time.sleep(0.1)
    return s


def test_live_assistance_inside_is_applied_and_recorded_outside_refused_with_the_nearest(backend, start_device):
    start_device("exo-1", kind="knee_exo", patient="swing:3.8:0.5")
    s = _start(backend)
    sid = s["id"]
    assert s["assist"]["assist_scale"] == 1.0
    time.sleep(1.0)  # some commands at the designed assistance first

    # inside the set: applied, the session shows it, the law runs it
    r = _patch(backend, sid, assist_scale=0.6)
    assert r.status_code == 200, r.text
    assert r.json()["assist"]["assist_scale"] == 0.6 and r.json()["assist"]["delta"] == 0.3
    time.sleep(1.0)

    # outside: refused with the rig's 422 shape and the nearest setting inside
    r = _patch(backend, sid, assist_scale=1.5)
    assert r.status_code == 422, r.text
    assert "Nearest feasible setting" in r.json()["detail"][0]["msg"]
    nearest = r.json()["nearest_feasible"]
    assert nearest["delta"] == 0.3 and 0.9 <= nearest["assist_scale"] < 1.5
    live = backend.client.get(f"/api/sessions/{sid}").json()
    assert live["state"] == "running" and live["assist"]["assist_scale"] == 0.6  # the refused one changed nothing

    # the nearest setting passes the same check
    r = _patch(backend, sid, **nearest)
    assert r.status_code == 200, r.text
    assert r.json()["assist"]["assist_scale"] == nearest["assist_scale"]
    # a new comfort bound: the schedule designed again for it
    r = _patch(backend, sid, delta=0.4)
    assert r.status_code == 200 and r.json()["assist"]["delta"] == 0.4, r.text

    # what the live page draws follows the current settings
    out = backend.client.get(f"/api/sessions/{sid}/assist", params={"feasible_set": "true"}).json()
    fs = out["feasible_set"]
    assert fs["delta"] == 0.4 and fs["assist_scale"] == nearest["assist_scale"]
    assert out["design"]["delta"] == 0.3  # the design at the start stays in the row

    # the rig's gains are not the knee's
    assert _patch(backend, sid, K_ad_N_per_m=1000.0, C_ad_N_s_per_m=15.0).status_code == 422
    time.sleep(0.5)
    assert backend.client.get(f"/api/sessions/{sid}").json()["state"] == "running"
    assert backend.client.post(f"/api/sessions/{sid}/stop").json()["state"] == "stopped"
    assert _patch(backend, sid, assist_scale=0.5).status_code == 409  # not running any more

    # recorded like the rig's: one gain_change event per accepted change, with what the law took
    events = backend.client.get(f"/api/sessions/{sid}/recording/events").json()
    changes = [e["detail"] for e in events if e["kind"] == "gain_change"]
    assert [(c["assist_scale"], c["delta"]) for c in changes] == [(0.6, 0.3), (nearest["assist_scale"], 0.3),
                                                                   (nearest["assist_scale"], 0.4)]
    params = knee_design_params()
    r = design(params, 10.0, 0.3, exo=None)
    assert changes[0]["rule_alpha"] == pytest.approx([1 + 0.6 * (a - 1) for a in r.schedule.alpha])
    # and the commands carry the gains in use: the designed alpha first, the scaled one after the change
    recording = open_recording(backend.data_dir / "recordings" / f"{sid}.mcap")
    alphas = np.array([frame.values[1] for frame, _raw in recording.frames("command")])
    designed, scaled = r.ofac.alpha, 1 + 0.6 * (r.ofac.alpha - 1)  # one band here: the rule is single-band OFAC
    assert np.isclose(alphas, designed, atol=1e-9).sum() > 50
    assert np.isclose(alphas, scaled, atol=1e-9).sum() > 50


def test_only_an_assisted_knee_session_takes_a_live_assistance_change(backend, start_device):
    start_device("exo-1", kind="knee_exo")
    s = _start(backend, "active-resistive", alpha=0.95, beta_s=-0.005)
    assert _wait_running(backend, s["id"])["state"] == "running"
    r = _patch(backend, s["id"], assist_scale=0.5)
    assert r.status_code == 422 and "only an active-assisted" in r.json()["detail"][0]["msg"], r.text
    assert "nearest_feasible" not in r.json()
    backend.client.post(f"/api/sessions/{s['id']}/stop")


def test_the_design_for_a_device_is_its_own_knees(backend, start_device):
    start_device("exo-1", kind="knee_exo")
    r = backend.client.post("/api/assist/design", json={"device_id": "exo-1", "w_f_rad_s": 10.0, "delta": 0.3})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["params"] == pytest.approx(knee_design_params().as_dict())
    (region,) = out["feasible_sets"]  # the simulated knee is overdamped: one band
    assert region["designed"]["alpha"] == pytest.approx(out["bands"][0]["alpha"])
