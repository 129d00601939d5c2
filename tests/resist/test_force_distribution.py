"""Exact cable-force distribution against the paper's 8 steps (eqs. 26-40) and independent checks."""

import math

import numpy as np
import pytest
from scipy.optimize import linprog, minimize

from backend.resist.force_distribution import (
    ForceDistributor,
    ForceLimits,
    LimitsError,
    distribute_enumeration,
    distribute_exact,
    distribute_paper,
    force_bounds,
    is_feasible,
)


def _cases(n, seed=0, parallel=False):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        B = rng.normal(size=(2, 4)) * 0.3
        if parallel:
            B[:, 1] = B[:, 0] * rng.choice([2.0, -1.5])
        f_prev = rng.uniform(0.1, 100.0, 4)
        lo, hi = force_bounds(f_prev, 0.1, 100.0, 2.0)
        # Torques near what the previous forces give (often reachable) and far (often not).
        tau = B @ f_prev + rng.normal(size=2) * rng.choice([0.1, 1.0, 3.0])
        yield B, tau, lo, hi


def _kkt_gap(B, tau, f, lo, hi):
    """Largest violation of the KKT conditions of min 1/2|f|^2 s.t. B f = tau, lo <= f <= hi."""
    tol = 1e-7
    free = (f > lo + tol) & (f < hi - tol)
    if free.sum() < 2:
        return 0.0  # a vertex or an edge: certified by the other tests
    nu, *_ = np.linalg.lstsq(B[:, free].T, f[free], rcond=None)
    z = B.T @ nu
    gap = float(np.max(np.abs(z[free] - f[free])))
    at_lo, at_hi = (~free) & (f <= lo + tol), (~free) & (f >= hi - tol)
    gap = max(gap, float(np.max(z[at_lo] - lo[at_lo], initial=0.0)), float(np.max(hi[at_hi] - z[at_hi], initial=0.0)))
    return gap


def _compare_with_paper(n_cases):
    n_feasible = n_better = 0
    worst_residual_when_feasible = 0.0
    distributor = ForceDistributor()
    for B, tau, lo, hi in _cases(n_cases):
        e = distribute_exact(B, tau, lo, hi, distributor)
        p = distribute_paper(B, tau, lo, hi)
        # Bounds hold exactly, for both.
        assert np.all(e.forces_N >= lo) and np.all(e.forces_N <= hi)
        assert np.all(p.forces_N >= lo) and np.all(p.forces_N <= hi)
        # Constraint violation (the equality residual) never larger ...
        assert e.residual_Nm <= p.residual_Nm + 1e-9
        # ... and the cost never larger when the paper met the equality.
        if p.exact:
            assert e.cost <= p.cost * (1 + 1e-12) + 1e-9
            n_better += e.cost < p.cost - 1e-6
        feasible = is_feasible(B, tau, lo, hi)
        assert e.exact == feasible
        if feasible:
            n_feasible += 1
            worst_residual_when_feasible = max(worst_residual_when_feasible, e.residual_Nm)
    assert worst_residual_when_feasible < 1e-8
    # Both kinds of case are well represented, and the paper's early stop is really
    # sub-optimal on some of them.
    assert 0.3 * n_cases < n_feasible < 0.8 * n_cases
    assert n_better > 0.005 * n_cases


def test_exact_is_never_worse_than_the_papers_8_steps():
    _compare_with_paper(2000)


@pytest.mark.slow
def test_exact_is_never_worse_than_the_papers_8_steps_on_10000_cases():
    # The 10 000 cases (about 25 s here); bench/cable_step.py runs them too.
    _compare_with_paper(10_000)


def test_exact_agrees_with_the_81_face_enumeration_and_satisfies_kkt():
    for B, tau, lo, hi in _cases(800, seed=1):
        e = distribute_exact(B, tau, lo, hi)
        q = distribute_enumeration(B, tau, lo, hi)
        np.testing.assert_allclose(e.forces_N, q.forces_N, atol=1e-6)
        if e.exact:
            assert _kkt_gap(B, tau, e.forces_N, lo, hi) < 1e-6


def test_degenerate_parallel_columns_are_still_exact():
    for B, tau, lo, hi in _cases(800, seed=2, parallel=True):
        e = distribute_exact(B, tau, lo, hi)
        q = distribute_enumeration(B, tau, lo, hi)
        assert abs(e.residual_Nm - q.residual_Nm) < 1e-7
        assert abs(e.cost - q.cost) <= 1e-6 * max(1.0, q.cost)


def test_feasible_optimum_matches_slsqp_and_feasibility_matches_an_lp():
    checked = 0
    for B, tau, lo, hi in _cases(300, seed=3):
        lp = linprog(np.zeros(4), A_eq=B, b_eq=tau, bounds=list(zip(lo, hi)), method="highs")
        assert is_feasible(B, tau, lo, hi) == (lp.status == 0)
        e = distribute_exact(B, tau, lo, hi)
        if not e.exact:
            continue
        r = minimize(lambda f: 0.5 * f @ f, lp.x, jac=lambda f: f, bounds=list(zip(lo, hi)),
                     constraints=[{"type": "eq", "fun": lambda f: B @ f - tau, "jac": lambda f: B}],
                     method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
        if r.success and np.linalg.norm(B @ r.x - tau) < 1e-7 and np.all(r.x >= lo - 1e-9) and np.all(r.x <= hi + 1e-9):
            assert e.cost <= 0.5 * r.x @ r.x + 1e-6
            checked += 1
    assert checked > 100


def test_infeasible_case_keeps_bounds_and_minimises_the_residual():
    # tau far outside what the box can produce: the answer is the nearest reachable torque.
    B = np.array([[0.085, 0.256, -0.019, -0.385], [0.0, 0.0, 0.069, -0.104]])
    lo, hi = force_bounds([0.1] * 4, 0.1, 100.0, 2.0)
    r = distribute_exact(B, [30.0, 5.0], lo, hi)
    assert not r.exact and np.all(r.forces_N >= lo) and np.all(r.forces_N <= hi)
    grid = np.stack(np.meshgrid(*[np.linspace(l, h, 9) for l, h in zip(lo, hi)]), -1).reshape(-1, 4)
    best = np.min(np.linalg.norm(grid @ B.T - np.array([30.0, 5.0]), axis=1))
    assert r.residual_Nm <= best + 1e-9


def test_bounds_never_allow_more_than_the_step_limit():
    rng = np.random.default_rng(7)
    f = rng.uniform(0.1, 100.0, (2000, 4))
    for row in f:
        lo, hi = force_bounds(row, 0.1, 100.0, 2.0)
        assert np.all(row - lo <= 2.0) and np.all(hi - row <= 2.0) and np.all(lo <= hi)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(f_min_N=5.0, f_max_N=1.0), "F_min = 5 N is above F_max = 1 N"),
        (dict(f_min_N=-0.1), "can only pull"),
        (dict(f_min_N=2.0, f_max_N=2.0), "no freedom"),
        (dict(df_max_N=0.0), "dF_max"),
        (dict(f_max_N=math.inf), "finite"),
    ],
)
def test_infeasible_limits_are_rejected_with_a_clear_message(kwargs, message):
    with pytest.raises(LimitsError, match=message):
        ForceLimits(**kwargs)


def test_crossed_bounds_are_rejected():
    with pytest.raises(LimitsError):
        distribute_exact(np.ones((2, 4)), [0, 0], [1, 1, 1, 1], [0, 0, 0, 0])
