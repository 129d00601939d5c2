"""The cable robot's tau_m calibration from a recorded manoeuvre (seed 001, eqs. 17, 19-20, 43-44).

Pure computation, no I/O: recorded state frames in, a fit with its held-out
error and a plot series out.

A state frame of the cable robot carries, at sample k, theta(k) and omega(k),
and the torque sensors' tau_net and the tensions the drives applied during
sample k-1 (``hardware/protocol/schemas.py: CABLE_STATE``; eq. 13's one step of
delay). So sample k's calibration row pairs frame k's joint state with frame
k+1's tau_net and forces, exactly as
:func:`backend.resist.calibration.calibrate` does in process. Only pairs of
consecutive frames (no lost frame between) whose period k was commanded by the
session (frame k+1 has ``COMMAND_ACTIVE``) are used: before the first command
and after the last, the robot is in its safe state, not in the manoeuvre.

tau_m(k) then follows from eq. 17 solved for tau_m
(:func:`~backend.resist.estimation.innate_torque_samples`), and eq. 19 is
fitted (:func:`~backend.resist.calibration.fit_innate_torque`).

Held-out error (a choice, the paper reports none): the fit is made on the
first 80 % of the manoeuvre's duration and its RMS error is measured, per
joint, on the rest. With :data:`~backend.resist.calibration.CALIBRATION_MOTION`
(10 cycles of 2 s) that holds out the last two cycles, hip and knee scales
(0.7, 0.15) and (0.5, 0.7), which the first eight cover in range but never
visit as such. The stored fit is that fit, so the error reported is the
stored fit's own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from backend.resist.calibration import InnateTorqueFit, fit_innate_torque
from backend.resist.estimation import innate_torque_samples
from hardware.plants.cable_leg import TABLE2_PATIENT, TABLE3_CABLES, CableGeometry, LegParameters

__all__ = [
    "CalibrationDataError",
    "CalibrationSamples",
    "CalibrationAnalysis",
    "samples_from_frames",
    "analyse_calibration",
    "HOLDOUT_FRACTION",
    "SERIES_POINTS",
]

#: Share of the manoeuvre (its last part) held out of the fit to measure its error.
HOLDOUT_FRACTION = 0.2
#: Points of the stored plot series (2000 samples of 20 s at 10 ms, every 4th).
SERIES_POINTS = 500

_COMMAND_ACTIVE = 8  # hardware.protocol.frames.StateFlags.COMMAND_ACTIVE
_SEQ_MOD = 1 << 32


class CalibrationDataError(ValueError):
    """Recorded data from which no calibration can be computed (the message says why)."""


@dataclass(frozen=True)
class CalibrationSamples:
    """Calibration rows, one per commanded sample k (arrays of equal length n).

    Attributes
    ----------
    t_s : (n,)
        Time since the manoeuvre's first commanded sample.
    theta_rad, omega_rad_per_s, tau_net_Nm : (n, 2)
        Joint state at k and the torque sensors' tau_net of k.
    forces_N : (n, 4)
        Tensions applied during k.
    """

    t_s: np.ndarray
    theta_rad: np.ndarray
    omega_rad_per_s: np.ndarray
    tau_net_Nm: np.ndarray
    forces_N: np.ndarray


def samples_from_frames(seq, flags, values, *, period_s: float, duration_s: float | None = None) -> CalibrationSamples:
    """Calibration rows from a cable robot's state frames, in arrival order.

    Parameters
    ----------
    seq : array_like of int, (m,)
        The frames' sequence numbers (u32, wrapping).
    flags : array_like of int, (m,)
        Their :class:`~hardware.protocol.frames.StateFlags`.
    values : array_like, (m, 11)
        Their ``CABLE_STATE`` values.
    period_s : float
        The control period: the time of sample k is ``(seq_k - seq_0) * period_s``.
    duration_s : float, optional
        Keep only samples earlier than this (the manoeuvre's length).

    Returns
    -------
    CalibrationSamples

    Raises
    ------
    CalibrationDataError
        Wrong shapes, non-finite values, or no commanded sample.

    Examples
    --------
    Three frames; the session commanded the periods of frames 0 and 1 (frames 1
    and 2 say so), so frames 0 and 1 give rows, with frame 1's and 2's tau_net:

    >>> v = [[0.0, 0.1 * i, 0, 0, 0, float(i), 0, 1, 1, 1, 1] for i in range(3)]
    >>> s = samples_from_frames([5, 6, 7], [1, 8, 8], v, period_s=0.01)
    >>> s.t_s.tolist(), s.theta_rad[:, 0].tolist(), s.tau_net_Nm[:, 0].tolist()
    ([0.0, 0.01], [0.0, 0.1], [1.0, 2.0])
    """
    seq = np.asarray(seq, dtype=np.int64)
    flags = np.asarray(flags, dtype=np.int64)
    v = np.asarray(values, dtype=float)
    if v.ndim != 2 or v.shape[1] != 11 or seq.shape != (v.shape[0],) or flags.shape != seq.shape:
        raise CalibrationDataError("need one sequence number, one flag word and 11 cable-robot values per state frame")
    if not (math.isfinite(period_s) and period_s > 0):
        raise CalibrationDataError(f"control period must be positive, got {period_s!r}")
    if not np.all(np.isfinite(v)):
        raise CalibrationDataError("recorded state frames hold non-finite values")
    if v.shape[0] < 2:
        raise CalibrationDataError("fewer than two state frames were recorded")
    # Unwrap the u32 counter: steps are small and positive in a recording.
    steps = np.diff(seq) % _SEQ_MOD
    absolute = np.concatenate(([0], np.cumsum(steps)))
    consecutive = steps == 1
    commanded = (flags[1:] & _COMMAND_ACTIVE) != 0
    rows = np.flatnonzero(consecutive & commanded)
    if rows.size == 0:
        raise CalibrationDataError("no sample of the recording was commanded by the session")
    t = (absolute[rows] - absolute[rows[0]]) * period_s
    if duration_s is not None:
        keep = t < duration_s - 1e-9
        rows, t = rows[keep], t[keep]
    nxt = rows + 1
    return CalibrationSamples(
        t_s=t,
        theta_rad=v[rows, 1:3].copy(),
        omega_rad_per_s=v[rows, 3:5].copy(),
        tau_net_Nm=v[nxt, 5:7].copy(),
        forces_N=v[nxt, 7:11].copy(),
    )


@dataclass(frozen=True)
class CalibrationAnalysis:
    """A fit of tau_m (eq. 19) with its error on held-out motion.

    Attributes
    ----------
    fit : InnateTorqueFit
        Fitted on the samples before ``held_out_from_s``.
    held_out_rms_Nm : (hip, knee)
        RMS of fitted minus measured tau_m on the held-out samples.
    held_out_measured_rms_Nm : (hip, knee)
        RMS of the measured tau_m there (the scale of the error).
    training_rms_Nm : (hip, knee)
        RMS residual on the fitted samples.
    held_out_from_s : float
    n_training, n_held_out : int
    tau_m_Nm, tau_m_fit_Nm : (n, 2)
        Measured (eq. 17) and fitted tau_m at every sample.
    samples : CalibrationSamples
    """

    fit: InnateTorqueFit
    held_out_rms_Nm: tuple[float, float]
    held_out_measured_rms_Nm: tuple[float, float]
    training_rms_Nm: tuple[float, float]
    held_out_from_s: float
    n_training: int
    n_held_out: int
    tau_m_Nm: np.ndarray
    tau_m_fit_Nm: np.ndarray
    samples: CalibrationSamples

    def series(self, max_points: int = SERIES_POINTS) -> dict:
        """Measured and fitted tau_m and the joint angles per joint, every n-th sample (JSON-ready).

        A plain stride, not min/max buckets: the curves are smooth at this
        rate (20 s of 2 s cycles), and measured and fitted stay sample-aligned.
        """
        n = len(self.samples.t_s)
        stride = max(1, math.ceil(n / max_points))
        idx = slice(0, n, stride)
        r = lambda a: [round(float(x), 6) for x in a]  # noqa: E731 - keeps the JSON small
        return {
            "t_s": r(self.samples.t_s[idx]),
            "tau_m_measured_hip_Nm": r(self.tau_m_Nm[idx, 0]),
            "tau_m_measured_knee_Nm": r(self.tau_m_Nm[idx, 1]),
            "tau_m_fit_hip_Nm": r(self.tau_m_fit_Nm[idx, 0]),
            "tau_m_fit_knee_Nm": r(self.tau_m_fit_Nm[idx, 1]),
            "theta_hip_rad": r(self.samples.theta_rad[idx, 0]),
            "theta_knee_rad": r(self.samples.theta_rad[idx, 1]),
            "stride": stride,
        }

    def summary(self) -> dict:
        """The figures of the calibration (JSON-ready, no series)."""
        s = self.samples
        return {
            "held_out_rms_Nm": {"hip": self.held_out_rms_Nm[0], "knee": self.held_out_rms_Nm[1]},
            "held_out_measured_rms_Nm": {"hip": self.held_out_measured_rms_Nm[0], "knee": self.held_out_measured_rms_Nm[1]},
            "training_rms_Nm": {"hip": self.training_rms_Nm[0], "knee": self.training_rms_Nm[1]},
            "held_out_from_s": self.held_out_from_s,
            "duration_s": float(s.t_s[-1] + (s.t_s[1] - s.t_s[0] if len(s.t_s) > 1 else 0.0)),
            "n_training": self.n_training,
            "n_held_out": self.n_held_out,
            "theta_range_deg": {
                "hip": [math.degrees(float(s.theta_rad[:, 0].min())), math.degrees(float(s.theta_rad[:, 0].max()))],
                "knee": [math.degrees(float(s.theta_rad[:, 1].min())), math.degrees(float(s.theta_rad[:, 1].max()))],
            },
        }


def _rms(a: np.ndarray) -> tuple[float, float]:
    r = np.sqrt(np.mean(a * a, axis=0))
    return float(r[0]), float(r[1])


def analyse_calibration(
    samples: CalibrationSamples,
    *,
    leg: LegParameters = TABLE2_PATIENT,
    cables: CableGeometry = TABLE3_CABLES,
    holdout_fraction: float = HOLDOUT_FRACTION,
    n_knots: int = 12,
) -> CalibrationAnalysis:
    """Fit tau_m on the first part of a relaxed manoeuvre and measure the fit on the rest.

    Parameters
    ----------
    samples : CalibrationSamples
        From :func:`samples_from_frames`.
    leg, cables : LegParameters, CableGeometry
        The controller's model (Tables 2 and 3), used to solve eq. 17 for tau_m.
    holdout_fraction : float
        Share of the manoeuvre's time, at its end, held out of the fit (0 < f < 1).
    n_knots : int
        See :func:`~backend.resist.calibration.fit_innate_torque`.

    Returns
    -------
    CalibrationAnalysis

    Raises
    ------
    CalibrationDataError
        A bad hold-out share, or too few samples on either side.
    backend.resist.calibration.CalibrationError
        Data the fit refuses (no motion of a joint, too few samples).
    """
    if not (math.isfinite(holdout_fraction) and 0.0 < holdout_fraction < 1.0):
        raise CalibrationDataError(f"holdout_fraction must lie in (0, 1), got {holdout_fraction!r}")
    s = samples
    n = len(s.t_s)
    if n < 100:
        raise CalibrationDataError(f"{n} calibration samples are too few (the manoeuvre ended early?)")
    tau_m = innate_torque_samples(s.tau_net_Nm, s.theta_rad, s.omega_rad_per_s, s.forces_N, leg, cables)
    span = float(s.t_s[-1] - s.t_s[0])
    split_s = float(s.t_s[0] + (1.0 - holdout_fraction) * span)
    train = s.t_s < split_s
    held = ~train
    if train.sum() < 50 or held.sum() < 10:
        raise CalibrationDataError(f"too few samples to hold out {holdout_fraction:.0%} of the manoeuvre")
    fit = fit_innate_torque(s.theta_rad[train], s.omega_rad_per_s[train], tau_m[train], n_knots=n_knots)
    predicted = fit.evaluate_many(s.theta_rad, s.omega_rad_per_s)
    return CalibrationAnalysis(
        fit=fit,
        held_out_rms_Nm=_rms(predicted[held] - tau_m[held]),
        held_out_measured_rms_Nm=_rms(tau_m[held]),
        training_rms_Nm=_rms(predicted[train] - tau_m[train]),
        held_out_from_s=split_s,
        n_training=int(train.sum()),
        n_held_out=int(held.sum()),
        tau_m_Nm=tau_m,
        tau_m_fit_Nm=predicted,
        samples=s,
    )
