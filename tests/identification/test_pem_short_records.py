"""Short single-record fits: a finite, symmetric, positive definite covariance, unpinned parameters flagged.

Before the fix the covariance was the pseudo-inverse of the information
matrix: a direction the data do not pin got zero variance (a parameter
"known exactly"), or, through round-off's negative eigenvalues, a NaN
standard error and NaN rows in ``covariance_log``.
"""

import json

import numpy as np
import pytest

from backend.identification.pem import (
    DEFAULT_FORCE_NOISE_STD_N,
    UNPINNED_STD_LOG,
    Leg3DofFamily,
    _bounded_inverse,
    _Objective,
    _prepare,
    fit_single,
)
from backend.identification.simulation import simulate_record
from backend.identification.subject import TABLE2_SUBJECT
from hardware.plants.leg3dof import PARAMETER_NAMES, TABLE3_NOMINAL

# (duration_s, configuration, seed) of paper-noise records whose single fit
# left some parameter unpinned; the first three gave NaN before the fix, the
# last (4 s, knee bent the other way) a zero standard error for C2.
SHORT_RECORDS = [(0.3, "1", 6), (0.5, "3", 2), (0.8, "1", 4), (4.0, "3", 0)]


def _assert_finite_spd(cov: np.ndarray) -> None:
    assert np.all(np.isfinite(cov))
    np.testing.assert_array_equal(cov, cov.T)
    assert np.linalg.eigvalsh(cov).min() > 0.0


@pytest.mark.parametrize("duration_s, configuration, seed", SHORT_RECORDS)
def test_short_single_record_has_a_finite_covariance_and_flags_what_it_does_not_pin(duration_s, configuration, seed):
    record = simulate_record(TABLE3_NOMINAL, configuration, duration_s=duration_s, seed=seed)
    result = fit_single(record, TABLE2_SUBJECT)
    _assert_finite_spd(result.covariance_log)
    rel = {n: p.rel_std for n, p in result.parameters.items()}
    print(duration_s, configuration, seed, {n: round(v, 3) for n, v in rel.items()})
    # Every standard error is positive and finite, at most the cap: none is "known exactly".
    assert all(0.0 < v <= UNPINNED_STD_LOG * (1 + 1e-12) for v in rel.values())
    unpinned = [n for n, v in rel.items() if v == pytest.approx(UNPINNED_STD_LOG, rel=1e-9)]
    assert unpinned, "these records leave some parameter unpinned"
    assert set(unpinned) <= set(result.unidentifiable)
    for name, p in result.parameters.items():
        assert np.isfinite(p.std) and np.isfinite(p.data_rel_std), name
        assert p.identifiable == (max(p.data_rel_std, p.rel_std) <= result.threshold)
    # The equivalent foot impedance's errors follow from the covariance: finite too.
    for e in result.equivalent:
        assert np.isfinite([e.mass_std_kg, e.damping_std_N_s_per_m, e.stiffness_std_N_per_m]).all()
    payload = json.loads(result.to_json())  # allow_nan=False: would raise on a NaN
    assert all(payload["parameters"][n]["std"] is not None for n in unpinned)


def test_a_diverging_trial_parameter_vector_has_a_finite_large_residual():
    """Levenberg-Marquardt steps back from a finite, large residual; from a NaN it cannot.

    The 4 s record above, with one BLAS thread, had the optimiser try log C2 of
    about 1e6 (a direction it does not pin): exp overflowed and the fit ended in NaN.
    """
    record = simulate_record(TABLE3_NOMINAL, "3", duration_s=1.0, seed=0)
    objective = _Objective(Leg3DofFamily(TABLE2_SUBJECT, [record.configuration.angles_rad]),
                           _prepare([record], 0.2, DEFAULT_FORCE_NOISE_STD_N), None)
    theta = np.log(TABLE3_NOMINAL.as_vector())
    cost = float(objective.fun(theta) @ objective.fun(theta))
    for name, log_value in (("C2", 1.0e6), ("K1", 800.0), ("J3", np.inf), ("K2", np.nan)):
        trial = theta.copy()
        trial[PARAMETER_NAMES.index(name)] = log_value
        residual, jacobian = objective.fun(trial), objective.jac(trial)
        assert np.all(np.isfinite(residual)) and np.all(np.isfinite(jacobian)), name
        assert residual @ residual > 1e3 * cost, name


def test_bounded_inverse_floors_only_what_is_not_pinned():
    rng = np.random.default_rng(1)
    Q, _ = np.linalg.qr(rng.normal(size=(5, 5)))
    # One direction with no information and one round-off negative eigenvalue.
    H = (Q * np.array([0.0, -1e-13, 2.0, 50.0, 1e4])) @ Q.T
    inv = _bounded_inverse(H)
    _assert_finite_spd(inv)
    np.testing.assert_allclose(np.linalg.eigvalsh(inv), [1e-4, 0.02, 0.5, UNPINNED_STD_LOG**2, UNPINNED_STD_LOG**2], rtol=1e-9)
    # A matrix that pins every direction better than the cap is inverted as it is.
    H_pinned = (Q * np.array([0.5, 3.0, 20.0, 400.0, 1e5])) @ Q.T
    np.testing.assert_allclose(_bounded_inverse(H_pinned), np.linalg.inv(H_pinned), rtol=1e-9, atol=1e-12)


def test_long_pooled_fit_is_unchanged(nominal_pooled):
    """Four configurations x 20 s: estimates and standard errors as before the fix, to 1 % of their own spread.

    The recorded values were produced by pem.py before the fix (pseudo-inverse
    covariance) from the same records, with OpenBLAS's default threads. With one
    BLAS thread per process (hardware/__init__.py) matrix products sum in
    another order, Levenberg-Marquardt takes another path (16 function
    evaluations against 19) and stops elsewhere within its tolerance: ``ftol``
    1e-10 on a cost of about 3e4 leaves ``sqrt(2 * 1e-10 * 3e4)`` ~ 0.25 % of
    a standard error in any direction; J3 moved by 0.08 % of its standard
    error (2e-4 relative), the others by less. So each estimate is compared in
    units of its own standard error (log scale), not to 1e-9: a change of 1 %
    of a standard error is numerical noise, not a different fit; one the fix
    could make (a pinned parameter floored, a changed covariance) is far
    larger.
    """
    values = (201.54655830109652, 99.0840630031222, 25.075122655498777, 40.16160949808928, 19.909086941221236,
              10.036697457441297, 0.1563428942324352, 0.050610427285562185, 0.0038179158312646355)
    rel_std = (0.012156900988106616, 0.007660686079562389, 0.0030297095805719826, 0.009545156788114444,
               0.008627873473436323, 0.0023891158894031503, 0.22210899317864571, 0.16268011754862838,
               0.25596007142731864)
    data_rel_std = (0.013995971247911966, 0.008114865128653847, 0.0031264305909699253, 0.010112415329869505,
                    0.00915435305315877, 0.002491722385491042, 0.337333905843217, 0.20060040082828742,
                    0.4135931408050002)
    params = list(nominal_pooled.parameters.values())
    moved_in_std = np.log([p.value for p in params]) - np.log(values)
    np.testing.assert_array_less(np.abs(moved_in_std / rel_std), 0.01)
    # The standard errors follow the Jacobian at the stopping point: 1e-3 relative holds them (moved 6e-5).
    np.testing.assert_allclose([p.rel_std for p in params], rel_std, rtol=1e-3)
    np.testing.assert_allclose([p.data_rel_std for p in params], data_rel_std, rtol=1e-3)
    assert nominal_pooled.unidentifiable == ["J1", "J3"]
    _assert_finite_spd(nominal_pooled.covariance_log)
