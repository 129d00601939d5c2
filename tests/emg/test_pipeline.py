"""The EMG pipeline: filters, envelope, RMS, normalisation, streaming, gaps."""

from __future__ import annotations

import numpy as np
import pytest

from backend.emg.pipeline import (
    EmgGapError,
    EmgInputError,
    EmgPipelineConfig,
    EmgStream,
    process,
    reference_levels,
)
from hardware.sim.emg import EmgConfig, EmgGenerator

FS = 1000.0


def _fit_modulation(x, t, f_hz):
    """Least-squares mean and amplitude of a sinusoidal modulation at f_hz."""
    design = np.column_stack([np.ones_like(t), np.sin(2 * np.pi * f_hz * t), np.cos(2 * np.pi * f_hz * t)])
    coef, *_ = np.linalg.lstsq(design, x, rcond=None)
    return coef[0], float(np.hypot(coef[1], coef[2]))


@pytest.mark.parametrize("mains", [50.0, 60.0])
def test_recovers_a_known_amplitude_modulation_within_5_percent(mains):
    # Activation 0.5 + 0.3 sin(2 pi 0.5 t), with hum, motion artefacts and noise on.
    gen = EmgGenerator(EmgConfig(seed=11, mains_hz=mains))
    cfg = EmgPipelineConfig(notch_hz=mains)
    # 2 min of swing and a 20 s reference: the estimate's spread is then about 1 % (max 2.2 % over 30 seeds).
    n_ref, n = 20000, 120000
    ref_raw = gen.generate(np.ones((3, n_ref)))
    ref = reference_levels(ref_raw, cfg)
    t = np.arange(n) / FS
    a = 0.5 + 0.3 * np.sin(2 * np.pi * 0.5 * t)
    acc = 15.0 * np.sin(2 * np.pi * 0.5 * t)  # the swing's acceleration drives artefacts
    raw = gen.generate(np.tile(a, (3, 1)), acc)
    out = process(raw, cfg, ref)
    keep = t > 1.0
    for ch in range(3):
        mean, amp = _fit_modulation(out.envelope_normalised[ch, keep], t[keep], 0.5)
        assert mean == pytest.approx(0.5, rel=0.05), f"channel {ch}"
        assert amp == pytest.approx(0.3, rel=0.05), f"channel {ch}"
    # The moving RMS, normalised the same way, follows it too.
    ref_rms = process(ref_raw, cfg).rms[:, 1000:].mean(axis=1)
    mean, amp = _fit_modulation(out.rms[1, keep] / ref_rms[1], t[keep], 0.5)
    assert mean == pytest.approx(0.5, rel=0.05) and amp == pytest.approx(0.3, rel=0.05)


def test_notch_and_band_pass_remove_hum_and_artefacts():
    x = 0.1 * np.sin(2 * np.pi * 50 * np.arange(5000) / FS) + 0.5 * np.sin(2 * np.pi * 1.0 * np.arange(5000) / FS)
    out = process(x[None, :], EmgPipelineConfig(notch_hz=50.0))
    assert np.abs(out.filtered[0, 2000:]).max() < 0.01
    out = process(x[None, :], EmgPipelineConfig(notch_hz=None))
    assert np.abs(out.filtered[0, 2000:]).max() > 0.05  # hum passes without the notch


def test_stream_equals_batch_sample_for_sample():
    rng = np.random.default_rng(2)
    raw = rng.standard_normal((3, 5003))
    cfg = EmgPipelineConfig()
    batch = process(raw, cfg, reference=[1.0, 2.0, 3.0])
    s = EmgStream(cfg, reference=[1.0, 2.0, 3.0])
    blocks = [s.push(raw[:, i:i + 37], first_index=i) for i in range(0, raw.shape[1], 37)]
    for name in ("filtered", "envelope", "rms", "envelope_normalised"):
        streamed = np.concatenate([getattr(b, name) for b in blocks], axis=1)
        np.testing.assert_allclose(streamed, getattr(batch, name), atol=1e-12, err_msg=name)


def test_zero_phase_has_no_envelope_lag():
    t = np.arange(20000) / FS
    rng = np.random.default_rng(3)
    a = 1.0 + 0.5 * np.sin(2 * np.pi * 1.0 * t)
    raw = a * rng.standard_normal(t.size)
    causal = process(raw, EmgPipelineConfig(notch_hz=None)).envelope[0]
    zero = process(raw, EmgPipelineConfig(notch_hz=None), zero_phase=True).envelope[0]

    def lag(env):
        c = np.correlate(env[2000:] - env[2000:].mean(), a[2000:] - a[2000:].mean(), "full")
        return np.argmax(c) - (t.size - 2000 - 1)

    assert abs(lag(zero)) <= 5 < lag(causal)


def test_stream_gap_is_named_and_optionally_reset():
    s = EmgStream()
    s.push(np.zeros((3, 100)), first_index=0)
    with pytest.raises(EmgGapError, match=r"gap before sample 160: expected sample 100, 60 samples \(60 ms\) missing"):
        s.push(np.zeros((3, 100)), first_index=160)
    with pytest.raises(EmgGapError, match="overlaps or repeats"):
        s.push(np.zeros((3, 100)), first_index=50)
    with pytest.raises(EmgGapError, match="non-finite samples"):
        s.push(np.full((3, 10), np.nan), first_index=100)
    with pytest.raises(EmgInputError, match="2 channels, the stream has 3"):
        s.push(np.zeros((2, 10)), first_index=100)
    r = EmgStream(on_gap="reset")
    r.push(np.ones((3, 100)), first_index=0)
    b = r.push(np.ones((3, 100)), first_index=300)
    assert b.gap_before == 200 and r.gaps == 1 and r.next_index == 400


@pytest.mark.parametrize("kw, match", [
    ({"band_hz": (20.0, 600.0)}, "fs/2"),
    ({"notch_hz": 55.0}, "notch must be 50 or 60"),
    ({"rms_window_s": 0.0}, "RMS window"),
])
def test_bad_settings_are_named(kw, match):
    with pytest.raises(EmgInputError, match=match):
        EmgPipelineConfig(**kw)


def test_bad_recordings_are_named():
    with pytest.raises(EmgGapError, match="non-finite"):
        process(np.r_[np.zeros(10), np.nan, np.zeros(10)])
    with pytest.raises(EmgInputError, match="too short"):
        reference_levels(np.zeros((3, 100)))
    with pytest.raises(EmgInputError, match="positive"):
        process(np.zeros((3, 100)), reference=[1.0, 0.0, 1.0])
