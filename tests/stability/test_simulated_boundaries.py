"""The paper's experimental check (seed 002, Fig. 13), on the simulated rig.

Step tests of the session's admittance controller on the nonlinear pneumatic
simulator (seeded sensor noise, quantised sensors, PWM on/off valves, gas law),
driven directly period by period (``backend.stability.experiment``). A run is
unstable when the signal energy of ``x``, ``x_c`` or ``Delta x`` grows 100-fold
over its noise floor.

Boundary 1 (C_ad = 15 N s/m) is reproduced within a few per cent. Boundary 2
is not: the simulator's is about 13 % above the analytical 21 265 N/m. The
cause is the valves' timing, not noise, quantisation, flow saturation or the
pressure-dependent stiffness:

* the simulator realises the lag ``1/(tau_a s + 1)`` with on/off valves that
  each period open just long enough to close ``1 - exp(-T/tau_a)`` of the
  air-mass gap, so the period's force change arrives early in the period,
  with less phase lag than the paper's continuous lag behind a held ``u_c``.
  Boundary 2 is a 4 Hz oscillation of the inner position loop and moves up
  with less lag; boundary 1 (a real pole at ``z = -1``) hardly moves;
* the linear model of that timing (lag applied at the period start,
  ``front_loaded_lag_spectral_radius``) puts boundary 2 at +18 %; the
  simulator's finite on-times put it between that and the paper's model;
* replacing only the valves by the continuous lag
  (``ContinuousLagRigSimulator``, same noise and gas law) brings the
  simulator's boundary 2 back to the analytical value.

In noise-free variants (investigated while writing this, see the report) the
shift was the same with and without quantisation (+13.3 %), larger with ten
times the valve flow (+22 %, shorter on-times), and the continuous-lag
variant's residual grew with the step size (+2 % at 5 mm, +7 % at 40 mm): that
part is the position-dependent stiffness of eq. 7.
"""

from __future__ import annotations

import math

import pytest

from backend.stability.experiment import (
    ContinuousLagRigSimulator,
    bisect_boundary,
    front_loaded_lag_spectral_radius,
    run_step_test,
)
from backend.stability.regions import boundary_curves, rig_parameters
from scipy.optimize import brentq

C_AD = 15.0
RIG = rig_parameters("seed-002")
B1, B2 = (b.K_ad_N_per_m for b in boundary_curves(RIG, C_AD)[0])


def unstable_at(K_ad: float, **kw) -> bool:
    return run_step_test(K_ad_N_per_m=K_ad, C_ad_N_s_per_m=C_AD, **kw).unstable


def bisected(lo: float, hi: float, **kw) -> float:
    lo, hi = bisect_boundary(lambda K: unstable_at(K, **kw), lo, hi, rel_tol=0.03)
    return math.sqrt(lo * hi)


@pytest.fixture(scope="module")
def simulated_b2() -> float:
    return bisected(0.9 * B2, 1.5 * B2)


def test_analytical_boundaries_are_the_papers():
    assert B1 == pytest.approx(969.0, rel=1e-3) and B2 == pytest.approx(21265.0, rel=1e-3)


def test_boundary_1_inside_bounded_outside_growing():
    inside = run_step_test(K_ad_N_per_m=1.15 * B1, C_ad_N_s_per_m=C_AD, seed=3)
    outside = run_step_test(K_ad_N_per_m=0.85 * B1, C_ad_N_s_per_m=C_AD, seed=3)
    assert not inside.unstable and inside.max_growth < 50
    assert outside.unstable and outside.growth["delta_x"] > 200
    # Below boundary 1 the admittance chatters: delta_x swings about its mean every period.
    dx = outside.signals["delta_x_m"][-60:]
    dx = dx - dx.mean()
    assert sum(a * b < 0 for a, b in zip(dx[:-1], dx[1:])) > 50


def test_boundary_2_inside_bounded_outside_growing():
    inside = run_step_test(K_ad_N_per_m=0.9 * B2, C_ad_N_s_per_m=C_AD, seed=4)
    # Outside the simulator's own boundary 2 (13 % above the analytical one, see the module notes).
    outside = run_step_test(K_ad_N_per_m=1.3 * B2, C_ad_N_s_per_m=C_AD, seed=4)
    assert not inside.unstable and inside.max_growth < 20
    assert outside.unstable and outside.growth["x"] > 1e3
    # The oscillation builds up over the run before the rig's limits cap it.
    e = outside.energies["x"]
    assert e[1] > e[0]


def test_boundary_1_by_bisection_within_10_percent_of_analytical():
    found = bisected(0.7 * B1, 1.4 * B1)
    assert found == pytest.approx(B1, rel=0.10)


@pytest.mark.xfail(strict=True, reason="the simulator's PWM valve timing puts boundary 2 about 13 % higher (module notes)")
def test_boundary_2_by_bisection_within_10_percent_of_analytical(simulated_b2):
    assert simulated_b2 == pytest.approx(B2, rel=0.10)


def test_boundary_2_shift_is_the_valve_timing(simulated_b2):
    # The simulator's boundary 2 lies between the paper's continuous lag and
    # the lag applied at the start of each period, and nearer the latter.
    front_loaded = brentq(lambda K: front_loaded_lag_spectral_radius(RIG, K, C_AD) - 1.0, B2, 2 * B2, rtol=1e-8)
    assert front_loaded == pytest.approx(1.18 * B2, rel=0.03)
    assert 1.05 * B2 < simulated_b2 < front_loaded
    assert simulated_b2 == pytest.approx(front_loaded, rel=0.10)
    # With the valves replaced by the continuous lag, boundary 2 is the analytical one again.
    continuous = bisected(0.8 * B2, 1.3 * B2, simulator_factory=ContinuousLagRigSimulator)
    assert continuous == pytest.approx(B2, rel=0.05)
