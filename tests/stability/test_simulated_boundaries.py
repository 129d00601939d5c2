"""The paper's experimental check (seed 002, Fig. 13), on the simulated rig.

Step tests of the session's admittance controller on the nonlinear pneumatic
simulator (seeded sensor noise, quantised sensors, PWM on/off valves, gas law),
driven directly period by period (``backend.stability.experiment``). A run is
unstable when the signal energy of ``x``, ``x_c`` or ``Delta x`` grows 100-fold
over its noise floor.

Both boundaries (C_ad = 15 N s/m) are reproduced within a few per cent.
Boundary 2 depends on when, within a PWM period, the valves move the air: the
simulator centres each valve's pulse in the period, so on average the air
arrives half a period after the command, as with the paper's continuous lag
``1/(tau_a s + 1)`` behind a held ``u_c``.  With edge-aligned pulses (the air
moved at the start of the period, less phase lag) boundary 2, a 4 Hz oscillation
of the inner position loop, was 13 % above the analytical 21 265 N/m; the
linear model of that timing (``front_loaded_lag_spectral_radius``) puts it at
+18 %.  Boundary 1 (a real pole at ``z = -1``) hardly moves with the timing.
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
    outside = run_step_test(K_ad_N_per_m=1.3 * B2, C_ad_N_s_per_m=C_AD, seed=4)
    assert not inside.unstable and inside.max_growth < 20
    assert outside.unstable and outside.growth["x"] > 1e3
    # The oscillation builds up over the run before the rig's limits cap it.
    e = outside.energies["x"]
    assert e[1] > e[0]


def test_boundary_1_by_bisection_within_10_percent_of_analytical():
    found = bisected(0.7 * B1, 1.4 * B1)
    assert found == pytest.approx(B1, rel=0.10)


def test_boundary_2_by_bisection_within_10_percent_of_analytical(simulated_b2):
    assert simulated_b2 == pytest.approx(B2, rel=0.10)


def test_boundary_2_depends_on_the_valve_timing(simulated_b2):
    # Air moved at the start of each period (edge-aligned PWM) would put boundary 2
    # 18 % up; the simulator's centred pulses keep it at the continuous lag's.
    front_loaded = brentq(lambda K: front_loaded_lag_spectral_radius(RIG, K, C_AD) - 1.0, B2, 2 * B2, rtol=1e-8)
    assert front_loaded == pytest.approx(1.18 * B2, rel=0.03)
    assert simulated_b2 == pytest.approx(B2, rel=0.05)
    # With the valves replaced by the continuous lag, boundary 2 is the analytical one again.
    continuous = bisected(0.8 * B2, 1.3 * B2, simulator_factory=ContinuousLagRigSimulator)
    assert continuous == pytest.approx(B2, rel=0.05)
