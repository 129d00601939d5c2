"""The session report: the pure PDF of hand-made summaries and series, and its route over written recordings.

The PDF is read back with pypdf: its page count, and its text, in which each
table cell is a line of its own.
"""

from __future__ import annotations

import io
import math
import uuid
from datetime import datetime, timedelta, timezone

import numpy as np
import pypdf
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.config import Settings
from backend.review.clinical import HEADLINE_KEYS
from backend.review.report import (
    MAX_PAGES,
    SessionFacts,
    format_number,
    knee_stability_margin,
    metric_rows,
    plot_channels,
    render_report,
)
from backend.session.models import SessionRecord
from backend.timeutil import utcnow
from backend.user.schemas import UserCreate
from backend.user.service import create_user
from tests.backend.test_clinical_summary import PERIOD_S, _values, cable_recording, knee_recording, write_recording
from tests.conftest import PASSWORD, USERS, free_port

PATIENT = "Zoë Łukasiewicz-O'Brien <&>"  # markup characters and letters beyond Latin-1 come out as written


def pdf_text(pdf: bytes) -> tuple[int, str]:
    """Page count and text (one stripped line per table cell or line of a paragraph)."""
    reader = pypdf.PdfReader(io.BytesIO(pdf))
    text = "\n".join(page.extract_text() for page in reader.pages)
    return len(reader.pages), "\n".join(line.strip() for line in text.splitlines())


# -- hand-made inputs -----------------------------------------------------------------------------
SETTINGS = {
    "pneumatic": {"K_ad_N_per_m": 15000.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0},
    "knee_exo": {"assist": {"w_f_rad_s": 10.0, "delta": 0.3, "alpha": 0.9, "beta_s": -0.01, "frequency_rad_s": 1.0,
                            "amplitude_rad": 0.3, "mean_rad": 0.35},
                 "design": {"ofac": {"alpha": 1.7321, "beta": 0.0412},
                            "bands": [{"alpha": 1.0031, "beta": 0.0011}, {"alpha": 1.0017, "beta": 0.0013}, {"alpha": 0.9997, "beta": 0.0008}],
                            "params": {"M_h_kg_m2": 3.38, "B_h_N_m_s_per_rad": 3.5, "K_h_N_m_per_rad": 54.7,
                                       "K_s_N_m_per_rad": 1905.0, "B_s_N_m_s_per_rad": 9.47},
                            "assistance_ratio": {"ofac": 1.61, "fuzzy_ofac": 1.83}, "worst_phase_ratio": 0.2871}},
    "cable": {"resist": {"alpha": 0.8, "K_tau": 0.8, "N_d": 2, "M_d_Nms2_per_rad": 1.0, "C_d_Nms_per_rad": 12.0,
                         "K_d_Nm_per_rad": 25.0, "f_min_N": 0.1, "f_max_N": 100.0, "df_max_N": 2.0, "lag_compensation": "none"},
              "calibration_id": 4},
}
MODES = {"pneumatic": "active-assisted", "knee_exo": "active-assisted", "cable": "active-resistive"}
ROM = {"pneumatic": {"stroke": "mm"}, "knee_exo": {"knee": "deg"}, "cable": {"hip": "deg", "knee": "deg"}}


def hand_summary(kind: str) -> dict:
    """A summary shaped like clinical_summary's, with distinct values (so each formatted figure is findable)."""
    headline = {}
    for i, key in enumerate(HEADLINE_KEYS[kind]):
        if key.endswith(("_frames", "_events")):
            headline[key] = i  # counts are ints
        elif key.endswith("_V"):
            headline[key] = 1e-4 * (1.0 + 0.137 * i)
        else:
            headline[key] = 1.0 + 3.1416 * i
    rom = {}
    for joint, unit in ROM[kind].items():
        rom[joint] = {"unit": unit, f"reached_min_{unit}": -11.5, f"reached_max_{unit}": 18.25, f"reached_span_{unit}": 29.75,
                      f"planned_min_{unit}": -20.0, f"planned_max_{unit}": 20.0, f"planned_span_{unit}": 40.0,
                      "planned_source": "trajectory", f"allowed_min_{unit}": -100.0, f"allowed_max_{unit}": 100.0,
                      "allowed_source": "patient_limits", "span_of_planned_pct": 74.38, "samples": 500}
    emg = None
    if kind == "knee_exo":
        emg = {"unit": "V", "channels": {m: {"rms_V": headline[f"emg_{m}_rms_V"]}
                                         for m in ("rectus_femoris", "vastus_medialis", "vastus_lateralis")}}
    return {
        "version": 1, "device_kind": kind, "mode": MODES[kind], "duration_s": headline["duration_s"], "recording_duration_s": 5.2,
        "range_of_motion": rom, "effort": {}, "shares": {"assisting_time_pct": 61.5} if kind == "knee_exo" else None,
        "tracking": {}, "emg": emg, "emg_normalisation": "none" if emg else None, "events": {"start": 1, "stop": 1},
        "safety": {"frames": 500, "lost_frames": 2, "commands": 498, "live_rejected": {"accepted": 497, "stale": 1, "nan": 2, "range": 0, "gap": 2}, "live_missed_deadlines": 0,
                   "truncated": False},
        "headline": headline, "notes": ["a note about the session"],
    }


def hand_series(kind: str, n: int = 400) -> dict:
    t = np.linspace(0.0, 5.0, n)
    channels = {}
    for i, name in enumerate(plot_channels(kind)):
        v = 0.02 * np.sin(2 * np.pi * 0.5 * t + i) if name.endswith(("_m", "_rad")) else 30.0 * np.cos(t + i)
        channels[name] = {"unit": "", "min": v - 0.001, "max": v + 0.001, "mean": v}
    return {"t_s": t, "n_samples": n * 10, "decimated": True, "channels": channels}


def hand_facts(kind: str, **changes) -> SessionFacts:
    facts = SessionFacts(
        session_id=str(uuid.uuid4()), patient_id=4711, patient_name=PATIENT, therapist_name="Dr. Tess Therapist",
        device_id=f"{kind}-7", device_kind=kind, mode=MODES[kind], state="stopped",
        started_at=datetime(2026, 5, 3, 9, 30, tzinfo=timezone.utc), stopped_at=datetime(2026, 5, 3, 9, 40, tzinfo=timezone.utc),
        stop_reason="stopped by user", settings=SETTINGS[kind],
        trajectory={"kind": "sine", "amplitude_m": 0.02, "frequency_hz": 0.5} if kind == "pneumatic" else None,
        limits={"pneumatic": {"x_c_m": [-0.1, 0.1], "max_force_N": 300.0}, "knee_exo": {"knee_rom_rad": [0.0, 1.6], "max_torque_N_m": 60.0},
                "cable": {"rom_rad": [[-1.2, 0.1], [0.0, 2.0]], "max_torque_Nm": 40.0}}[kind],
        period_s=0.016, exported_by="Ann Admin", generated_at=datetime(2026, 5, 3, 10, 0, tzinfo=timezone.utc),
    )
    return SessionFacts(**{**facts.__dict__, **changes})


EVENTS = [
    {"t_s": 0.05, "kind": "start", "detail": {"period_s": 0.016}},
    {"t_s": 2.0, "kind": "gain_change", "detail": {"K_ad_N_per_m": 12000.0, "C_ad_N_s_per_m": 20.0, "M_ad_kg": 0.0}},
    {"t_s": 3.5, "kind": "fault", "detail": {"reason": "device link lost"}},
    {"t_s": 4.9, "kind": "stop", "detail": {"reason": "stopped by user"}},
]
STABILITY = [{"label": "at start", "K_ad_N_per_m": 15000.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0, "ok": True,
              "spectral_radius": 0.96672, "max_spectral_radius": 0.98, "margin": 0.03328, "n_cases": 5,
              "leg_source": "the rig profile's leg"}]


# -- (a) the pure report --------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["pneumatic", "knee_exo", "cable"])
def test_report_has_the_facts_and_the_headline_as_formatted(kind):
    summary = hand_summary(kind)
    facts = hand_facts(kind)
    pdf = render_report(facts=facts, summary=summary, series=hand_series(kind), events=EVENTS,
                        stability=STABILITY if kind == "pneumatic" else ())
    assert pdf.startswith(b"%PDF-")
    pages, text = pdf_text(pdf)
    assert 1 <= pages <= MAX_PAGES
    assert PATIENT in text and "Patient id\n4711\n" in text
    assert "Dr. Tess Therapist" in text and f"{kind}-7" in text and MODES[kind] in text
    assert "2026-05-03 09:30:00 UTC" in text
    rows = metric_rows(summary)
    assert len(rows) == len(HEADLINE_KEYS[kind])
    for label, value, unit in rows:
        assert f"\n{value}\n{unit}\n" in text, (label, value, unit)  # the value cell, then its unit cell
    assert "Sign-off" in text and "Signature" in text and "Date" in text
    assert "device link lost" in text and "fault" in text  # the events, with their details
    # The validator's accepted frames and gaps are no rejections.
    assert "Rejected by the live validator: 3 frames (stale 1, nan 2)" in text.replace("\n", " ")
    if kind == "pneumatic":
        assert "0.967\n0.980\n0.0333\ninside the stable" in text  # radius, limit, margin, verdict
        assert "15000\nN/m" in text and "20.00\nmm" in text  # K_ad and the trajectory's amplitude in mm
    if kind == "knee_exo":
        assert "mV" in text and f"{format_number(summary['headline']['emg_rectus_femoris_rms_V'], scale=1e3)} mV" in text
        assert "1.732" in text  # the designed OFAC gain
        margin = knee_stability_margin(SETTINGS["knee_exo"]["design"])
        assert 0.0 < margin < 1.0 and "Stability margin, eq. 35" in text and f"\n{format_number(margin)}\n" in text


def test_formatting_gives_every_number_its_unit():
    rows = dict((label, (value, unit)) for label, value, unit in metric_rows(hand_summary("knee_exo")))
    assert rows["Duration (controller active)"] == ("1.000", "s")
    assert rows["Lost frames"][1] == "frames" and rows["E-stops"][1] == "events"
    assert rows["Exoskeleton torque, peak |T|"][1] == "N·m" and rows["Knee angle reached, lowest"][1] == "deg"
    assert rows["EMG rectus femoris, RMS"] == (format_number(1e-4 * (1 + 0.137 * 12), scale=1e3), "mV")
    assert format_number(float("nan")) == format_number(None) == "n/a"
    assert format_number(1234567.0) == "1234567" and format_number(-0.00001234) == "-1.23e-05"


def test_a_long_session_still_fits_three_pages():
    kind = "knee_exo"
    events = [{"t_s": 0.01 * i, "kind": "gain_change" if i % 2 else "fault", "detail": {"reason": "x" * 150}} for i in range(400)]
    summary = {**hand_summary(kind), "notes": [f"note {i}: " + "a long note " * 20 for i in range(40)]}
    pdf = render_report(facts=hand_facts(kind, stop_reason="y" * 250), summary=summary, series=hand_series(kind, 600),
                        events=events)
    pages, text = pdf_text(pdf)
    assert pages <= MAX_PAGES
    assert "more events are not listed here" in text


def test_a_report_without_series_or_events_says_so():
    pdf = render_report(facts=hand_facts("cable", stopped_at=None, state="running"), summary=hand_summary("cable"), series=None)
    pages, text = pdf_text(pdf)
    assert pages <= MAX_PAGES and "no samples recorded" in text and "No events were recorded." in text


# -- (c) the route, over recordings written like a session's ------------------------------------------
def pneumatic_recording(path) -> str:
    """A 0.5 Hz, 20 mm sine followed 1 mm behind, started with stable gains and changed live to too soft ones."""
    states, commands = [], []
    for seq in range(1, 301):
        x = 0.02 * math.sin(2 * math.pi * 0.5 * seq * PERIOD_S)
        states.append((seq, 0, _values("pneumatic", x_m=x, force_N=30.0 * math.cos(seq / 7.0), p1_Pa=2e5, p2_Pa=2e5)))
        if seq >= 11:
            commands.append((seq - 10, seq, (0.0, x + 0.001)))
    meta = {"mode": "active-assisted", "trajectory": {"kind": "sine", "amplitude_m": 0.02, "frequency_hz": 0.5},
            "limits": {"x_c_m": [-0.1, 0.1], "max_force_N": 300.0},
            "gains": {"K_ad_N_per_m": 15000.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0}, "stability_leg": None}
    return write_recording(path, "pneumatic", meta, states, commands,
                           events=[("gain_change", {"K_ad_N_per_m": 500.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0})])


class World:
    def __init__(self, app, tmp):
        self.app, self.tmp = app, tmp
        self.clients: dict[str, TestClient] = {}

    def client(self, name: str) -> TestClient:
        if name not in self.clients:
            c = TestClient(self.app, client=(f"10.0.3.{len(self.clients) + 10}", 50000))
            assert c.post("/api/auth/login", json={"username": name, "password": PASSWORD}).status_code == 200
            self.clients[name] = c
        return self.clients[name]

    def row(self, patient_id: int, path: str | None, *, kind: str, mode: str = "passive", gains: dict | None = None) -> str:
        sid = str(uuid.uuid4())
        with self.app.state.db.session() as db:
            db.add(SessionRecord(id=sid, patient_id=patient_id, therapist_id=self.therapist_id, device_id=f"{kind}-1",
                                 device_kind=kind, mode=mode, gains=gains or {}, trajectory={}, state="stopped",
                                 recording_path=path, started_at=utcnow() - timedelta(minutes=5), stopped_at=utcnow()))
            db.commit()
        return sid

    def audits(self, action: str) -> int:
        return self.client("admin").get("/api/audit", params={"action": action}).json()["total"]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    settings = Settings(site=f"r{uuid.uuid4().hex[:8]}", zenoh_listen=[f"tcp/127.0.0.1:{free_port()}"], data_dir=tmp / "data",
                        database_url=f"sqlite:///{tmp / 'rehab.db'}")
    app = create_app(settings)
    with TestClient(app):
        with app.state.db.session() as db:
            ids = {}
            for name, role in USERS.items():
                display = "Theo Therapist" if name == "therapist" else ""
                user = create_user(db, spec=UserCreate(username=name, password=PASSWORD, role=role, display_name=display))
                db.flush()
                ids[name] = user.id
            db.commit()
        w = World(app, tmp)
        w.therapist_id = ids["therapist"]
        body = {"name": "Ada Lovelace", "birth_date": "1960-02-03", "sex": "female", "height_m": 1.6, "mass_kg": 60}
        w.patient = w.client("therapist").post("/api/patients", json=body).json()["id"]
        others = w.client("therapist2").post("/api/patients", json={**body, "name": "Cy"}).json()["id"]
        w.pneumatic = w.row(w.patient, pneumatic_recording(tmp / "p.mcap"), kind="pneumatic", mode="active-assisted",
                            gains={"K_ad_N_per_m": 15000.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0})
        w.knee = w.row(w.patient, knee_recording(tmp / "k.mcap", mode="passive", muscle_N_m=-3.0), kind="knee_exo")
        w.cable = w.row(w.patient, cable_recording(tmp / "c.mcap", mode="passive"), kind="cable")
        w.no_file = w.row(w.patient, None, kind="pneumatic")
        (tmp / "junk.mcap").write_bytes(b"not an mcap file at all")
        w.junk = w.row(w.patient, str(tmp / "junk.mcap"), kind="pneumatic")
        w.elsewhere = w.row(others, pneumatic_recording(tmp / "o.mcap"), kind="pneumatic")
        yield w
        for c in w.clients.values():
            c.close()


def test_report_route_serves_an_audited_pdf_of_each_kind(world):
    therapist = world.client("therapist")
    for sid, kind in ((world.pneumatic, "pneumatic"), (world.knee, "knee_exo"), (world.cable, "cable")):
        before = world.audits("session.report.export")
        r = therapist.get(f"/api/sessions/{sid}/report.pdf")
        assert r.status_code == 200, r.text
        assert r.headers["content-type"] == "application/pdf"
        assert r.headers["content-disposition"] == f'attachment; filename="session-{sid}.pdf"'
        assert r.headers["cache-control"] == "no-store"
        pages, text = pdf_text(r.content)
        assert 1 <= pages <= MAX_PAGES
        assert "Ada Lovelace" in text and f"Patient id\n{world.patient}\n" in text and "Theo Therapist" in text
        assert f"{kind}-1" in text
        summary = therapist.get(f"/api/sessions/{sid}/clinical-summary").json()  # the stored one the report used
        for _label, value, unit in metric_rows(summary):
            assert f"\n{value}\n{unit}\n" in text, (kind, _label, value, unit)
        assert world.audits("session.report.export") == before + 1
    # The pneumatic gains' stability: the start's (15000 N/m, 15 N s/m, stable) and the live change's (500 N/m: chatter).
    _, text = pdf_text(therapist.get(f"/api/sessions/{world.pneumatic}/report.pdf").content)
    assert "Stability of the gains" in text
    start = text.index("at start\n15000\n15.00\n0\n")
    change = text.index("\n500.0\n15.00\n0\n")
    assert "inside the stable" in text[start:change] and "OUTSIDE the stable" in text[change:]


def test_report_route_refuses_what_it_must_and_audits_nothing_then(world):
    therapist = world.client("therapist")
    before = world.audits("session.report.export")
    assert therapist.get(f"/api/sessions/{uuid.uuid4()}/report.pdf").status_code == 404
    assert therapist.get(f"/api/sessions/{world.elsewhere}/report.pdf").status_code == 404  # not their patient
    assert world.client("therapist2").get(f"/api/sessions/{world.pneumatic}/report.pdf").status_code == 404
    assert world.client("viewer").get(f"/api/sessions/{world.pneumatic}/report.pdf").status_code == 404  # not assigned
    assert therapist.get(f"/api/sessions/{world.no_file}/report.pdf").status_code == 404
    assert therapist.get(f"/api/sessions/{world.junk}/report.pdf").status_code == 409
    assert world.audits("session.report.export") == before
    assert world.client("admin").get(f"/api/sessions/{world.elsewhere}/report.pdf").status_code == 200
    assert world.audits("session.report.export") == before + 1
