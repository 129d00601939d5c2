"""The online movement-frequency estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.assist.frequency import FrequencyEstimator, estimate_frequency

FS = 1000.0


@pytest.mark.parametrize("w", [1.0, 2.0, 3.8, 8.0])
def test_estimate_of_a_noisy_swing(w):
    rng = np.random.default_rng(int(w * 10))
    t = np.arange(int(8 * 2 * math.pi / w * FS)) / FS
    angle = 0.4 + 0.3 * np.sin(w * t) + 0.003 * rng.standard_normal(t.size)
    est = estimate_frequency(angle, FS)
    assert est[-1] == pytest.approx(w, rel=0.02)
    # Invalid until the first full period has been seen.
    assert np.isnan(est[: int(0.9 * 2 * math.pi / w * FS)]).all()


def test_follows_a_change_of_frequency_within_three_swings():
    t = np.arange(40000) / FS
    w = np.where(t < 20, 2.0, 4.0)
    phase = np.cumsum(w) / FS
    est = estimate_frequency(0.3 * np.sin(phase), FS)
    after = t > 20 + 3 * 2 * math.pi / 4.0
    assert est[after] == pytest.approx(np.full(after.sum(), 4.0), rel=0.03)


def test_expires_when_the_limb_stops_and_ignores_tremor():
    e = FrequencyEstimator(1 / FS)
    for i in range(10000):
        e.update(0.3 * math.sin(3.0 * i / FS))
    assert e.valid
    for _ in range(6000):
        e.update(0.3 * math.sin(3.0 * 10.0) + 0.005 * math.sin(2 * math.pi * 8 * _ / FS))  # tremor below hysteresis
    assert not e.valid


def test_bad_settings():
    with pytest.raises(ValueError):
        FrequencyEstimator(0.0)
