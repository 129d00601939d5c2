"""The EMG reference contraction (MVC) over loopback Zenoh, with the simulated knee
exoskeleton in a process of its own: the trial is a session (mode ``emg-reference``),
the simulated wearer contracts maximally when told, the stored per-muscle MVC
follows the simulator's EMG amplitudes, and a knee session recorded afterwards
has its EMG in %MVC beside volts (value_V / mvc_V * 100) in its clinical summary
and the EMG review routes, while a session recorded before stays in volts. Bad
input: unknown patient, no knee exoskeleton online, a viewer."""

from __future__ import annotations

import time

import pytest

from hardware.sim.emg import EmgConfig
from hardware.sim.knee_exo import MUSCLE_SHARES
from tests.integration.test_clinical_review import _stored

MUSCLES = ("rectus_femoris", "vastus_medialis", "vastus_lateralis")
RUN_S = 3.0


def _references(backend, patient_id=None) -> str:
    return f"/api/patients/{patient_id or backend.patient_id}/emg-references"


def _wait_finished(backend, reference_id: int, timeout_s: float = 90.0) -> tuple[dict, list[str]]:
    stages = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        r = backend.client.get(f"{_references(backend)}/{reference_id}")
        assert r.status_code == 200, r.text
        row = r.json()
        if row["status"] != "running":
            return row, stages
        stages.append(row["progress"]["stage"])
        time.sleep(0.3)
    raise AssertionError(f"EMG reference {reference_id} still running after {timeout_s} s")


def _knee_session(backend) -> str:
    body = {"patient_id": backend.patient_id, "device_id": "exo-1", "mode": "active-assisted"}
    r = backend.client.post("/api/sessions", json=body)
    assert r.status_code == 201, r.text
    session_id = r.json()["id"]
    time.sleep(RUN_S)
    stopped = backend.client.post(f"/api/sessions/{session_id}/stop").json()
    assert stopped["state"] == "stopped", stopped["stop_reason"]
    return session_id


def test_a_reference_contraction_puts_the_next_sessions_emg_in_percent_of_mvc(backend, device_process):
    therapist = backend.client
    # Bad input first: nothing online, nobody's patient, a viewer.
    r = therapist.post(_references(backend), json={})
    assert r.status_code == 409 and "no knee exoskeleton is online" in r.json()["detail"], r.text
    assert therapist.post(_references(backend, 999999), json={}).status_code == 404
    assert therapist.post(_references(backend), json={"device_id": ""}).status_code == 422
    assert therapist.post(_references(backend), json={"device_id": "exo-1", "extra": 1}).status_code == 422
    viewer = backend.login("viewer")
    assert viewer.post(_references(backend), json={"device_id": "exo-1"}).status_code in (403, 404)
    assert therapist.get(_references(backend)).json() == []

    device_process("exo-1", kind="knee_exo", patient="swing:3.8:0.5")
    assert therapist.post(_references(backend), json={"device_id": "nope"}).status_code == 404
    before = _knee_session(backend)  # no reference yet: volts only, and it stays so

    r = therapist.post(_references(backend), json={})  # the only knee exoskeleton online
    assert r.status_code == 202, r.text
    started = r.json()
    assert started["status"] == "running" and started["device_id"] == "exo-1" and started["mvc_V"] is None
    assert started["result"]["contraction"]["confirmed"] is True and started["progress"]["stage"] == "rest"
    trial = started["session_id"]
    live = therapist.get(f"/api/sessions/{trial}").json()
    assert live["mode"] == "emg-reference" and live["device_kind"] == "knee_exo", live
    assert live["assist"]["amplitude_rad"] == 0.0 and live["assist"]["mean_rad"] == pytest.approx(1.3963, abs=1e-3)
    # The device is the trial's: no second trial meanwhile.
    assert therapist.post(_references(backend), json={"device_id": "exo-1"}).status_code == 409

    done, stages = _wait_finished(backend, started["id"])
    assert done["status"] == "done", done["error"]
    assert "contract" in stages
    ended = therapist.get(f"/api/sessions/{trial}").json()
    assert ended["state"] == "stopped" and ended["stop_reason"] == "EMG reference trial complete", ended
    mvc_V, mvc_rms_V = done["mvc_V"], done["mvc_rms_V"]
    assert set(mvc_V) == set(MUSCLES) == set(mvc_rms_V)
    # The simulated wearer's push: the largest share's muscle at activation 1 (plus a 0.02 tone), the
    # others at their share of it; RMS amplitudes in mV at activation 1 from the EMG generator.
    amplitude_mV = dict(zip(MUSCLES, EmgConfig().amplitude_mV))
    for muscle, share in zip(MUSCLES, MUSCLE_SHARES):
        expected_V = amplitude_mV[muscle] * 1e-3 * (0.02 + share / max(MUSCLE_SHARES))
        assert mvc_rms_V[muscle] == pytest.approx(expected_V, rel=0.15), muscle
        assert 0.7 < mvc_V[muscle] / mvc_rms_V[muscle] < 0.9  # mean rectified over RMS: about sqrt(2/pi)
        assert done["result"]["contrast"][muscle] > 10
        assert 3.0 <= done["result"]["peak_t_s"][muscle] <= 7.5  # inside the push (onset 3 s, 4 s hold)
    assert done["result"]["window_s"] == 0.5 and done["result"]["protocol"]["hold_s"] == 4.0

    after = _knee_session(backend)
    summary = _stored(backend, after)
    r = therapist.get(f"/api/sessions/{after}/clinical-summary")
    assert r.status_code == 200 and r.json() == summary
    assert summary["emg_normalisation"] == "mvc"
    reference = summary["emg"]["reference"]
    assert reference["id"] == done["id"] and reference["session_id"] == trial and reference["mvc_V"] == mvc_V
    print("MVC [uV]:", {m: round(v * 1e6, 1) for m, v in mvc_V.items()}, "RMS at MVC [uV]:",
          {m: round(v * 1e6, 1) for m, v in mvc_rms_V.items()}, "session RMS [%MVC]:",
          {m: round(c["rms_pct_mvc"], 1) for m, c in summary["emg"]["channels"].items()})
    for muscle in MUSCLES:
        c = summary["emg"]["channels"][muscle]
        assert c["rms_pct_mvc"] == pytest.approx(100.0 * c["rms_V"] / mvc_rms_V[muscle], rel=1e-9)
        assert c["mean_envelope_pct_mvc"] == pytest.approx(100.0 * c["mean_envelope_V"] / mvc_V[muscle], rel=1e-9)
        assert c["peak_envelope_pct_mvc"] == pytest.approx(100.0 * c["peak_envelope_V"] / mvc_V[muscle], rel=1e-9)
        # A swing at part of the patient's capacity: active, and below the maximal push on average.
        # (The simulated swing gives 2.0-2.2 %MVC on the vasti, 3.7 % on rectus femoris: a bound
        # at 2.0 failed now and then; 1.0 still tells an active muscle from a silent channel.)
        assert 1.0 < c["rms_pct_mvc"] < 100.0 and c["mean_envelope_pct_mvc"] < 100.0
        assert summary["headline"][f"emg_{muscle}_rms_pct_mvc"] == c["rms_pct_mvc"]
    # The EMG review says the same.
    emg = therapist.get(f"/api/sessions/{after}/emg/summary").json()
    assert emg["normalisation"] == "mvc" and emg["reference"]["id"] == done["id"]
    for c in emg["channels"]:
        assert c["rms_pct_mvc"] == pytest.approx(summary["emg"]["channels"][c["name"]]["rms_pct_mvc"], rel=1e-9)
    series = therapist.get(f"/api/sessions/{after}/emg/series", params={"max_points": 200}).json()
    assert series["normalisation"] == "mvc"
    vl = series["channels"]["vastus_lateralis"]
    pairs = [(e, p) for e, p in zip(vl["envelope"], vl["envelope_pct_mvc"]) if e is not None]
    assert pairs and all(p == pytest.approx(100.0 * e / mvc_V["vastus_lateralis"], rel=1e-9) for e, p in pairs)

    # The session before the reference stays in volts, with the notice's "none".
    old = therapist.get(f"/api/sessions/{before}/clinical-summary").json()
    assert old["emg_normalisation"] == "none" and "reference" not in old["emg"]
    assert "rms_pct_mvc" not in old["emg"]["channels"]["vastus_lateralis"]
    assert old["headline"]["emg_vastus_lateralis_rms_pct_mvc"] is None
    assert therapist.get(f"/api/sessions/{before}/emg/summary").json()["normalisation"] == "none"
    # ... so comparing it with the later one stays in volts, and says why.
    cmp = therapist.get("/api/emg/compare", params={"assisted": after, "unassisted": before}).json()
    assert cmp["normalisation"] == "none" and cmp["reduction_basis"] == "V" and "only the assisted" in cmp["notice"]
    assert "assisted_rms_pct_mvc" not in cmp["channels"][0]

    # The list: newest first, the done one is current; one create entry; reads audited.
    history = therapist.get(_references(backend)).json()
    assert [h["id"] for h in history] == [done["id"]] and history[0]["status"] == "done"
    admin = backend.login("admin")
    entries = admin.get("/api/audit", params={"action": "patient.emg_reference.create",
                                              "patient_id": backend.patient_id}).json()["entries"]
    assert [int(e["target_id"]) for e in entries] == [done["id"]]
    assert admin.get("/api/audit", params={"action": "patient.emg_reference.read"}).json()["total"] >= 2
    assert therapist.get(f"{_references(backend)}/999999").status_code == 404
    assert backend.login("therapist2").get(_references(backend)).status_code == 404  # not their patient
