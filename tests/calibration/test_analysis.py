"""The calibration fit from recorded frames (backend/calibration/analysis.py)."""

from __future__ import annotations

import numpy as np
import pytest

from backend.calibration.analysis import CalibrationDataError, analyse_calibration, samples_from_frames
from backend.resist.calibration import CalibrationError
from hardware.plants.cable_leg import innate_torque


def _samples(frames, **kw):
    return samples_from_frames(frames.seq, frames.flags, frames.values, period_s=0.01, **kw)


def test_rows_pair_each_commanded_sample_with_the_next_frames_sensor_values(relaxed_frames):
    f = relaxed_frames
    s = _samples(f)
    assert len(s.t_s) == 2000  # 20 s at 10 ms: the idle frames before and after are not the manoeuvre
    first = 5  # the first commanded frame (its period is the first with a command)
    assert s.t_s[0] == 0.0 and s.t_s[-1] == pytest.approx(19.99)
    assert np.array_equal(s.theta_rad[0], f.values[first, 1:3])
    assert np.array_equal(s.tau_net_Nm[0], f.values[first + 1, 5:7])  # tau_net(k) arrives with frame k+1
    assert np.array_equal(s.forces_N[-1], f.values[first + 2000, 7:11])
    assert len(_samples(f, duration_s=10.0).t_s) == 1000


def test_a_lost_frame_drops_its_pair_and_keeps_the_time_axis(relaxed_frames):
    f = relaxed_frames
    keep = np.ones(len(f.seq), dtype=bool)
    keep[500] = False  # frame seq 1500 never arrived
    s = samples_from_frames(f.seq[keep], f.flags[keep], f.values[keep], period_s=0.01)
    assert len(s.t_s) == 2000 - 2  # sample 499 has no successor, sample 500 no frame
    assert np.all(np.diff(s.t_s) > 0) and s.t_s[-1] == pytest.approx(19.99)


def test_sequence_numbers_may_wrap(relaxed_frames):
    f = relaxed_frames
    wrapped = (f.seq - 1000 + (1 << 32) - 100) % (1 << 32)
    s = samples_from_frames(wrapped, f.flags, f.values, period_s=0.01)
    assert len(s.t_s) == 2000 and s.t_s[-1] == pytest.approx(19.99)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda seq, flags, values: (seq, flags, values[:, :10]), "11 cable-robot values"),
        (lambda seq, flags, values: (seq, flags, np.where(values == values[7, 3], np.nan, values)), "non-finite"),
        (lambda seq, flags, values: (seq, np.zeros_like(flags), values), "no sample"),
        (lambda seq, flags, values: (seq[:1], flags[:1], values[:1]), "fewer than two"),
    ],
)
def test_bad_recordings_are_refused_with_the_reason(relaxed_frames, mutate, message):
    f = relaxed_frames
    with pytest.raises(CalibrationDataError, match=message):
        samples_from_frames(*mutate(f.seq, f.flags, f.values), period_s=0.01)


def test_the_fit_follows_the_true_tau_m_on_held_out_motion(relaxed_frames):
    f = relaxed_frames
    a = analyse_calibration(_samples(f))
    assert a.held_out_from_s == pytest.approx(0.8 * 19.99) and a.n_training + a.n_held_out == 2000
    held = a.samples.t_s >= a.held_out_from_s
    # Against the simulator's noise-free eq. 19 model (its tau_m without the 5 % tolerance):
    true = np.array([innate_torque(t, w) for t, w in zip(a.samples.theta_rad[held], a.samples.omega_rad_per_s[held])])
    err = np.sqrt(np.mean((a.tau_m_fit_Nm[held] - true) ** 2, axis=0))
    rms_true = np.sqrt(np.mean(true**2, axis=0))
    assert rms_true[0] == 0.0 and err[0] < 1e-6  # the hip never reaches its threshold (Fig. 7)
    assert rms_true[1] > 0.3 and err[1] < 0.1 * rms_true[1]
    # The reported figure is against the measured tau_m (eq. 17), which carries the 5 % tolerance.
    assert a.held_out_rms_Nm[1] < 0.1 * rms_true[1]
    assert a.held_out_rms_Nm[1] == pytest.approx(float(np.sqrt(np.mean((a.tau_m_fit_Nm[held, 1] - a.tau_m_Nm[held, 1]) ** 2))))
    # eq. 17 inverted recovers the simulator's tau_m sample by sample (same model: exact).
    k = 5 + np.arange(2000)
    assert np.max(np.abs(a.tau_m_Nm - f.true_tau_m_Nm[k])) < 1e-9


def test_a_patient_who_does_not_relax_spoils_the_fit(relaxed_frames, effort_frames):
    relaxed = analyse_calibration(_samples(relaxed_frames))
    working = analyse_calibration(_samples(effort_frames))
    # tau_p is then read as tau_m: the measured "tau_m" at the hip is the patient's effort, tens of N m.
    assert working.held_out_measured_rms_Nm[0] > 1.0
    assert working.held_out_rms_Nm[1] > 5 * relaxed.held_out_rms_Nm[1]


def test_series_and_summary_are_json_ready_and_aligned(relaxed_frames):
    a = analyse_calibration(_samples(relaxed_frames))
    series = a.series(max_points=500)
    assert series["stride"] == 4 and len(series["t_s"]) == 500
    assert {len(v) for k, v in series.items() if k != "stride"} == {500}
    assert series["tau_m_fit_knee_Nm"][10] == pytest.approx(a.tau_m_fit_Nm[40, 1], abs=1e-6)
    summary = a.summary()
    assert summary["duration_s"] == pytest.approx(20.0) and summary["held_out_rms_Nm"]["knee"] == a.held_out_rms_Nm[1]
    assert summary["theta_range_deg"]["hip"][0] < -33.0  # the manoeuvre reached its hip amplitude (36 deg)


def test_bad_hold_out_and_too_little_data_are_refused(relaxed_frames):
    s = _samples(relaxed_frames)
    for bad in (0.0, 1.0, float("nan")):
        with pytest.raises(CalibrationDataError, match="holdout_fraction"):
            analyse_calibration(s, holdout_fraction=bad)
    with pytest.raises(CalibrationDataError, match="too few"):
        analyse_calibration(_samples(relaxed_frames, duration_s=0.5))
    still = samples_from_frames(relaxed_frames.seq, relaxed_frames.flags,
                                np.where(np.arange(11) == 2, 0.0, relaxed_frames.values), period_s=0.01)
    with pytest.raises(CalibrationError, match="did not move both joints"):
        analyse_calibration(still)
