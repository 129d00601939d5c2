"""The surface EMG generator (3 quadriceps channels at 1 kHz)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from hardware.sim.emg import EmgConfig, EmgGenerator

QUIET = dict(noise_mV=0.0, mains_mV=(0.0, 0.0, 0.0), artefact_mV_per_rad_s2=(0.0, 0.0, 0.0))


def test_blocks_make_one_continuous_signal():
    a = np.full((3, 1000), 0.4)
    acc = np.sin(np.arange(1000) / 50.0)
    whole = EmgGenerator(EmgConfig(seed=3)).generate(a, acc)
    gen = EmgGenerator(EmgConfig(seed=3))
    parts = np.concatenate([gen.generate(a[:, i:i + 250], acc[i:i + 250]) for i in range(0, 1000, 250)], axis=1)
    np.testing.assert_allclose(parts, whole, atol=1e-12)


def test_rms_follows_activation():
    cfg = EmgConfig(seed=4, **QUIET)
    gen = EmgGenerator(cfg)
    low = gen.generate(np.full((3, 20000), 0.5))
    high = gen.generate(np.full((3, 20000), 1.0))
    rms_low, rms_high = np.sqrt((low**2).mean(1)), np.sqrt((high**2).mean(1))
    np.testing.assert_allclose(rms_high, cfg.amplitude_mV, rtol=0.03)
    np.testing.assert_allclose(rms_low / rms_high, 0.5, rtol=0.03)


@pytest.mark.parametrize("mains", [50.0, 60.0])
def test_mains_hum_and_spectrum(mains):
    gen = EmgGenerator(EmgConfig(seed=5, mains_hz=mains, mains_mV=(0.05, 0.05, 0.05)))
    x = gen.generate(np.full((3, 20000), 0.3))
    f, pxx = signal.welch(x[0], fs=1000.0, nperseg=2000)
    i = np.argmin(np.abs(f - mains))
    assert pxx[i] > 20 * np.median(pxx[(f > 30) & (f < 200)])
    # Most of the interference pattern's power lies between 20 and 250 Hz.
    gen = EmgGenerator(EmgConfig(seed=5, **QUIET))
    f, pxx = signal.welch(gen.generate(np.ones((3, 20000)))[0], fs=1000.0, nperseg=1000)
    assert pxx[(f >= 20) & (f <= 250)].sum() > 0.85 * pxx.sum()


def test_motion_artefact_is_low_frequency():
    cfg = EmgConfig(seed=6, noise_mV=0.0, mains_mV=(0.0, 0.0, 0.0))
    acc = 20.0 * np.sin(2 * np.pi * 1.0 * np.arange(5000) / 1000.0)
    x = EmgGenerator(cfg).generate(np.zeros((3, 5000)), acc)
    f, pxx = signal.welch(x[2], fs=1000.0, nperseg=2000)
    assert pxx[f <= 10].sum() > 0.99 * pxx.sum() and np.abs(x[2]).max() > 0.05


@pytest.mark.parametrize("act, match", [
    (np.zeros((2, 10)), "shape"),
    (np.full((3, 10), np.nan), "finite"),
    (-np.ones((3, 10)), ">= 0"),
])
def test_bad_activation_is_named(act, match):
    with pytest.raises(ValueError, match=match):
        EmgGenerator().generate(act)
