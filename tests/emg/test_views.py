"""The EMG review routes on recordings written like a session's: summary, series,
the assisted-versus-unassisted comparison, access, audit and bad input."""

from __future__ import annotations

import uuid

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.config import Settings
from backend.recording.writer import SessionRecorder
from backend.session.models import SessionRecord
from backend.user.schemas import UserCreate
from backend.user.service import create_user
from hardware.protocol.frames import EmgFrame, StateFrame, encode
from hardware.protocol.schemas import COMMAND_SCHEMAS, STATE_SCHEMAS
from hardware.sim.emg import EmgConfig, EmgGenerator
from tests.conftest import PASSWORD, USERS, free_port

T0_NS = 1_700_000_000_000_000_000
DURATION_S = 6.0
BLOCK = 20
FS = 1000.0


def write_knee_recording(path, *, activation: float, seed: int, drop_blocks=(), session_id: str = "s") -> str:
    """A knee session's recording: 100 Hz state frames, 20 ms EMG blocks of
    activation ``activation`` (volts), block numbers in ``drop_blocks`` lost."""
    kind = "knee_exo"
    state = STATE_SCHEMAS[kind]
    gen = EmgGenerator(EmgConfig(seed=seed))
    with SessionRecorder(
        path, session_id=session_id, device_id="exo-1", device_kind=kind, state_channels=state,
        command_channels=COMMAND_SCHEMAS[kind], metadata={"device_kind": kind}, fsync=False,
    ) as rec:
        n_state = int(DURATION_S * 100)
        zeros = tuple(0.0 for _ in state.names)
        n_blocks = int(DURATION_S * FS / BLOCK)
        for seq in range(1, n_blocks + 1):
            block_mV = gen.generate(np.full((3, BLOCK), activation))
            # Stamped at the end of the block, like the device node.
            t_ns = T0_NS + int((seq * BLOCK - 1) / FS * 1e9)
            if seq not in drop_blocks:
                frame = EmgFrame(seq, t_ns, FS, block_mV * 1e-3)
                rec.emg(frame, encode(frame), t_ns)
            # two state frames per block (10 ms period)
            for k in (0, 1):
                i = 2 * (seq - 1) + k
                if i < n_state:
                    sf = StateFrame(i + 1, T0_NS + i * 10_000_000, 0, 0, zeros)
                    rec.state(sf, encode(sf), sf.t_ns)
    return str(path)


class World:
    def __init__(self, app, tmp):
        self.app = app
        self.tmp = tmp
        self.clients: dict[str, TestClient] = {}

    def client(self, name: str | None) -> TestClient:
        key = name or "anonymous"
        if key not in self.clients:
            c = TestClient(self.app, client=(f"10.0.1.{len(self.clients) + 10}", 50000))
            if name:
                assert c.post("/api/auth/login", json={"username": name, "password": PASSWORD}).status_code == 200
            self.clients[key] = c
        return self.clients[key]

    def session_row(self, patient_id: int, path: str | None, *, kind: str = "knee_exo", mode: str = "active-assisted") -> str:
        sid = str(uuid.uuid4())
        with self.app.state.db.session() as db:
            db.add(SessionRecord(id=sid, patient_id=patient_id, therapist_id=1, device_id="exo-1", device_kind=kind, mode=mode,
                                 gains={}, trajectory={}, state="stopped", recording_path=path))
            db.commit()
        return sid


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("emg-views")
    settings = Settings(site=f"e{uuid.uuid4().hex[:8]}", zenoh_listen=[f"tcp/127.0.0.1:{free_port()}"], data_dir=tmp / "data",
                        database_url=f"sqlite:///{tmp / 'rehab.db'}")
    app = create_app(settings)
    with TestClient(app):
        with app.state.db.session() as db:
            for name, role in USERS.items():
                create_user(db, spec=UserCreate(username=name, password=PASSWORD, role=role))
            db.commit()
        w = World(app, tmp)
        therapist = w.client("therapist")
        body = {"name": "Ada", "birth_date": "1960-02-03", "sex": "female", "height_m": 1.6, "mass_kg": 60}
        w.patient = therapist.post("/api/patients", json=body).json()["id"]
        w.other_patient = therapist.post("/api/patients", json={**body, "name": "Bea"}).json()["id"]
        # Unassisted at activation 0.5, assisted at 0.3: the EMG's amplitude falls by 40 %.
        w.unassisted = w.session_row(w.patient, write_knee_recording(tmp / "u.mcap", activation=0.5, seed=1), mode="active-resistive")
        w.assisted = w.session_row(w.patient, write_knee_recording(tmp / "a.mcap", activation=0.3, seed=2))
        w.gappy = w.session_row(w.patient, write_knee_recording(tmp / "g.mcap", activation=0.5, seed=3, drop_blocks=(150, 151)))
        w.elsewhere = w.session_row(w.other_patient, write_knee_recording(tmp / "o.mcap", activation=0.5, seed=4))
        w.pneumatic = w.session_row(w.patient, None, kind="pneumatic")
        yield w
        for c in w.clients.values():
            c.close()


def _audit_count(world, action="session.review") -> int:
    return world.client("admin").get("/api/audit", params={"action": action}).json()["total"]


def test_summary_per_channel_in_volts_and_audited(world):
    before = _audit_count(world)
    r = world.client("therapist").get(f"/api/sessions/{world.unassisted}/emg/summary")
    assert r.status_code == 200, r.text
    s = r.json()
    assert s["unit"] == "V" and s["gaps"] == 0 and not s["normalised"]
    names = [c["name"] for c in s["channels"]]
    assert names == ["rectus_femoris", "vastus_medialis", "vastus_lateralis"]
    # EmgConfig's reference RMS is (0.35, 0.6, 0.55) mV at activation 1: at 0.5 the
    # band-passed RMS is about half of it (plus noise and hum, mostly filtered out).
    rms = np.array([c["rms"] for c in s["channels"]])
    assert np.allclose(rms / (0.5 * np.array([0.35e-3, 0.6e-3, 0.55e-3])), 1.0, atol=0.1), rms
    for c in s["channels"]:
        assert c["peak_envelope"] > c["mean_envelope"] > 0 and c["max_amplitude"] > 0 > c["min_amplitude"]
    assert _audit_count(world) == before + 1


def test_compare_is_table3_shaped_and_recovers_the_reduction(world):
    before = _audit_count(world)
    r = world.client("therapist").get(
        "/api/emg/compare", params={"assisted": world.assisted, "unassisted": world.unassisted}
    )
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["assisted"]["id"] == world.assisted and out["unassisted"]["mode"] == "active-resistive"
    assert [row["channel"] for row in out["channels"]] == ["rectus_femoris", "vastus_medialis", "vastus_lateralis"]
    for row in out["channels"]:
        # 0.5 -> 0.3 activation: 40 % less RMS, within 5 points (noise, other seeds).
        assert row["rms_reduction_pct"] == pytest.approx(40.0, abs=5.0), row
        assert row["assisted_rms"] < row["unassisted_rms"]
        assert row["mean_envelope_reduction_pct"] == pytest.approx(40.0, abs=5.0), row
    assert _audit_count(world) == before + 2  # one per session


def test_series_decimates_keeps_spikes_and_marks_gaps(world):
    c = world.client("therapist")
    full = c.get(f"/api/sessions/{world.assisted}/emg/series", params={"t0": 1.0, "t1": 2.0, "max_points": 20000}).json()
    assert not full["decimated"] and 990 <= full["n_samples"] <= 1001
    small = c.get(f"/api/sessions/{world.assisted}/emg/series", params={"t0": 1.0, "t1": 2.0, "max_points": 100}).json()
    assert small["decimated"] and len(small["t_s"]) == 100
    ch = "vastus_medialis"
    # min/max buckets keep the extremes of the full-rate signal
    assert max(small["channels"][ch]["raw_max"]) == pytest.approx(max(full["channels"][ch]["raw_max"]))
    assert min(small["channels"][ch]["raw_min"]) == pytest.approx(min(full["channels"][ch]["raw_min"]))
    env = [v for v in small["channels"][ch]["envelope"] if v is not None]
    assert len(env) == 100 and min(env) > 0
    gappy = c.get(f"/api/sessions/{world.gappy}/emg/series", params={"t0": 2.5, "t1": 3.5}).json()
    assert gappy["gaps"] == 1
    assert None in gappy["channels"][ch]["raw_min"]  # the lost 40 ms is a break in the line
    s = c.get(f"/api/sessions/{world.gappy}/emg/summary").json()
    assert s["gaps"] == 1 and all(ch_["rms"] > 0 for ch_ in s["channels"])


def test_bad_requests_get_clear_answers(world):
    c = world.client("therapist")
    r = c.get(f"/api/sessions/{world.pneumatic}/emg/summary")
    assert r.status_code == 404 and "no EMG" in r.json()["detail"]
    r = c.get("/api/emg/compare", params={"assisted": world.assisted, "unassisted": world.elsewhere})
    assert r.status_code == 422 and "different patients" in r.json()["detail"][0]["msg"]
    r = c.get("/api/emg/compare", params={"assisted": world.assisted, "unassisted": world.assisted})
    assert r.status_code == 422
    r = c.get(f"/api/sessions/{world.assisted}/emg/series", params={"t0": 3.0, "t1": 2.0})
    assert r.status_code == 422 and "t1 must be after t0" in r.json()["detail"][0]["msg"]
    assert c.get(f"/api/sessions/{uuid.uuid4()}/emg/summary").status_code == 404


def test_access_follows_the_patient(world):
    # therapist2 has no patient of ours: "not found", never the data
    other = world.client("therapist2")
    assert other.get(f"/api/sessions/{world.assisted}/emg/summary").status_code == 404
    assert other.get(f"/api/sessions/{world.assisted}/emg/series").status_code == 404
    r = other.get("/api/emg/compare", params={"assisted": world.assisted, "unassisted": world.unassisted})
    assert r.status_code == 404
    assert world.client(None).get(f"/api/sessions/{world.assisted}/emg/summary").status_code == 401
    assert world.client("admin").get(f"/api/sessions/{world.assisted}/emg/summary").status_code == 200
