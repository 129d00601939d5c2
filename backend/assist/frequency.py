"""Online estimate of the movement frequency from the knee angle (drives the fuzzy schedule).

The paper does not say how the frequency is obtained (digest 000.6). Chosen
here: period measurement between zero crossings. The knee angle minus a slow
running mean (first-order, ``mean_time_constant_s``) crosses zero twice per
swing; a crossing counts once the signal has passed a hysteresis threshold
on the far side (so sensor noise and tremor do not count), its time is
interpolated between samples, and the time since the previous crossing of
the same direction is one period. The estimate ``w = 2 pi / T`` is updated
every half swing and smoothed. It is invalid until two crossings of one
direction have been seen, and again when the limb stops (no crossing for
``timeout_periods`` of the last period): the controller then uses its
fallback gains.

Per sample: a few float operations, no allocation.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["FrequencyEstimator", "estimate_frequency"]


class FrequencyEstimator:
    """Zero-crossing period estimator, one :meth:`update` per sample.

    Parameters
    ----------
    period_s : float
        Sample period.
    min_rad_s, max_rad_s : float
        Accepted range; periods outside it are ignored.
    hysteresis_rad : float
        Half-width of the crossing dead band.
    mean_time_constant_s : float
        Time constant of the running mean removed before crossing detection.
    smoothing : float
        Weight of a new period in the estimate (1: no smoothing).
    timeout_periods : float
        The estimate expires after this many periods without a crossing.

    Examples
    --------
    >>> est = FrequencyEstimator(0.001)
    >>> for i in range(20000):
    ...     w = est.update(0.3 * math.sin(2.0 * i * 0.001))
    >>> round(w, 3)
    2.0
    """

    def __init__(
        self,
        period_s: float,
        *,
        min_rad_s: float = 0.3,
        max_rad_s: float = 30.0,
        hysteresis_rad: float = 0.02,
        mean_time_constant_s: float = 3.0,
        smoothing: float = 0.5,
        timeout_periods: float = 2.0,
    ):
        if not (period_s > 0 and 0 < min_rad_s < max_rad_s and hysteresis_rad >= 0 and 0 < smoothing <= 1):
            raise ValueError("bad frequency-estimator settings")
        self.period_s = period_s
        self.min_rad_s, self.max_rad_s = min_rad_s, max_rad_s
        self.hysteresis_rad = hysteresis_rad
        self._k_mean = 1.0 - math.exp(-period_s / mean_time_constant_s)
        self.smoothing = smoothing
        self.timeout_periods = timeout_periods
        self.reset()

    def reset(self) -> None:
        """Forget everything (e.g. after a gap in the measurements)."""
        self.t_s = 0.0
        self._mean = None
        self._prev = 0.0
        self._side = 0  # -1 below -h, +1 above +h, 0 not yet known
        self._last_cross = {1: None, -1: None}
        self._last_any = None
        self._period = None
        self.omega_rad_s = math.nan

    @property
    def valid(self) -> bool:
        return not math.isnan(self.omega_rad_s)

    def update(self, angle_rad: float) -> float:
        """Feed one sample; returns the current estimate [rad/s] (NaN when invalid)."""
        t = self.t_s
        self.t_s = t + self.period_s
        if self._mean is None:
            self._mean = angle_rad
        self._mean += self._k_mean * (angle_rad - self._mean)
        d = angle_rad - self._mean
        h = self.hysteresis_rad
        prev = self._prev
        self._prev = d
        direction = 0
        if d > h and self._side <= 0:
            direction = 1 if self._side < 0 else 0
            self._side = 1
            level = h
        elif d < -h and self._side >= 0:
            direction = -1 if self._side > 0 else 0
            self._side = -1
            level = -h
        if direction:
            frac = (level - prev) / (d - prev) if d != prev else 1.0
            tc = t - self.period_s + frac * self.period_s
            last = self._last_cross[direction]
            self._last_cross[direction] = tc
            self._last_any = tc
            if last is not None:
                period = tc - last
                w = 2 * math.pi / period
                if self.min_rad_s <= w <= self.max_rad_s:
                    self._period = period
                    self.omega_rad_s = w if math.isnan(self.omega_rad_s) else self.omega_rad_s + self.smoothing * (w - self.omega_rad_s)
        if self._period is not None and self._last_any is not None and t - self._last_any > self.timeout_periods * self._period:
            self.omega_rad_s = math.nan
            self._period = None
            self._last_cross = {1: None, -1: None}
        return self.omega_rad_s


def estimate_frequency(angle_rad, fs_hz: float, **kw) -> np.ndarray:
    """Run :class:`FrequencyEstimator` over a whole recording; the estimate per sample."""
    est = FrequencyEstimator(1.0 / fs_hz, **kw)
    return np.array([est.update(float(x)) for x in np.asarray(angle_rad, dtype=float)])
