"""Protocol: excitation design from sensitivity, the displacement guard, the next configuration."""

import numpy as np
import pytest

from backend.identification.pem import fit_single
from backend.identification.protocol import (
    DisplacementGuard,
    ProtocolError,
    band_limited_force,
    design_excitation,
    first_unsafe_sample,
    suggest_next_configuration,
)
from backend.identification.simulation import simulate_record
from backend.identification.subject import TABLE2_SUBJECT
from hardware.plants.leg3dof import TABLE3_NOMINAL, simulate_nonlinear


def test_band_limited_force_has_its_band_only():
    f = band_limited_force(20000, 1e-3, (0.5, 4.0), np.random.default_rng(1), ramp_s=0.0)
    power = np.abs(np.fft.rfft(f)) ** 2
    freqs = np.fft.rfftfreq(f.size, 1e-3)
    inside = (freqs >= 0.5) & (freqs <= 4.0)
    assert power[~inside].sum() < 1e-20 * power[inside].sum()
    with pytest.raises(ProtocolError):
        band_limited_force(1000, 1e-3, (5.0, 1.0), np.random.default_rng(0))


def test_design_follows_the_uncertain_parameters_and_respects_the_caps():
    # Only the foot inertia still unknown: the band moves up to where J3 shows.
    j3 = design_excitation(TABLE3_NOMINAL, TABLE2_SUBJECT, "1", rel_std=[0.01] * 8 + [0.5], duration_s=5.0)
    hips = design_excitation(TABLE3_NOMINAL, TABLE2_SUBJECT, "1", rel_std=[0.5, 0.5] + [0.01] * 7, duration_s=5.0)
    assert j3.band_hz[1] > 10.0 and hips.band_hz[1] < 5.0
    assert j3.band_hz[0] > hips.band_hz[0]
    # The nonlinear leg's real peak stays near the 1 cm target, far from the 2 cm limit.
    d = simulate_nonlinear(TABLE2_SUBJECT.geometry, TABLE3_NOMINAL, hips.configuration.angles_rad, hips.force_N, hips.period_s)
    assert 0.008 < np.abs(d).max() < 0.012
    capped = design_excitation(TABLE3_NOMINAL, TABLE2_SUBJECT, "3", max_force_N=20.0, duration_s=5.0)
    assert capped.peak_force_N <= 20.0 + 1e-9 and capped.predicted_peak_m < 0.01
    with pytest.raises(ProtocolError, match="80 %"):
        design_excitation(TABLE3_NOMINAL, TABLE2_SUBJECT, "1", amplitude_m=0.019)


def test_displacement_guard_aborts_at_the_first_unsafe_sample_and_stays_tripped():
    guard = DisplacementGuard(0.02)
    samples = [0.0, 0.019, -0.0199, 0.0201, 0.0, 0.0]
    flags = [guard.check(s) for s in samples]
    assert flags == [True, True, True, False, False, False]
    assert guard.trip_index == 3 and guard.trip_value_m == 0.0201
    assert first_unsafe_sample(samples, 0.02) == 3
    assert first_unsafe_sample([0.0, float("nan")], 0.02) == 1
    assert first_unsafe_sample([0.0, 0.01], 0.02) is None
    nan_guard = DisplacementGuard()
    assert nan_guard.check(float("nan")) is False


def test_suggestion_after_configuration_1_is_a_bent_configuration():
    """After a fit in near-straight configuration 1, the next record should be where hip and knee show."""
    record = simulate_record(TABLE3_NOMINAL, "1", seed=5, duration_s=10.0)
    fit = fit_single(record, TABLE2_SUBJECT)
    s = suggest_next_configuration(fit, TABLE2_SUBJECT, duration_s=10.0)
    print(s.to_dict())
    assert s.configuration.label in {"2", "4"}
    # Its prediction beats repeating configuration 1 (or going to the other straight one).
    assert s.predicted_worst_rel_std < s.candidates["1"]["worst_rel_std"]
    assert s.predicted_worst_rel_std < s.candidates["3"]["worst_rel_std"]
    # And it is honest: a record really taken there, pooled, gets about the predicted precision.
    nxt = simulate_record(TABLE3_NOMINAL, s.configuration.label, seed=6, duration_s=10.0)
    from backend.identification.pem import fit_pooled

    pooled = fit_pooled([record, nxt], TABLE2_SUBJECT)
    predicted = s.candidates[s.configuration.label]["predicted_rel_std"]
    for name in ("K1", "K2", "C1", "C2"):
        assert pooled.parameters[name].rel_std < 3 * predicted[name] + 0.01
        assert pooled.parameters[name].rel_std < fit.parameters[name].rel_std
