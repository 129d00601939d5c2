"""Storage, progress, the relax hint and the fit job of backend/calibration/service.py."""

from __future__ import annotations

import json
from datetime import date, timedelta
from types import SimpleNamespace

import pytest

from backend.calibration import service
from backend.calibration.models import CableCalibration
from backend.calibration.service import CalibrationRunError, ask_to_relax, finish, fit_job, history, latest_fit, mark_stale
from backend.database.core import Database, upgrade
from backend.patient.models import Patient
from backend.user.schemas import UserCreate
from backend.user.service import create_user
from backend.timeutil import utcnow

FIT = {"version": 1, "coef_hip": [0.0]}  # stored as given; sessions validate it (InnateTorqueFit.from_dict)


@pytest.fixture
def db(tmp_path):
    url = f"sqlite:///{tmp_path / 'rehab.db'}"
    upgrade(url)
    database = Database(url)
    with database.session() as s:
        user = create_user(s, spec=UserCreate(username="ana", password="correct-horse-battery", role="therapist"))
        patient = Patient(name="P", birth_date=date(1970, 1, 1), sex="female", height_m=1.7, mass_kg=65.0,
                          anthropometrics={}, limits={})
        s.add(patient)
        s.commit()
        ids = SimpleNamespace(user=user.id, patient=patient.id)
    with database.session() as s:
        yield s, ids
    database.dispose()


def _row(s, ids, **kw):
    patient = s.get(Patient, ids.patient)
    row = service.start(s, patient=patient, user_id=ids.user, device_id="cable-1", session_id="sid", relax={"asked": True})
    for k, v in kw.items():
        setattr(row, k, v)
    s.commit()
    return row


def test_a_finished_run_is_done_with_its_fit_and_a_failed_one_never_keeps_one(db):
    s, ids = db
    good, bad = _row(s, ids), _row(s, ids)
    finish(s, calibration_id=good.id, fit=FIT, result={"held_out_rms_Nm": {"hip": 0.0, "knee": 0.02}})
    finish(s, calibration_id=bad.id, fit=FIT, result={"x": 1}, error="the manoeuvre did not complete: session estopped")
    s.refresh(good), s.refresh(bad)
    assert good.status == "done" and good.fit == FIT and good.error is None and good.finished_at is not None
    assert bad.status == "failed" and bad.fit is None and bad.result is None and "estopped" in bad.error
    no_fit = _row(s, ids)
    finish(s, calibration_id=no_fit.id)
    s.refresh(no_fit)
    assert no_fit.status == "failed" and no_fit.error == "no fit"


def test_sessions_load_the_newest_successful_calibration(db):
    s, ids = db
    assert latest_fit(s, patient_id=ids.patient) is None
    older = _row(s, ids, created_at=utcnow() - timedelta(hours=2))
    finish(s, calibration_id=older.id, fit={"n": 1})
    newer = _row(s, ids, created_at=utcnow() - timedelta(hours=1))
    finish(s, calibration_id=newer.id, fit={"n": 2})
    failed = _row(s, ids)
    finish(s, calibration_id=failed.id, error="stopped by user")
    _row(s, ids)  # still running
    assert latest_fit(s, patient_id=ids.patient) == {"id": newer.id, "fit": {"n": 2}}
    assert [r.id for r in history(s, patient_id=ids.patient)][-2:] == [newer.id, older.id]
    assert latest_fit(s, patient_id=ids.patient + 1) is None


def test_rows_left_running_by_a_stopped_backend_fail_when_read(db):
    s, ids = db
    old = _row(s, ids, created_at=utcnow() - timedelta(seconds=service.STALE_AFTER_S + 5))
    mine = _row(s, ids, created_at=utcnow() - timedelta(seconds=service.STALE_AFTER_S + 5))
    fresh = _row(s, ids)
    assert mark_stale(s, running_here={mine.id}, patient_id=ids.patient) == 1
    for r in (old, mine, fresh):
        s.refresh(r)
    assert old.status == "failed" and "interrupted" in old.error
    assert mine.status == fresh.status == "running"


class _FakeZenoh:
    """Answers a get on the config key like a node would (or not at all)."""

    def __init__(self, answer):
        self.answer, self.asked = answer, []

    def get(self, key, payload=None, timeout=None):
        self.asked.append((key, json.loads(payload)))
        if self.answer is None:
            return []
        ok = SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: json.dumps(self.answer).encode()))
        return [SimpleNamespace(ok=None), SimpleNamespace(ok=ok)]


def test_the_relax_hint_is_confirmed_by_the_node_before_any_motion():
    info = {"config": {"patient": ["relax"]}}
    z = _FakeZenoh({"ok": True, "applied": {"patient": "relax"}})
    answer = ask_to_relax(z, site="demo", device_id="cable-1", info=info)
    assert answer == {"asked": True, "confirmed": True, "device": {"patient": "relax"}}
    assert z.asked == [("rehab/demo/devices/cable-1/config", {"patient": "relax"})]
    with pytest.raises(CalibrationRunError, match="did not confirm"):
        ask_to_relax(_FakeZenoh(None), site="demo", device_id="cable-1", info=info)
    with pytest.raises(CalibrationRunError, match="refused"):
        ask_to_relax(_FakeZenoh({"ok": False, "error": "no"}), site="demo", device_id="cable-1", info=info)


def test_a_device_without_the_hint_is_not_asked():
    z = _FakeZenoh({"ok": True})
    answer = ask_to_relax(z, site="demo", device_id="cable-9", info={"kind": "cable"})
    assert answer["asked"] is False and "therapist" in answer["how"] and z.asked == []


def test_the_fit_job_says_why_a_recording_cannot_be_fitted(tmp_path):
    with pytest.raises(CalibrationRunError, match="no fit"):
        fit_job(str(tmp_path / "missing.mcap"), 0.01, 20.0)
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file")
    with pytest.raises(CalibrationRunError, match="no fit"):
        fit_job(str(tmp_path / "junk.mcap"), 0.01, 20.0)


def test_the_table_is_in_the_migrations(db):
    s, _ = db
    assert s.query(CableCalibration).count() == 0
