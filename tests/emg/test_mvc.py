"""The reference contraction (MVC): its amplitude from a synthetic EMG of known amplitude,
%MVC of a known signal, refused trials, and which reference a session uses."""

from __future__ import annotations

import math
from datetime import timedelta

import numpy as np
import pytest

from backend.emg.mvc import MIN_CONTRAST, MvcError, mvc_levels, percent_fields, percent_of_mvc
from backend.emg.pipeline import EmgPipelineConfig, process
from backend.emg.summary import session_summary

FS_HZ = 1000.0
NAMES = ("rectus_femoris", "vastus_medialis", "vastus_lateralis")
# Mean rectified value of a Gaussian over its RMS: what the linear envelope reads of a steady contraction.
MEAN_ABS_PER_RMS = math.sqrt(2.0 / math.pi)


def _carrier(n: int, seed: int) -> np.ndarray:
    """Unit-RMS multisine: tones at the odd frequencies 61-299 Hz, random phases, per channel.

    Inside the pipeline's 20-450 Hz band and clear of its 50 Hz notch; its power
    over any 500 ms window is exactly 1 (every cross term has a whole number of
    cycles there), so the amplitude of a held contraction is known in every
    window, not only on average; its sample values are close to Gaussian.
    """
    rng = np.random.default_rng(seed)
    f_hz = np.arange(61.0, 300.0, 2.0)
    t = np.arange(n) / FS_HZ
    phases = rng.uniform(0.0, 2 * np.pi, (3, f_hz.size))
    x = np.stack([np.sin(2 * np.pi * f_hz[:, None] * t[None, :] + ph[:, None]).sum(axis=0) for ph in phases])
    return x * math.sqrt(2.0 / f_hz.size)


def _trial(amplitude_V, *, rest=0.02, contract=(3.0, 7.0), duration_s=9.0, seed=0) -> np.ndarray:
    """Rest, a held contraction of RMS ``amplitude_V`` per channel between ``contract`` [s], rest."""
    n = int(duration_s * FS_HZ)
    t = np.arange(n) / FS_HZ
    level = np.where((t >= contract[0]) & (t < contract[1]), 1.0, rest)
    return np.asarray(amplitude_V, float)[:, None] * level[None, :] * _carrier(n, seed)


def _stretch(raw: np.ndarray, settle_s: float = 0.5):
    """As the reviews do it: zero-phase pipeline, filter start-up left out."""
    out = process(raw, EmgPipelineConfig(fs_hz=FS_HZ), zero_phase=True)
    skip = int(settle_s * FS_HZ)
    t = np.arange(raw.shape[1]) / FS_HZ
    return t[skip:], out.filtered[:, skip:], out.envelope[:, skip:]


def test_a_held_contraction_of_known_amplitude_gives_its_mvc():
    amplitude_V = np.array([2e-4, 4e-4, 5e-4])
    levels = mvc_levels([_stretch(_trial(amplitude_V))], FS_HZ, names=NAMES)
    assert [c.name for c in levels.channels] == list(NAMES) and levels.window_s == 0.5
    for c, a in zip(levels.channels, amplitude_V):
        # The band-pass keeps the carrier whole: RMS is the amplitude, the envelope its mean rectified value.
        assert c.mvc_rms_V == pytest.approx(a, rel=0.01)
        assert c.mvc_V == pytest.approx(MEAN_ABS_PER_RMS * a, rel=0.05)
        assert 3.0 <= c.peak_t_s <= 7.0  # the window lies inside the contraction
        assert c.rest_V == pytest.approx(0.02 * MEAN_ABS_PER_RMS * a, rel=0.3)
        assert c.contrast > 20
    d = levels.as_dict()
    assert set(d) == {"window_s", "mvc_V", "mvc_rms_V", "peak_t_s", "rest_V", "contrast"}
    assert d["mvc_V"]["vastus_lateralis"] == levels.channels[2].mvc_V


def test_percent_of_mvc_of_a_known_signal():
    amplitude_V = np.array([2e-4, 4e-4, 5e-4])
    reference = mvc_levels([_stretch(_trial(amplitude_V, seed=1))], FS_HZ, names=NAMES).as_dict()
    # A session at 30 % of the reference's amplitude throughout (another stretch of noise).
    n = int(20 * FS_HZ)
    session = 0.3 * amplitude_V[:, None] * _carrier(n, seed=2)
    out = process(session, EmgPipelineConfig(fs_hz=FS_HZ), zero_phase=True)
    summary = session_summary(out, names=NAMES)
    for c in summary.channels:
        pct = percent_fields(c.name, rms_V=c.rms, peak_envelope_V=c.peak_envelope, mean_envelope_V=c.mean_envelope,
                             reference=reference)
        assert pct["rms_pct_mvc"] == pytest.approx(30.0, abs=1.5)
        assert pct["mean_envelope_pct_mvc"] == pytest.approx(30.0, abs=1.5)
        assert pct["peak_envelope_pct_mvc"] > pct["mean_envelope_pct_mvc"]
        # Exactly the volts over the reference: value_V / mvc_V * 100.
        assert pct["rms_pct_mvc"] == pytest.approx(100.0 * c.rms / reference["mvc_rms_V"][c.name], rel=1e-12)
        assert pct["mean_envelope_pct_mvc"] == pytest.approx(100.0 * c.mean_envelope / reference["mvc_V"][c.name], rel=1e-12)


def test_percent_of_mvc_without_a_usable_reference_is_none():
    assert percent_of_mvc(1e-4, 2e-4) == pytest.approx(50.0)
    assert percent_of_mvc(None, 2e-4) is None and percent_of_mvc(1e-4, None) is None
    assert percent_of_mvc(1e-4, 0.0) is None and percent_of_mvc(1e-4, -1.0) is None
    assert percent_of_mvc(float("nan"), 1e-4) is None
    pct = percent_fields("gastrocnemius", rms_V=1e-4, peak_envelope_V=1e-4, mean_envelope_V=1e-4,
                         reference={"mvc_V": {"vastus_lateralis": 1e-4}, "mvc_rms_V": {}})
    assert pct == {"rms_pct_mvc": None, "peak_envelope_pct_mvc": None, "mean_envelope_pct_mvc": None}


def test_a_trial_without_contraction_flat_or_too_short_is_refused():
    quiet = _trial(np.array([2e-4, 4e-4, 5e-4]), rest=1.0)  # the same level throughout: no contraction
    with pytest.raises(MvcError, match="no contraction"):
        mvc_levels([_stretch(quiet)], FS_HZ, names=NAMES)
    t, f, e = _stretch(_trial(np.array([2e-4, 4e-4, 5e-4])))
    e_flat = e.copy()
    e_flat[1] = 0.0
    with pytest.raises(MvcError, match="vastus_medialis.*flat"):
        mvc_levels([(t, f, e_flat)], FS_HZ, names=NAMES)
    with pytest.raises(MvcError, match="no stretch"):
        mvc_levels([(t[:400], f[:, :400], e[:, :400])], FS_HZ, names=NAMES)
    with pytest.raises(MvcError, match="names"):
        mvc_levels([(t, f, e)], FS_HZ, names=NAMES[:2])
    assert MIN_CONTRAST > 1


def test_a_window_never_spans_a_gap():
    # Two stretches, each with 300 ms of full activity at the edge of the gap between them:
    # together they would fill a window, apart each fills only 60 % of one.
    n = 3000
    t = np.arange(n) / FS_HZ
    low, high = 1e-5, 1e-3
    env1 = np.full((1, n), low)
    env1[0, -300:] = high
    env2 = np.full((1, n), low)
    env2[0, :300] = high
    levels = mvc_levels([(t, env1, env1), (t + 10.0, env2, env2)], FS_HZ, names=["vl"])
    assert levels.channels[0].mvc_V == pytest.approx(0.6 * high + 0.4 * low, rel=1e-9)


# -- which reference a session uses ---------------------------------------------------------------
@pytest.fixture
def db(tmp_path):
    from backend.database.core import Database, upgrade
    from backend.patient.schemas import PatientCreate
    from backend.patient.service import create_patient
    from backend.user.schemas import UserCreate
    from backend.user.service import create_user

    url = f"sqlite:///{tmp_path / 'r.db'}"
    upgrade(url)
    database = Database(url)
    with database.session() as s:
        user = create_user(s, spec=UserCreate(username="therapist", password="correct-horse-battery", role="therapist"))
        s.flush()
        spec = PatientCreate(name="Ada", birth_date="1960-02-03", sex="female", height_m=1.6, mass_kg=60)
        patient = create_patient(s, user=user, spec=spec)
        s.commit()
        ids = (user.id, patient.id)
    yield database, ids
    database.dispose()


def test_a_session_uses_the_newest_reference_finished_before_it_started(db):
    from backend.emg import reference_service as rs
    from backend.timeutil import utcnow

    database, (user_id, patient_id) = db
    now = utcnow()

    def trial(hours_ago: float, mvc: float, *, ok: bool = True) -> int:
        with database.session() as s:
            row = rs.start(s, patient_id=patient_id, user_id=user_id, device_id="exo-1", session_id=f"trial-{mvc}",
                           contraction=None)
            s.commit()
            levels = {"mvc_V": {"vastus_lateralis": mvc}, "mvc_rms_V": {"vastus_lateralis": 1.25 * mvc}, "window_s": 0.5}
            rs.finish(s, reference_id=row.id, levels=levels if ok else None, error=None if ok else "stopped")
            row = s.get(rs.EmgReference, row.id)
            row.finished_at = now - timedelta(hours=hours_ago)
            s.commit()
            return row.id

    old = trial(48, 1e-4)
    newer = trial(24, 2e-4)
    trial(12, 9e-4, ok=False)  # failed: never used
    latest = trial(1, 3e-4)
    with database.session() as s:
        assert rs.reference_for_session(s, patient_id=patient_id, started_at=now - timedelta(hours=72)) is None
        assert rs.reference_for_session(s, patient_id=patient_id, started_at=now - timedelta(hours=30))["id"] == old
        ref = rs.reference_for_session(s, patient_id=patient_id, started_at=now - timedelta(hours=6))
        assert ref["id"] == newer and ref["mvc_V"] == {"vastus_lateralis": 2e-4} and ref["window_s"] == 0.5
        assert ref["mvc_rms_V"] == {"vastus_lateralis": 2.5e-4} and ref["recorded_at"].endswith("+00:00")
        assert rs.reference_for_session(s, patient_id=patient_id, started_at=now)["id"] == latest
        # A trial is never normalised by its own reference.
        assert rs.reference_for_session(s, patient_id=patient_id, started_at=now, session_id="trial-0.0003")["id"] == newer
        assert rs.current(s, patient_id=patient_id).id == latest
        assert [r.status for r in rs.history(s, patient_id=patient_id)] == ["done", "failed", "done", "done"]
        failed = [r for r in rs.history(s, patient_id=patient_id) if r.status == "failed"][0]
        assert failed.mvc_V is None and failed.error == "stopped"


# -- the review jobs in %MVC ----------------------------------------------------------------------
def _reference(scale: float) -> dict:
    """A reference whose MVC levels are ``scale`` times EmgConfig's amplitudes at activation 1 [V]."""
    amp_V = dict(zip(NAMES, (0.35e-3, 0.6e-3, 0.55e-3)))
    return {"id": 7, "recorded_at": "2026-12-15T10:00:10+00:00", "session_id": "trial", "window_s": 0.5,
            "mvc_V": {m: scale * MEAN_ABS_PER_RMS * a for m, a in amp_V.items()},
            "mvc_rms_V": {m: scale * a for m, a in amp_V.items()}}


def test_summary_series_and_comparison_jobs_add_percent_of_mvc(tmp_path):
    from backend.emg.views import compare_job, series_job, summary_job
    from tests.emg.test_views import write_knee_recording

    unassisted = write_knee_recording(tmp_path / "u.mcap", activation=0.5, seed=1)
    assisted = write_knee_recording(tmp_path / "a.mcap", activation=0.3, seed=2)
    plain = summary_job(unassisted)
    assert plain["normalisation"] == "none" and plain["reference"] is None
    assert "rms_pct_mvc" not in plain["channels"][0]
    ref = _reference(1.0)
    s = summary_job(unassisted, ref)
    assert s["normalisation"] == "mvc" and s["reference"] == ref
    for c, p in zip(s["channels"], plain["channels"]):
        assert c["rms"] == p["rms"]  # the volts are unchanged
        assert c["rms_pct_mvc"] == pytest.approx(100.0 * c["rms"] / ref["mvc_rms_V"][c["name"]], rel=1e-12)
        assert c["rms_pct_mvc"] == pytest.approx(50.0, abs=5.0)  # activation 0.5 of the reference's 1
    series = series_job(unassisted, None, None, 300, ref)
    vl = series["channels"]["vastus_lateralis"]
    assert vl["mvc_V"] == ref["mvc_V"]["vastus_lateralis"]
    assert all(p is None if e is None else p == pytest.approx(100.0 * e / vl["mvc_V"], rel=1e-12)
               for e, p in zip(vl["envelope"], vl["envelope_pct_mvc"]))

    # Each session over its own reference: electrodes placed anew read twice the volts at the
    # unassisted visit, so in volts assistance looks like 40 % less activity, in %MVC like 20 % more.
    cmp = compare_job(assisted, unassisted, _reference(1.0), _reference(2.0))
    assert cmp["normalisation"] == "mvc" and cmp["reduction_basis"] == "pct_mvc" and cmp["notice"] is None
    for row in cmp["channels"]:
        u, a = row["unassisted_rms_pct_mvc"], row["assisted_rms_pct_mvc"]
        assert u == pytest.approx(25.0, abs=3.0) and a == pytest.approx(30.0, abs=3.0)
        assert row["rms_reduction_pct"] == pytest.approx(100.0 * (u - a) / u, rel=1e-12)
        assert row["rms_reduction_pct"] == pytest.approx(-20.0, abs=8.0)
        assert row["unassisted_rms"] > row["assisted_rms"]  # the volts as recorded
    one = compare_job(assisted, unassisted, None, _reference(1.0))
    assert one["normalisation"] == "none" and "only the unassisted" in one["notice"]
    assert one["channels"][0]["rms_reduction_pct"] == pytest.approx(40.0, abs=5.0)  # volts' reduction
