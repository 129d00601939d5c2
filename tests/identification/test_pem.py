"""Prediction-error identification: structural identifiability, the pooled fit, honest uncertainty."""

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from backend.identification.pem import estimate_noise_std, fit_foot_model, fit_pooled, fit_single
from backend.identification.simulation import NoiseSpec, simulate_record
from backend.identification.subject import TABLE2_SUBJECT
from hardware.plants.leg3dof import (
    PARAMETER_NAMES,
    TABLE3_IDENTIFIED,
    TABLE3_NOMINAL,
    LegParameters,
    configuration_angles_rad,
    equivalent_foot_impedance,
)

CLEAN = NoiseSpec(displacement_variance_ratio=0.0, force_std_N=0.0)
OFF_NOMINAL = LegParameters.from_vector(TABLE3_NOMINAL.as_vector() * np.array([1.2, 0.8, 1.1, 0.9, 1.25, 0.85, 1.2, 0.8, 1.1]))


@pytest.mark.parametrize("configs", ["1234", "2"])
def test_noise_free_linear_data_recover_all_nine_parameters(configs):
    """Structural identifiability: exact data of the linear model give back the truth to 1e-6."""
    records = [simulate_record(OFF_NOMINAL, c, seed=int(c), duration_s=10.0, noise=CLEAN, nonlinear=False) for c in configs]
    result = fit_pooled(
        records, TABLE2_SUBJECT, prior=None, nonlinear=False, force_noise_std_N=0.0,
        initial=TABLE3_NOMINAL, tol=1e-15, validation_fraction=0.0,
    )
    error = np.abs(result.values / OFF_NOMINAL.as_vector() - 1.0)
    print(configs, "max relative error", error.max())
    assert result.converged
    assert error.max() < 1e-6


def test_pooled_fit_at_table3_nominal(nominal_pooled):
    """Four configurations x 20 s at 1 kHz, 1 cm, noise variance 1/20: K and C within 5 %, every 2 sigma covers."""
    result = nominal_pooled
    truth = TABLE3_NOMINAL.as_dict()
    rows = []
    for name, p in result.parameters.items():
        err = 100 * (p.value / truth[name] - 1)
        paper = 100 * abs(getattr(TABLE3_IDENTIFIED, name) / truth[name] - 1)
        rows.append(f"{name}: {p.value:.4g} ({err:+.2f} %, paper {paper:.1f} %) +/- {100 * p.rel_std:.2f} %")
        assert p.covers(truth[name]), name
        if name[0] in "KC":
            assert abs(err) < 5.0, name
            assert p.identifiable, name
    print("\n".join(rows))
    assert result.converged and result.nonlinear
    # The fit is at the noise level, on the estimation and on the held-out part.
    for fit in result.records:
        assert fit.rms_residual_m == pytest.approx(fit.noise_std_m, rel=0.05)
        assert fit.validation_rms_m == pytest.approx(fit.noise_std_m, rel=0.1)
    # The equivalent foot impedance comes with its standard errors, for every configuration.
    assert [e.configuration.label for e in result.equivalent] == ["1", "2", "3", "4"]
    for e in result.equivalent:
        true = equivalent_foot_impedance(TABLE2_SUBJECT.geometry, TABLE3_NOMINAL, e.configuration.angles_rad)
        assert abs(e.stiffness_N_per_m - true.stiffness_N_per_m) <= 3 * e.stiffness_std_N_per_m
        assert abs(e.damping_N_s_per_m - true.damping_N_s_per_m) <= 3 * e.damping_std_N_s_per_m
    payload = result.to_dict()
    assert set(payload["parameters"]) == set(PARAMETER_NAMES)
    assert set(payload["equivalent"]) >= {"mass_kg", "damping_N_s_per_m", "stiffness_N_per_m"}
    assert set(payload["fit"]) >= {"rms_residual_m", "validation_rms_m"}
    assert len(result.to_dict(traces=True)["fit"]["records"][0]["traces"]["t_s"]) <= 2000


@pytest.mark.parametrize("config", ["1", "3"])
def test_single_configuration_flags_hip_and_knee_unidentifiable(nominal_records, config):
    """Near-straight legs: the vertical force has small moment arms at hip and knee."""
    record = nominal_records[int(config) - 1]
    result = fit_single(record, TABLE2_SUBJECT)
    print(config, {n: round(100 * p.data_rel_std, 1) for n, p in result.parameters.items()})
    for name in ("K1", "K2", "C1", "C2"):
        assert not result.parameters[name].identifiable, name
        assert result.parameters[name].data_rel_std > 0.3
    # Yet the output matches to the noise level: a "perfect-looking" fit is no evidence.
    assert result.records[0].rms_residual_m == pytest.approx(result.records[0].noise_std_m, rel=0.05)
    assert result.to_dict()["unidentifiable"]


def test_three_parameter_foot_model_for_comparison(nominal_records):
    """Eq. 1 fitted by the same PEM (the paper's 1-DOF comparison): it fits worse than the 3-DOF leg."""
    record = nominal_records[0]
    foot = fit_foot_model([record])
    leg = fit_single(record, TABLE2_SUBJECT)
    k = foot.parameters["K"].value
    true = equivalent_foot_impedance(TABLE2_SUBJECT.geometry, TABLE3_NOMINAL, configuration_angles_rad(1))
    print("foot model", {n: round(p.value, 3) for n, p in foot.parameters.items()}, "3-DOF equivalent", true)
    print("held-out rms: 3-DOF", leg.validation_rms_m, "1-DOF", foot.validation_rms_m)
    assert foot.converged
    assert k == pytest.approx(true.stiffness_N_per_m, rel=0.1)
    assert leg.records[0].simulation_rms_m < foot.records[0].simulation_rms_m
    assert set(foot.parameters) == {"M", "C", "K"}


def _covered(truth_vector, seed, trial, duration_s):
    """One pooled fit of four records of ``truth``: which parameters its 2 sigma covers."""
    truth = LegParameters.from_vector(truth_vector)
    records = [simulate_record(truth, c, seed=seed * 1000 + 10 * trial + int(c), duration_s=duration_s) for c in "1234"]
    result = fit_pooled(records, TABLE2_SUBJECT)
    return np.array([result.parameters[n].covers(getattr(truth, n)) for n in PARAMETER_NAMES], dtype=float)


def _coverage(n_fits, seed, duration_s=20.0):
    rng = np.random.default_rng(seed)
    truths = [TABLE3_NOMINAL.as_vector() * rng.uniform(0.7, 1.3, 9) for _ in range(n_fits)]
    # The fits are independent and single-threaded: one process per core (spawned, not a
    # fork of this process, whose earlier tests may have left threads running).
    with ProcessPoolExecutor(max_workers=min(n_fits, os.cpu_count() or 1), mp_context=mp.get_context("spawn")) as pool:
        covered = list(pool.map(_covered, truths, [seed] * n_fits, range(n_fits), [duration_s] * n_fits))
    return np.sum(covered, axis=0) / n_fits


def test_two_sigma_intervals_cover_the_truth_20_records():
    """5 pooled fits = 20 noisy 1 cm records (10 s each, to stay quick), truth drawn +/-30 % around nominal: 2 sigma covers >= 90 %."""
    per_parameter = _coverage(5, seed=7, duration_s=10.0)
    print("coverage per parameter", dict(zip(PARAMETER_NAMES, per_parameter)))
    assert per_parameter.mean() >= 0.9


@pytest.mark.slow
def test_two_sigma_intervals_cover_the_truth_80_records():
    """20 pooled fits = 80 records."""
    per_parameter = _coverage(20, seed=11)
    print("coverage per parameter", dict(zip(PARAMETER_NAMES, per_parameter)))
    assert per_parameter.mean() >= 0.9
    assert per_parameter.min() >= 0.7  # 20 fits per parameter: 95 % true coverage rarely shows below 70 %


def test_linear_only_fit_at_1cm_is_moved_by_the_nonlinearity(nominal_records, nominal_pooled):
    """At 1 cm the linear-only fit moves K1 and C1 by a sizeable part of their standard error."""
    nl = nominal_pooled
    lin = fit_pooled(nominal_records, TABLE2_SUBJECT, nonlinear=False)
    shift = {n: (lin.parameters[n].value - nl.parameters[n].value) / nl.parameters[n].std for n in ("K1", "C1")}
    print("linear-only minus nonlinear fit, in nonlinear-fit sigmas:", shift)
    assert max(abs(v) for v in shift.values()) > 0.3


def test_noise_estimate():
    rng = np.random.default_rng(2)
    clean = simulate_record(TABLE3_NOMINAL, "2", duration_s=5.0, noise=CLEAN)
    noisy = clean.displacement_m + rng.normal(0, 2e-4, clean.n_samples)
    assert estimate_noise_std(noisy) == pytest.approx(2e-4, rel=0.05)
    assert estimate_noise_std(clean.displacement_m) < 1e-6


def test_progress_is_reported_and_bad_record_sets_are_refused():
    from backend.identification.pem import IdentificationError
    from backend.identification.records import Record

    rec = simulate_record(TABLE3_NOMINAL, "2", seed=9, duration_s=4.0)
    stages = []
    fit_pooled([rec], TABLE2_SUBJECT, nonlinear=False, progress=lambda stage, fraction: stages.append((stage, fraction)))
    assert stages[0][0] == "fit" and stages[-1] == ("done", 1.0)
    assert [f for _, f in stages] == sorted(f for _, f in stages)
    with pytest.raises(IdentificationError, match="at least one record"):
        fit_pooled([], TABLE2_SUBJECT)
    slow = Record(rec.configuration, rec.t_s * 2, rec.force_N, rec.displacement_m)
    with pytest.raises(IdentificationError, match="sampling period"):
        fit_pooled([rec, slow], TABLE2_SUBJECT)
    still = Record(rec.configuration, rec.t_s, rec.force_N, 0 * rec.displacement_m)
    with pytest.raises(IdentificationError, match="identically zero"):
        fit_pooled([still], TABLE2_SUBJECT)
