"""Storage, progress, the relax hint, the fit job and the supervision of a run (backend/calibration/service.py)."""

from __future__ import annotations

import asyncio
import enum
import json
from datetime import timedelta
from types import SimpleNamespace

import numpy as np
import pytest

from backend.calibration import service
from backend.calibration.models import CableCalibration
from backend.calibration.service import CalibrationRunError, ask_to_relax, finish, fit_job, history, latest_fit, mark_stale
from tests.conftest import therapist_and_patient_database
from backend.patient.models import Patient
from backend.timeutil import utcnow

FIT = {"version": 1, "coef_hip": [0.0]}  # stored as given; sessions validate it (InnateTorqueFit.from_dict)


@pytest.fixture
def db(tmp_path):
    database, ids = therapist_and_patient_database(f"sqlite:///{tmp_path / 'rehab.db'}")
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


# -- supervise: the run's end decides between a fit and a failure ----------------------


class _State(str, enum.Enum):
    RUNNING = "running"
    STOPPED = "stopped"
    FAULTED = "faulted"

    @property
    def finished(self):
        return self is not _State.RUNNING


class _Buffer:
    def __init__(self):
        self.t_s, self.total = 0.0, 0

    def since(self, cursor):
        return np.array([[self.t_s]]) if self.total else np.zeros((0, 1)), self.total


class _Runner:
    """A session's loop: time advances by ``step_s`` each poll until stopped (or it faults at ``fault_at_s``)."""

    def __init__(self, buffer, step_s=0.5, fault_at_s=None):
        self.telemetry, self.step_s, self.fault_at_s = buffer, step_s, fault_at_s
        self.state, self.stop_reason, self.stops = _State.RUNNING, None, []

    @property
    def advancing(self):
        return self.state is _State.RUNNING

    def tick(self):
        if self.advancing:
            self.telemetry.t_s += self.step_s
            self.telemetry.total += 1
            if self.fault_at_s is not None and self.telemetry.t_s >= self.fault_at_s:
                self.state, self.stop_reason = _State.FAULTED, "knee angle 140 deg outside the patient's range"

    def request_stop(self, reason):
        self.stops.append(reason)
        self.state, self.stop_reason = _State.STOPPED, reason

    def join(self, timeout=None):
        pass


class _Pool:
    def __init__(self):
        self.jobs = []

    async def run(self, fn, *args):
        self.jobs.append((fn, args))
        return {"fit": {"n": 1}, "result": {"held_out_rms_Nm": {"hip": 0.0, "knee": 0.02}}}


def _supervise(database, calibration_id, runner, monkeypatch, duration_s=2.0):
    session = SimpleNamespace(runner=runner, recording_path="r.mcap", period_s=0.01)
    pool, progress = _Pool(), service.CalibrationProgress()
    progress.start(calibration_id, session_id="sid", duration_s=duration_s)
    monkeypatch.setattr(service, "POLL_INTERVAL_S", 0.001)
    real_latest = service._latest_t_s

    def latest(s):  # each poll lets the fake loop run on
        s.runner.tick()
        return real_latest(s)

    monkeypatch.setattr(service, "_latest_t_s", latest)
    asyncio.run(service.supervise(calibration_id=calibration_id, session=session, pool=pool, db_factory=database,
                                  progress=progress, duration_s=duration_s))
    assert progress.get(calibration_id) is None  # progress ends with the run
    return pool


@pytest.fixture
def database(db, tmp_path):
    s, ids = db
    return SimpleNamespace(session=lambda: _Same(s)), s, ids


class _Same:
    """The test's session as a context manager that does not close it."""

    def __init__(self, s):
        self.s = s

    def __enter__(self):
        return self.s

    def __exit__(self, *exc):
        return False


def test_a_manoeuvre_that_reaches_its_end_is_stopped_normally_and_fitted(database, monkeypatch):
    factory, s, ids = database
    row = _row(s, ids)
    runner = _Runner(_Buffer())
    pool = _supervise(factory, row.id, runner, monkeypatch)
    s.refresh(row)
    assert runner.stops == [service.COMPLETE_REASON]
    assert pool.jobs and pool.jobs[0][0] is service.fit_job and pool.jobs[0][1] == ("r.mcap", 0.01, 2.0)
    assert row.status == "done" and row.fit == {"n": 1} and "fit_s" in row.result


def test_a_manoeuvre_that_faults_is_failed_with_the_sessions_reason_and_never_fitted(database, monkeypatch):
    factory, s, ids = database
    row = _row(s, ids)
    pool = _supervise(factory, row.id, _Runner(_Buffer(), fault_at_s=1.0), monkeypatch)
    s.refresh(row)
    assert pool.jobs == [] and row.status == "failed" and row.fit is None
    assert row.error == "the manoeuvre did not complete: session faulted (knee angle 140 deg outside the patient's range)"


def test_a_session_whose_time_stops_coming_is_ended_and_failed(database, monkeypatch):
    factory, s, ids = database
    row = _row(s, ids)
    monkeypatch.setattr(service, "TELEMETRY_GRACE_S", 0.05)
    runner = _Runner(_Buffer(), step_s=0.0)
    pool = _supervise(factory, row.id, runner, monkeypatch, duration_s=0.01)
    s.refresh(row)
    assert runner.stops == [service.NO_PROGRESS_REASON] and pool.jobs == []
    assert row.status == "failed" and "telemetry stopped progressing" in row.error


def test_a_supervision_that_breaks_still_stops_the_robot(database, monkeypatch):
    """The manoeuvre has no end of its own (it rests until stopped): an error while
    following it must not leave the robot holding the leg."""
    factory, s, ids = database
    row = _row(s, ids)
    runner = _Runner(_Buffer())

    def broken(_session):
        raise RuntimeError("telemetry buffer gone")

    monkeypatch.setattr(service, "_latest_t_s", broken)
    session = SimpleNamespace(runner=runner, recording_path="r.mcap", period_s=0.01)
    progress = service.CalibrationProgress()
    progress.start(row.id, session_id="sid", duration_s=2.0)
    asyncio.run(service.supervise(calibration_id=row.id, session=session, pool=_Pool(), db_factory=factory,
                                  progress=progress, duration_s=2.0))
    s.refresh(row)
    assert runner.stops == [service.SUPERVISION_ENDED_REASON]
    assert row.status == "failed" and "RuntimeError" in row.error
