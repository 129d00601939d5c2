"""Synthetic records: the paper's amplitude and noise, the truth driven by the true force."""

import numpy as np
import pytest

from backend.identification.simulation import NoiseSpec, simulate_record
from hardware.plants.leg3dof import TABLE3_NOMINAL, simulate_nonlinear
from backend.identification.subject import TABLE2_SUBJECT


def test_record_has_the_papers_amplitude_and_noise():
    rec = simulate_record(TABLE3_NOMINAL, "1", seed=3, duration_s=10.0)
    clean = simulate_record(TABLE3_NOMINAL, "1", seed=3, duration_s=10.0, noise=NoiseSpec(0.0, None, 0.0))
    noise = rec.displacement_m - clean.displacement_m
    assert np.var(noise) == pytest.approx(np.var(clean.displacement_m) / 20, rel=0.05)
    assert 0.009 < np.abs(clean.displacement_m).max() < 0.011
    assert np.std(rec.force_N - clean.force_N) == pytest.approx(0.5, rel=0.05)
    assert rec.n_samples == 10000 and rec.period_s == pytest.approx(1e-3)
    # The clean displacement is the nonlinear leg driven by the (true) force.
    d = simulate_nonlinear(TABLE2_SUBJECT.geometry, TABLE3_NOMINAL, rec.configuration.angles_rad, clean.force_N, 1e-3)
    assert np.allclose(d, clean.displacement_m, atol=1e-12)


def test_explicit_force_and_fixed_noise():
    force = np.zeros(500)
    force[100:] = 20.0
    rec = simulate_record(TABLE3_NOMINAL, "custom:95,20,-95", force_N=force, noise=NoiseSpec(displacement_std_m=1e-5, force_std_N=0.0))
    assert rec.n_samples == 500 and np.array_equal(rec.force_N, force)
    assert rec.displacement_m[-1] > 0.01  # 20 N up: the foot rises
