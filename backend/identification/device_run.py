"""Seed 003's identification on the pneumatic rig over Zenoh: a session per configuration, fitted from its recording.

For each configuration of the run (Table 1's, in the order asked), in the web
process (:func:`supervise`):

1. the excitation is designed and checked (:func:`backend.session.kinds.identification.plan`,
   in the compute pool): the force loop's stability on the leg, the patient's
   force limit and stroke;
2. the rig is put in the configuration through its ``config`` queryable (on a
   real rig the therapist sets the angles with the angle meter and confirms
   them; the simulated one takes them), and a session of mode
   ``identification`` plays the force as references (``CommandFlags.FORCE``),
   recorded to MCAP, stoppable and e-stoppable like every session;
3. once the excitation has run its course the session is stopped, and the
   record (the device's 1 kHz load-cell force and foot displacement, topic
   ``/raw/samples``) is read from the recording and fitted, pooled with the
   records before it (:func:`fit_job`, compute pool). The fit runs while the
   next configuration is excited; the design of record ``k`` uses the fit of
   records ``1..k-2`` (finished by then: it had a whole excitation's time), so
   which fit designs which record does not depend on the machine's speed. The
   measurements do: sensor noise, and where the session's stop falls.

The pooled fit of all records is stored as an identification of source
``device`` with its ``session_ids``; the stability region then uses it as it
uses every identification (:func:`backend.identification.service.latest_leg`).
Any other end of a session (a user's stop, an e-stop, a fault, a lost link)
fails the run with that reason; the sessions recorded so far stay listed and
their recordings readable. A stop of the run itself (:class:`RunStop`, ``POST
/api/identifications/{id}/stop``) may come at any step: during an excitation
(its session is stopped), while a pose is awaited or the next excitation
designed, during the fit (the job is cancelled, or its result dropped); no
session starts after it, and the run fails with who stopped it and where. The
rig is set back to its admittance set-up at the end, whatever happened.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from backend.identification.records import SAFE_DISPLACEMENT_LIMIT_M, Configuration, Record, RecordError, parse_configuration, validate_record

__all__ = [
    "DeviceRunError",
    "DeviceRunStopped",
    "DeviceRunPlan",
    "RunStop",
    "COMPLETE_REASON",
    "MIN_DURATION_S",
    "MAX_DURATION_S",
    "record_from_recording",
    "fit_job",
    "plan_job",
    "supervise",
]

log = logging.getLogger(__name__)

#: Shortest excitation per configuration: the leg's slow modes are at 0.4-1.2 Hz,
#: a record must hold a few of their periods for the fit to stand on.
MIN_DURATION_S = 5.0
#: Longest excitation per configuration (the paper's 20 s, with room).
MAX_DURATION_S = 60.0
#: The stop reason of a configuration that ran its course (the only one that gives a record).
COMPLETE_REASON = "identification excitation complete"
#: Zero force after the excitation before the stop, so the record holds the leg's settling [s].
TAIL_S = 0.5
#: Samples kept before the first force command (the leg at rest in its pose) [s].
PRE_S = 0.25
#: Longest a configuration may take beyond its duration (slow start, late telemetry) [s].
TELEMETRY_GRACE_S = 15.0
POLL_INTERVAL_S = 0.1
#: Live samples sent to the page: one in this many telemetry rows (all: 62.5 Hz, a smooth trace).
LIVE_EVERY = 1
SUPERVISION_ENDED_REASON = "identification: its supervision ended before the session did"
#: Longest a run waits for the therapist to confirm a configuration's pose [s].
CONFIRM_TIMEOUT_S = 600.0
NO_PROGRESS_REASON = "identification: the session's telemetry stopped progressing"


class DeviceRunError(ValueError):
    """A run that cannot go on (plain, so it survives the compute pool); the message says why."""


class DeviceRunStopped(DeviceRunError):
    """A user stopped the run; the message says who, at which step, and what was kept."""


class RunStop:
    """A user's stop of a device run, whenever it comes: who asked, and the event the supervision waits on.

    The run may be exciting a configuration, waiting for a pose, designing the
    next excitation or fitting: :func:`supervise` waits on :meth:`wait` beside
    each of those, so a stop ends the run at once, and it checks
    :attr:`requested` before each step that would move the rig. Call
    :meth:`request` in the event loop's thread (the stop route);
    :attr:`requested` may be read from any thread. :attr:`ended` is set once
    the run has ended and its row is stored.

    Examples
    --------
    >>> stop = RunStop()
    >>> stop.request("stopped by ana"), stop.request("stopped by ben"), stop.reason
    (True, False, 'stopped by ana')
    """

    def __init__(self) -> None:
        self.reason: str | None = None
        self._requested = asyncio.Event()
        self.ended = asyncio.Event()

    @property
    def requested(self) -> bool:
        return self.reason is not None

    def request(self, reason: str) -> bool:
        """Stop the run with ``reason`` (e.g. ``"stopped by ana"``); ``False`` if it was stopped already (the first reason stays)."""
        if self.reason is not None:
            return False
        self.reason = reason
        self._requested.set()
        return True

    async def wait(self) -> None:
        await self._requested.wait()

    async def sleep(self, seconds: float) -> None:
        """Sleep ``seconds``, or less if the stop comes meanwhile."""
        try:
            await asyncio.wait_for(self._requested.wait(), seconds)
        except TimeoutError:
            pass


@dataclass(frozen=True)
class DeviceRunPlan:
    """A checked request: who, on which rig, which configurations, how long, which seed and gain."""

    identification_id: int
    patient_id: int
    therapist_id: int
    device_id: str
    configurations: tuple[str, ...]
    duration_s: float
    seed: int
    force_gain: float
    patient_limits: dict
    subject: dict
    device_info: dict
    #: Wait for the therapist to confirm each configuration's pose (set with the angle meter)
    #: before it is set up: a real rig's way; the simulated rig takes the pose itself.
    confirm_pose: bool = False


# -- computation (compute pool) --------------------------------------------------------------------
def plan_job(info: dict, patient_limits: dict, subject: dict, label: str, *, estimate: dict | None, rel_std,
             duration_s: float, seed: int, force_gain: float):
    """:func:`backend.session.kinds.identification.plan` from JSON-ready arguments (for the compute pool).

    Raises ``SessionError`` (a plain exception carrying status and message) as the plan does.
    """
    from backend.identification.subject import SubjectError, subject_from_dict
    from backend.session.errors import SessionError
    from backend.session.kinds import identification
    from hardware.plants.leg3dof import TABLE3_NOMINAL, LegParameters

    try:
        leg = subject_from_dict(subject)
    except SubjectError as exc:
        raise SessionError(422, f"subject: {exc}") from None
    params = TABLE3_NOMINAL if estimate is None else LegParameters(**estimate)
    return identification.plan(info=info, patient_limits=patient_limits, subject=leg,
                               configuration=parse_configuration(label), estimate=params, rel_std=rel_std,
                               duration_s=duration_s, seed=seed, force_gain=force_gain)


def record_from_recording(path: str, configuration: Configuration) -> Record:
    """The record of one identification session: the device's 1 kHz force and displacement around the excitation.

    The span is the device clock's: from :data:`PRE_S` before the state frame
    the first force command answered to the last one's (the session's
    :data:`TAIL_S` of zero force included). The samples are the recording's
    :func:`~backend.recording.reader.sample_stream` (blocks in sequence order,
    repeats dropped); a sample's time is its block's ``t_ns`` less the samples
    after it in the block.

    Raises
    ------
    DeviceRunError
        No force command, no samples, a lost sample block within the span, or
        samples the record checks refuse (non-finite, beyond the safe band).
    """
    from backend.recording.reader import RecordingError, open_recording, sample_stream
    from hardware.protocol.frames import CommandFlags

    try:
        rec = open_recording(path)
        answered = {c.state_seq for c, _ in rec.frames("command") if c.flags & CommandFlags.FORCE}
        t_state = [s.t_ns for s, _ in rec.frames("state") if s.seq in answered]
        stream = sample_stream(rec)
    except (RecordingError, OSError) as exc:
        raise DeviceRunError(f"configuration {configuration.label}: unreadable recording ({exc})") from None
    if not t_state:
        raise DeviceRunError(f"configuration {configuration.label}: the recording holds no force command")
    if not stream.blocks:
        raise DeviceRunError(f"configuration {configuration.label}: the recording holds no device samples (topic /raw/samples)")
    start_ns, end_ns = min(t_state) - PRE_S * 1e9, max(t_state)
    block_end = np.append(stream.block_start[1:], stream.n_samples)  # one past each block's last sample
    block = np.repeat(np.arange(stream.blocks), block_end - stream.block_start)  # each sample's block
    t_ns = stream.t_ns[block] - (block_end[block] - 1 - np.arange(stream.n_samples)) * (1e9 / stream.sample_rate_hz)
    inside = (t_ns >= start_ns) & (t_ns <= end_ns)
    if not inside.any():
        raise DeviceRunError(f"configuration {configuration.label}: no device samples during the excitation")
    # Only a block lost within the span matters (the stream's own gap count is the whole recording's).
    kept = stream.seq[np.unique(block[inside])]
    lost = int(np.sum(np.diff(kept) - 1))
    if lost:
        raise DeviceRunError(f"configuration {configuration.label}: {lost} block(s) of device samples were lost during "
                             "the excitation; a record with a gap cannot be fitted (run this configuration again)")
    try:  # by name when the recorder was given them (the rig's info), else the rig's order
        force, displacement = ((stream.channel("force_N"), stream.channel("displacement_m")) if stream.channels
                               else (stream.samples[0], stream.samples[1]))
    except (KeyError, IndexError) as exc:
        raise DeviceRunError(f"configuration {configuration.label}: the device samples hold no force and displacement "
                             f"({exc})") from None
    force, displacement = force[inside], displacement[inside]  # boolean indexing: copies
    t_s = np.arange(force.size) / stream.sample_rate_hz
    try:
        validate_record(t_s, force, displacement, safe_limit_m=SAFE_DISPLACEMENT_LIMIT_M, what=f"configuration {configuration.label}")
    except RecordError as exc:
        raise DeviceRunError(str(exc)) from None
    return Record(configuration, t_s, force, displacement, source=f"device session {rec.session_id}")


def _quality(record: Record, fit) -> dict:
    """A record's fit quality: the simulated output's NRMSE fit (MATLAB ``compare``'s percentage) and the residuals."""
    spread = float(np.std(record.displacement_m))
    fit_percent = 100.0 * (1.0 - fit.simulation_rms_m / spread) if spread > 0 else None
    return {"configuration": record.configuration.label, "fit_percent": None if fit_percent is None else round(fit_percent, 2),
            "simulation_rms_m": fit.simulation_rms_m, "rms_residual_m": fit.rms_residual_m,
            "validation_rms_m": fit.validation_rms_m, "n_samples": record.n_samples}


def fit_job(items: list[tuple[str, str]], subject: dict, *, duration_s: float, sample_rate_hz: float, seed: int) -> dict:
    """Read the records of ``items`` (``(recording_path, configuration)``) and fit them pooled (in a compute worker).

    Returns
    -------
    dict
        ``result`` (:meth:`IdentificationResult.to_dict` with traces and the
        per-configuration foot models), ``quality`` per record, ``suggestion``
        (the configuration to record next) and ``estimate`` / ``rel_std`` (for
        the next design).

    Raises
    ------
    DeviceRunError
        A record that cannot be read, or a fit that fails.
    """
    from backend.identification.pem import IdentificationError, fit_foot_models_by_configuration, fit_pooled
    from backend.identification.rig import suggest_after
    from backend.identification.subject import SubjectError, subject_from_dict

    try:
        leg = subject_from_dict(subject)
    except SubjectError as exc:
        raise DeviceRunError(f"subject: {exc}") from None
    records = [record_from_recording(path, parse_configuration(label)) for path, label in items]
    try:
        result = fit_pooled(records, leg)
    except (IdentificationError, np.linalg.LinAlgError, ValueError) as exc:  # ValueError: a fit that left the physical range
        raise DeviceRunError(f"the pooled fit of {len(records)} record(s) failed ({exc})") from None
    foot = fit_foot_models_by_configuration(records)
    suggestion = suggest_after(result, leg, records, amplitude_m=0.01, duration_s=duration_s,
                               sample_rate_hz=sample_rate_hz, seed=seed)
    return {
        "result": {**result.to_dict(traces=True), "foot_model": {label: f.to_dict() for label, f in foot.items()}},
        "quality": [_quality(r, f) for r, f in zip(records, result.records)],
        "suggestion": suggestion,
        "estimate": result.values_as_parameters().as_dict(),
        "rel_std": [p.rel_std if math.isfinite(p.rel_std) else 10.0 for p in result.parameters.values()],
    }


# -- supervision (web process) ---------------------------------------------------------------------
def _angles(label: str) -> list[float]:
    return [float(a) for a in parse_configuration(label).angles_deg]


async def _follow(session, *, duration_s: float, on_progress, stop: RunStop) -> None:
    """Follow one configuration's session until its excitation has run, then stop it (see :data:`COMPLETE_REASON`).

    A stop of the run stops the session at once, with the stop's reason.
    """
    runner = session.runner
    cursor = 0
    give_up = time.monotonic() + duration_s + TAIL_S + TELEMETRY_GRACE_S
    while not runner.state.finished:
        if stop.requested:
            runner.request_stop(stop.reason)
            break
        rows, cursor = runner.telemetry.since(cursor)
        t_s = float(rows[-1, 0]) if len(rows) else None
        if len(rows):
            live = rows[::LIVE_EVERY]
            on_progress(t_s, {"t_s": [round(float(v), 4) for v in live[:, 0]],
                              "force_N": [round(float(v), 3) for v in live[:, 2]],
                              "displacement_m": [round(float(v), 7) for v in live[:, 3]]})
        if t_s is not None and t_s >= duration_s + TAIL_S:
            runner.request_stop(COMPLETE_REASON)
            break
        if time.monotonic() > give_up:
            runner.request_stop(NO_PROGRESS_REASON)
            break
        await stop.sleep(POLL_INTERVAL_S)
    await asyncio.to_thread(runner.join, 20.0)  # after the join the recorder has closed the file


async def supervise(plan: DeviceRunPlan, *, sessions, devices, pool, db_factory, registry, zenoh_session,
                    confirms: dict | None = None, stop: RunStop | None = None) -> None:
    """Run the whole protocol on the rig and store the result (see the module docstring). Never raises.

    ``stop`` (:class:`RunStop`) ends the run at whatever step it is: the
    session being excited is stopped, a wait for a pose, a design or a fit is
    abandoned (its compute job cancelled, or its result dropped if a worker has
    it already), no session starts after it, and the row fails with the stop's
    reason and the step it came at.
    """
    from backend.device.service import DeviceConfigError, configure_device
    from backend.identification.service import finish, set_session_ids
    from backend.session.errors import SessionError

    rid = plan.identification_id
    n = len(plan.configurations)
    stop = stop if stop is not None else RunStop()
    session_ids: list[str] = []
    items: list[tuple[str, str]] = []
    fits: list[asyncio.Future] = []  # fits[k]: the pooled fit of records 1..k+1
    quality: list[dict] = []
    result = error = None
    current = None
    period_s = None

    def report(**fields) -> None:
        registry.update(rid, fields)

    def protocol() -> dict:
        return {"device_id": plan.device_id, "configurations": list(plan.configurations), "session_ids": list(session_ids),
                "duration_s": plan.duration_s, "seed": plan.seed, "force_gain": plan.force_gain}

    def store_sessions() -> None:
        with db_factory.session() as db:
            set_session_ids(db, identification_id=rid, session_ids=list(session_ids))

    def stopped(during: str) -> DeviceRunStopped:
        kept = len(session_ids)
        recordings = ("nothing was recorded" if not kept else
                      f"its {kept} session recording{'s' if kept > 1 else ''} {'are' if kept > 1 else 'is'} kept")
        return DeviceRunStopped(f"{stop.reason} {during}; {recordings}")

    def where(k: int) -> str:  # "(record k of n)": the step list marks that step as the one that did not complete
        return f"configuration {plan.configurations[k]} (record {k + 1} of {n})"

    def before(k: int) -> str:
        return f"configuration {plan.configurations[k]} ({k + 1} of {n})"

    async def unless_stopped(awaitable, during: str):
        """``await awaitable``, unless the stop comes first: it is then cancelled and the run ends (``during`` says where)."""
        task = asyncio.ensure_future(awaitable)
        if not stop.requested:
            waiter = asyncio.ensure_future(stop.wait())
            try:
                await asyncio.wait({task, waiter}, return_when=asyncio.FIRST_COMPLETED)
            except asyncio.CancelledError:
                task.cancel()
                raise
            finally:
                waiter.cancel()
        if stop.requested:  # a result that came with the stop is dropped too: the user asked for no more
            task.cancel()
            raise stopped(during)
        return task.result()

    def fitted(k: int, done: asyncio.Future) -> None:
        if done.cancelled() or done.exception() is not None or stop.requested:
            return
        out = done.result()
        quality[:] = [{**q, "session_id": session_ids[i]} for i, q in enumerate(out["quality"])]
        report(fits=list(quality), suggestion=out["suggestion"]["configuration"], fitted_records=k + 1)

    def design(k: int, info: dict):
        """Plan record ``k`` (compute pool): at the fit of records 1..k-1 (see the module docstring)."""
        estimate = rel_std = None
        if k >= 2:
            previous = fits[k - 2].result()  # done: it had record k's whole excitation to finish
            estimate, rel_std = previous["estimate"], previous["rel_std"]
        return pool.run(plan_job, info, plan.patient_limits, plan.subject, plan.configurations[k], estimate=estimate,
                        rel_std=rel_std, duration_s=plan.duration_s, seed=plan.seed + k + 1, force_gain=plan.force_gain)

    planned = {}  # record index -> its checked plan, made before the pool takes the previous record's fit
    try:
        for k, label in enumerate(plan.configurations):
            if stop.requested:
                raise stopped(f"before {before(k)} was set up: nothing moved after the stop")
            report(record=k + 1, records=n, configuration=label, angles_deg=_angles(label), stage="setting-up",
                   fraction=0.0, overall=k / n, session_id=None, device_id=plan.device_id)
            ahead = planned.pop(k, None)
            if plan.confirm_pose:
                # The therapist sets the angles with the angle meter; nothing moves until they say so.
                confirmed = confirms.setdefault(rid, asyncio.Event())
                confirmed.clear()
                report(stage="confirm-pose")
                try:
                    await unless_stopped(asyncio.wait_for(confirmed.wait(), CONFIRM_TIMEOUT_S),
                                         f"while the run waited for the pose of {before(k)}: nothing moved after the stop")
                except TimeoutError:
                    raise DeviceRunError(f"configuration {label} (record {k + 1} of {n}): the pose was not confirmed within "
                                         f"{CONFIRM_TIMEOUT_S / 60:.0f} min; nothing moved") from None
                report(stage="setting-up")

            def plan_fn(info, k=k, ahead=ahead):
                # In the session manager's thread, its last step before the rig is set up and the session starts.
                checked = ahead if ahead is not None else pool.call(
                    plan_job, info, plan.patient_limits, plan.subject, plan.configurations[k], estimate=None, rel_std=None,
                    duration_s=plan.duration_s, seed=plan.seed + k + 1, force_gain=plan.force_gain, timeout_s=60.0)
                if stop.requested:
                    raise stopped(f"while {before(k)} was being set up: nothing moved after the stop")
                return checked

            current = await asyncio.to_thread(
                sessions.create_identification, patient_id=plan.patient_id, device_id=plan.device_id,
                therapist_id=plan.therapist_id, patient_limits=plan.patient_limits, plan_fn=plan_fn,
                seed=plan.seed + k + 1, duration_s=plan.duration_s)
            period_s = current.period_s
            session_ids.append(current.id)
            if stop.requested:  # it came while the session was starting: it ends before its force ramps up
                current.runner.request_stop(stop.reason)
            await asyncio.to_thread(store_sessions)
            report(stage="exciting", session_id=current.id, session_ids=list(session_ids))

            def on_progress(t_s, live, k=k, label=label):
                fraction = min(1.0, max(0.0, t_s / plan.duration_s))
                registry.update(rid, {"record": k + 1, "configuration": label, "stage": "exciting", "fraction": fraction,
                                      "overall": (k + fraction) / n, "live": live})

            await _follow(current, duration_s=plan.duration_s, on_progress=on_progress, stop=stop)
            state, reason = current.runner.state.value, current.runner.stop_reason
            if state == "stopped" and stop.requested and reason in (stop.reason, COMPLETE_REASON):
                raise stopped(f"during {where(k)}: its excitation was stopped" if reason != COMPLETE_REASON
                              else f"after {before(k)} was recorded")
            if not (state == "stopped" and reason == COMPLETE_REASON):
                raise DeviceRunError(f"configuration {label} (record {k + 1} of {n}) did not complete: session {state}"
                                     + (f" ({reason})" if reason else "")
                                     + "; the run stopped there, its recordings are kept")
            items.append((str(current.recording_path), label))
            current = None
            if k + 1 < n:  # the next plan first: the pool has one worker, and the fit below takes seconds
                between = f"between configurations, before {before(k + 1)} was set up: nothing moved after the stop"
                if k >= 1:
                    await unless_stopped(fits[k - 1], between)
                planned[k + 1] = await unless_stopped(design(k + 1, plan.device_info), between)
            job = asyncio.ensure_future(pool.run(fit_job, list(items), plan.subject, duration_s=plan.duration_s,
                                                 sample_rate_hz=1000.0, seed=plan.seed))
            job.add_done_callback(lambda done, k=k: fitted(k, done))
            fits.append(job)
        report(stage="fitting", fraction=0.0, overall=0.99)
        final = await unless_stopped(fits[-1], "during the fit: the fit was abandoned and no result stored")
        result = {**final["result"], "device": {
            **protocol(), "period_s": period_s,
            "quality": [{**q, "session_id": sid} for q, sid in zip(final["quality"], session_ids)],
            "suggestion": final["suggestion"]}}
    except (DeviceRunError, SessionError) as exc:
        error = getattr(exc, "message", None) or str(exc)
    except asyncio.CancelledError:
        error = "interrupted: the backend stopped during the run"
        raise
    except Exception as exc:  # whatever went wrong, the row must end, and say so
        log.exception("identification device run %s failed", rid)
        error = f"the device run failed ({type(exc).__name__})"
    finally:
        if current is not None and not current.runner.state.finished:
            current.runner.request_stop(stop.reason or SUPERVISION_ENDED_REASON)
        for job in fits:  # a queued fit never runs; a running one ends in its worker, its result dropped
            if not job.done():
                job.cancel()

        def wrap_up() -> None:
            if current is not None:
                current.runner.join(20.0)
            try:  # back to the seed-002 set-up: the rig's next session is an admittance one
                configure_device(zenoh_session, site=devices.site, device_id=plan.device_id, request={"setup": "admittance"},
                                 what="the admittance set-up")
            except DeviceConfigError as exc:
                log.warning("identification %s: %s", rid, exc)
            devices.refresh_info(plan.device_id)  # the device list shows the set-up it is in
            with db_factory.session() as db:
                set_session_ids(db, identification_id=rid, session_ids=list(session_ids))
                # A failed run keeps its protocol (which rig, which sessions), not a result.
                finish(db, identification_id=rid, result=result if error is None else {"device": protocol()}, error=error)

        try:
            await asyncio.shield(asyncio.to_thread(wrap_up))
        finally:
            if confirms is not None:
                confirms.pop(rid, None)
            registry.finish(rid)
            stop.ended.set()
