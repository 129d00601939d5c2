"""Stopping a device run at any step (:func:`backend.identification.device_run.supervise` with a :class:`RunStop`).

Fakes stand in for the session manager, the rig and the compute pool (the over-Zenoh run is
tests/integration/test_identification_device_run.py's): a session's time advances at each poll, and a
fit or a design can be held pending, to be stopped while it runs. Wherever the stop comes (during an
excitation, while a session starts, while the run waits for the next pose or designs the next
excitation, during the final fit) the run fails with "stopped by <user> <where>", no session starts
after it, the sessions recorded so far stay on the row, and a pending fit or design is cancelled.
"""

from __future__ import annotations

import asyncio
import enum
import time
from types import SimpleNamespace

import numpy as np
import pytest

import backend.device.service
from tests.conftest import therapist_and_patient_database
from backend.identification import device_run
from backend.identification.device_run import COMPLETE_REASON, DeviceRunPlan, RunStop, fit_job, plan_job, supervise
from backend.identification.jobs import ProgressRegistry
from backend.identification.models import Identification
from backend.identification.service import start
from backend.patient.models import Patient

REASON = "stopped by ana"


class _State(str, enum.Enum):
    RUNNING = "running"
    STOPPED = "stopped"

    @property
    def finished(self) -> bool:
        return self is not _State.RUNNING


class _Telemetry:
    def __init__(self, runner):
        self.runner = runner

    def since(self, cursor):
        r = self.runner
        r.polls += 1
        if r.state.finished:
            return np.zeros((0, 4)), cursor
        r.t_s += r.step_s
        return np.array([[r.t_s, 0.0, 1.0, 1e-3]]), cursor + 1


class _Runner:
    """A session's loop: its time advances by ``step_s`` at each poll, until it is stopped."""

    def __init__(self, step_s: float = 0.05):
        self.state, self.stop_reason, self.stops = _State.RUNNING, None, []
        self.t_s, self.step_s, self.polls = 0.0, step_s, 0
        self.telemetry = _Telemetry(self)

    def request_stop(self, reason):
        self.stops.append(reason)
        if not self.state.finished:
            self.state, self.stop_reason = _State.STOPPED, reason

    def join(self, timeout=None):
        pass


class _Sessions:
    """The session manager's ``create_identification``: plan, then "start" a session.

    ``stop_at`` ("before-plan", "after-plan") has the run stopped from the manager's thread at that
    point, as a therapist's click may come while a configuration is being set up.
    """

    def __init__(self, stop_at: str | None = None):
        self.started: list[SimpleNamespace] = []
        self.stop_at = stop_at
        self.loop = self.stop = None  # set by _run

    def _stop_here(self, where: str) -> None:
        if self.stop_at == where:
            self.loop.call_soon_threadsafe(self.stop.request, REASON)
            while not self.stop.requested:
                time.sleep(0.001)

    def create_identification(self, *, plan_fn, **_):
        self._stop_here("before-plan")
        plan_fn({"kind": "pneumatic"})
        self._stop_here("after-plan")
        n = len(self.started) + 1
        session = SimpleNamespace(id=f"s{n}", runner=_Runner(), period_s=0.016, recording_path=f"/recordings/s{n}.mcap")
        self.started.append(session)
        return session


class _Pool:
    """The compute pool: plans and fits answer at once, unless held (then they wait, cancellable)."""

    def __init__(self, *, hold_fits=False, hold_designs=False):
        self.hold_fits, self.hold_designs = hold_fits, hold_designs
        self.fits: list[asyncio.Future] = []
        self.designs: list[asyncio.Future] = []

    def call(self, fn, *args, timeout_s=None, **kwargs):
        assert fn is plan_job
        return "plan-1"

    async def run(self, fn, *args, **kwargs):
        future = asyncio.get_running_loop().create_future()
        if fn is fit_job:
            self.fits.append(future)
            items = args[0]
            answer = {"result": {"parameters": {}}, "quality": [{"configuration": c, "fit_percent": 95.0} for _, c in items],
                      "suggestion": {"configuration": "1"}, "estimate": {}, "rel_std": []}
            hold = self.hold_fits
        else:
            assert fn is plan_job
            self.designs.append(future)
            answer, hold = f"plan-{len(self.designs) + 1}", self.hold_designs
        if not hold:
            future.set_result(answer)
        return await future


@pytest.fixture(scope="module")
def database(tmp_path_factory):
    """One migrated database for the module (migrating takes a second or two): a therapist and a patient."""
    database, ids = therapist_and_patient_database(f"sqlite:///{tmp_path_factory.mktemp('stop') / 'rehab.db'}")
    yield database, ids
    database.dispose()


@pytest.fixture
def db(database):
    """A running device identification of configurations 2 and 3, of its own."""
    database, ids = database
    with database.session() as s:
        row = start(s, patient=s.get(Patient, ids.patient), user_id=ids.user, source="device", configurations=["2", "3"])
        s.commit()
        return database, SimpleNamespace(**vars(ids), row=row.id)


@pytest.fixture
def rig(monkeypatch):
    """The rig's ``config`` queryable: every set-up asked of it."""
    asked = []
    monkeypatch.setattr(backend.device.service, "configure_device", lambda *_a, request, **_k: asked.append(request) or request)
    monkeypatch.setattr(device_run, "POLL_INTERVAL_S", 0.001)
    return asked


def _run(db, *, pool, sessions, when, configurations=("2", "3"), confirm_pose=False, duration_s=1.0):
    """Run :func:`supervise` and ``when(progress, stop, confirms)`` beside it until the run ends; the row then."""
    database, ids = db
    plan = DeviceRunPlan(identification_id=ids.row, patient_id=ids.patient, therapist_id=ids.user, device_id="rig-1",
                         configurations=tuple(configurations), duration_s=duration_s, seed=0, force_gain=10.0,
                         patient_limits={}, subject={}, device_info={}, confirm_pose=confirm_pose)
    registry = ProgressRegistry()
    registry.start(ids.row, records=len(configurations), configuration=configurations[0])
    devices = SimpleNamespace(site="t", refresh_info=lambda _id: {})

    async def main():
        stop, confirms = RunStop(), {}
        sessions.loop, sessions.stop = asyncio.get_running_loop(), stop
        run = asyncio.create_task(supervise(plan, sessions=sessions, devices=devices, pool=pool, db_factory=database,
                                            registry=registry, zenoh_session=None, confirms=confirms, stop=stop))
        while not run.done():
            progress = registry.get(ids.row)
            if progress is not None:
                when(progress, stop, confirms)
            await asyncio.sleep(0.001)
        await run
        assert stop.ended.is_set()

    asyncio.run(asyncio.wait_for(main(), 20.0))
    assert registry.get(ids.row) is None  # the progress ends with the run
    with database.session() as s:
        row = s.get(Identification, ids.row)
        return SimpleNamespace(status=row.status, error=row.error, result=row.result, session_ids=row.session_ids)


def test_a_run_not_stopped_ends_done_with_every_configuration_fitted(db, rig):
    sessions = _Sessions()
    row = _run(db, pool=_Pool(), sessions=sessions, when=lambda *_: None)
    assert row.status == "done", row.error
    assert [s.runner.stops for s in sessions.started] == [[COMPLETE_REASON]] * 2 and row.session_ids == ["s1", "s2"]
    assert rig == [{"setup": "admittance"}]  # set back at the end


def test_a_stop_during_an_excitation_stops_its_session_and_starts_nothing_more(db, rig):
    sessions, pool = _Sessions(), _Pool()

    def when(progress, stop, _):
        if progress["stage"] == "exciting" and progress["fraction"] > 0.2:
            stop.request(REASON)

    row = _run(db, pool=pool, sessions=sessions, when=when)
    assert row.status == "failed"
    assert row.error == f"{REASON} during configuration 2 (record 1 of 2): its excitation was stopped; its 1 session recording is kept"
    assert len(sessions.started) == 1 and sessions.started[0].runner.stops == [REASON]
    assert row.session_ids == ["s1"] and row.result == {"device": {
        "device_id": "rig-1", "configurations": ["2", "3"], "session_ids": ["s1"], "duration_s": 1.0, "seed": 0,
        "force_gain": 10.0}}
    assert pool.fits == [] and rig == [{"setup": "admittance"}]


def test_a_stop_while_the_run_waits_for_the_next_pose_abandons_the_fit_and_starts_nothing_more(db, rig):
    sessions, pool = _Sessions(), _Pool(hold_fits=True)

    def when(progress, stop, confirms):
        if progress["stage"] == "confirm-pose":
            if progress["record"] == 1:
                confirms[db[1].row].set()
            else:
                stop.request(REASON)

    row = _run(db, pool=pool, sessions=sessions, when=when, confirm_pose=True)
    assert row.status == "failed" and row.error == (
        f"{REASON} while the run waited for the pose of configuration 3 (2 of 2): nothing moved after the stop; "
        "its 1 session recording is kept")
    assert len(sessions.started) == 1 and sessions.started[0].runner.stops == [COMPLETE_REASON]
    assert len(pool.fits) == 1 and pool.fits[0].cancelled()  # record 1's fit, still running: abandoned
    assert row.session_ids == ["s1"] and "parameters" not in row.result


def test_a_stop_while_the_next_excitation_is_designed_cancels_the_design(db, rig):
    sessions, pool = _Sessions(), _Pool(hold_designs=True)

    def when(progress, stop, _):
        if pool.designs and not pool.designs[-1].done():
            stop.request(REASON)

    row = _run(db, pool=pool, sessions=sessions, when=when)
    assert row.status == "failed" and row.error.startswith(
        f"{REASON} between configurations, before configuration 3 (2 of 2) was set up: nothing moved after the stop")
    assert len(sessions.started) == 1 and pool.designs[0].cancelled() and pool.fits == []


def test_a_stop_during_the_fit_abandons_it_and_stores_no_result(db, rig):
    sessions, pool = _Sessions(), _Pool(hold_fits=True)
    # Record 2's design waits for record 1's fit: let that one answer, hold the last.
    pool_run = pool.run

    async def run(fn, *args, **kwargs):
        if fn is fit_job and len(args[0]) == 1:
            pool.hold_fits = False
            try:
                return await pool_run(fn, *args, **kwargs)
            finally:
                pool.hold_fits = True
        return await pool_run(fn, *args, **kwargs)

    pool.run = run

    def when(progress, stop, _):
        if progress["stage"] == "fitting":
            stop.request(REASON)

    row = _run(db, pool=pool, sessions=sessions, when=when)
    assert row.status == "failed"
    assert row.error == f"{REASON} during the fit: the fit was abandoned and no result stored; its 2 session recordings are kept"
    assert [s.runner.stops for s in sessions.started] == [[COMPLETE_REASON]] * 2
    assert len(pool.fits) == 2 and pool.fits[-1].cancelled()
    assert row.session_ids == ["s1", "s2"] and set(row.result) == {"device"}


def test_a_stop_while_a_configuration_is_set_up_starts_no_session(db, rig):
    sessions = _Sessions(stop_at="before-plan")
    row = _run(db, pool=_Pool(), sessions=sessions, when=lambda *_: None)
    assert row.status == "failed" and row.error == (
        f"{REASON} while configuration 2 (1 of 2) was being set up: nothing moved after the stop; nothing was recorded")
    assert sessions.started == [] and row.session_ids == []


def test_a_stop_while_a_session_starts_ends_it_before_its_first_poll(db, rig):
    sessions = _Sessions(stop_at="after-plan")  # too late for the plan's check: the manager starts the session
    row = _run(db, pool=_Pool(), sessions=sessions, when=lambda *_: None)
    assert len(sessions.started) == 1
    runner = sessions.started[0].runner
    assert runner.stops[0] == REASON and runner.polls == 0  # stopped before its force ramped up
    assert row.status == "failed" and row.error.startswith(f"{REASON} during configuration 2 (record 1 of 2)")
    assert row.session_ids == ["s1"]


def test_a_session_stopped_from_its_own_page_fails_the_run_with_the_sessions_reason(db, rig):
    """Not the run's stop: the session's (its live page, another backend): the run ends there all the same."""
    sessions, pool = _Sessions(), _Pool()

    def when(progress, _stop, _):
        if progress["stage"] == "exciting" and progress["fraction"] > 0.2:
            sessions.started[-1].runner.request_stop("stopped by user")

    row = _run(db, pool=pool, sessions=sessions, when=when)
    assert row.status == "failed" and row.error == (
        "configuration 2 (record 1 of 2) did not complete: session stopped (stopped by user); "
        "the run stopped there, its recordings are kept")
    assert len(sessions.started) == 1 and pool.fits == [] and row.session_ids == ["s1"]
