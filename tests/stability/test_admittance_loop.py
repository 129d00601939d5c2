"""Tests of the seed-002 discrete admittance loop and its shipped calibration."""

from __future__ import annotations

import numpy as np
import pytest

from backend.stability.admittance_loop import (
    RigParameters,
    admittance_coefficients,
    characteristic_polynomial,
    closed_loop_poles,
    continuous_state_space,
    controller_coefficients,
    discretise_zoh,
    negative_real_crossing_K_ad,
    spectral_radius,
    spectral_radius_grid,
    stability_boundaries,
)
from backend.stability.calibrate_seed_002 import table2_effects
from backend.stability.reference import control_loop_spectral_radius
from hardware.profiles import load_rig_profile

PROFILE = load_rig_profile("seed-002")
RIG = RigParameters.from_profile(PROFILE)


def random_rigs(n: int, seed: int) -> list[RigParameters]:
    """Random but physically shaped parameter sets (half with M_ad > 0)."""
    rng = np.random.default_rng(seed)
    return [
        RigParameters(
            moving_mass_kg=rng.uniform(1, 5),
            viscous_damping_N_s_per_m=rng.uniform(10, 300),
            actuator_stiffness_N_per_m=rng.uniform(1e3, 5e4),
            tau_a_s=rng.uniform(0.01, 0.25),
            Kp_N_per_m=rng.uniform(1e4, 1e5),
            Kd_N_s_per_m=rng.uniform(1, 150),
            leg_mass_kg=rng.uniform(5, 30),
            leg_damping_N_s_per_m=rng.uniform(20, 300),
            leg_stiffness_N_per_m=rng.uniform(500, 5000),
            period_s=0.016,
            M_ad_kg=0.0 if i % 2 == 0 else rng.uniform(0.1, 5.0),
        )
        for i in range(n)
    ]


# --- shipped calibration -------------------------------------------------------


def test_profile_reproduces_fig11_boundaries():
    found = stability_boundaries(RIG, 15.0)
    assert [b.pole_kind for b in found] == ["real", "complex"]
    assert [b.becomes_stable for b in found] == [True, False]
    assert found[0].K_ad_N_per_m == pytest.approx(969.0, rel=1e-2)
    assert found[1].K_ad_N_per_m == pytest.approx(21265.0, rel=1e-2)


def test_profile_is_stable_only_between_the_boundaries():
    b1, b2 = (b.K_ad_N_per_m for b in stability_boundaries(RIG, 15.0))
    assert spectral_radius(RIG, np.sqrt(b1 * b2), 15.0) < 1.0
    assert spectral_radius(RIG, 0.5 * b1, 15.0) > 1.0
    assert spectral_radius(RIG, 2.0 * b2, 15.0) > 1.0
    # Fig. 11: below boundary 1 the dominant pole is on the negative real axis.
    poles = closed_loop_poles(RIG, 0.5 * b1, 15.0)
    dom = poles[np.argmax(np.abs(poles))]
    assert dom.real < -1.0 and abs(dom.imag) < 1e-9


def test_profile_has_a_single_boundary_at_33_kN_per_m():
    rig = RIG.replace(actuator_stiffness_N_per_m=33e3)
    found = stability_boundaries(rig, 12.0, K_ad_max_N_per_m=1e6, n_grid=1500)
    assert len(found) == 1
    assert found[0].pole_kind == "real" and found[0].becomes_stable
    grid = np.geomspace(found[0].K_ad_N_per_m * 1.01, 1e6, 500)
    assert np.all(spectral_radius_grid(rig, grid, 12.0) < 1.0)


def test_profile_reproduces_table2_rows_it_claims():
    claimed = PROFILE["calibration"]["achieved"]["table2_rows_holding"]
    assert claimed, "profile claims no Table 2 rows"
    effects = table2_effects(RIG, 15.0)
    assert [n for n, r in effects.items() if r["row_holds"]] == claimed


def test_profile_loader_rejects_bad_names():
    assert PROFILE["name"] == "seed-002"
    assert PROFILE["calibration"]["script"] == "backend/stability/calibrate_seed_002.py"
    with pytest.raises(ValueError):
        load_rig_profile("../profiles/seed-002")
    with pytest.raises(FileNotFoundError):
        load_rig_profile("no-such-rig")


# --- loop algebra ----------------------------------------------------------------


def test_reduced_characteristic_polynomial_matches_transfer_functions():
    # Delta(z) = z D Q (1 + G1 H1 - k H1 - G1 G_ad H2), with H from C (zI - Ad)^-1 Bd.
    rng = np.random.default_rng(3)
    for p in random_rigs(6, seed=11):
        A, B, C = continuous_state_space(p)
        Ad, Bd = discretise_zoh(A, B, p.period_s)
        bc1, bc2 = controller_coefficients(p)
        K_ad, C_ad = 10 ** rng.uniform(2, 5), rng.uniform(1, 50)
        a0, a1, a2 = (float(v) for v in admittance_coefficients(K_ad, C_ad, p.M_ad_kg, p.period_s))
        delta = characteristic_polynomial(p, K_ad, C_ad)
        for z in (0.7 + 0.4j, -1.3 + 0.2j, 2.0 - 1.0j):
            h = C @ np.linalg.solve(z * np.eye(3) - Ad, Bd)
            h1, h2 = h[0, 0], h[1, 0]
            g1 = bc1 + bc2 / z
            g_ad = 1.0 / (a0 + a1 / z + a2 / z**2)
            d = np.linalg.det(z * np.eye(3) - Ad)
            q = a0 * z**2 + a1 * z + a2
            expected = z * d * q * (1 + g1 * h1 - p.actuator_stiffness_N_per_m * h1 - g1 * g_ad * h2)
            assert np.polyval(delta, z) == pytest.approx(expected, rel=1e-9)


def test_grid_equals_numpy_roots_per_point():
    K = np.geomspace(10.0, 3e5, 9)
    C = np.array([0.0, 5.0, 15.0, 40.0])
    KK, CC = np.meshgrid(K, C, indexing="ij")
    for p in random_rigs(6, seed=5):
        grid = spectral_radius_grid(p, KK, CC)
        assert grid.shape == KK.shape
        ref = np.array(
            [[np.max(np.abs(np.roots(characteristic_polynomial(p, k, c)))) for c in C] for k in K]
        )
        np.testing.assert_allclose(grid, ref, rtol=0, atol=1e-9)


def test_grid_equals_python_control_loop():
    rng = np.random.default_rng(17)
    rigs = random_rigs(8, seed=23)
    for p in rigs:
        K_ad = 10 ** rng.uniform(2, 5.5, size=3)
        C_ad = rng.uniform(0.5, 60, size=3)
        grid = spectral_radius_grid(p, K_ad, C_ad)
        ref = [control_loop_spectral_radius(p, k, c) for k, c in zip(K_ad, C_ad)]
        np.testing.assert_allclose(grid, ref, rtol=0, atol=1e-9)


def test_boundary_1_bisection_matches_closed_form_crossing_at_minus_one():
    for C_ad in (5.0, 10.0, 15.0, 20.0):
        found = stability_boundaries(RIG, C_ad)
        assert found[0].pole_kind == "real"
        assert found[0].K_ad_N_per_m == pytest.approx(negative_real_crossing_K_ad(RIG, C_ad), rel=1e-8)


def test_input_matrix_carries_one_over_M_tau():
    A, B, _ = continuous_state_space(RIG)
    M = RIG.moving_mass_kg + RIG.leg_mass_kg
    assert B[2, 0] == pytest.approx(1.0 / (M * RIG.tau_a_s))
    # Characteristic polynomial of A is eq. 23 divided by M tau_a.
    K = RIG.actuator_stiffness_N_per_m + RIG.leg_stiffness_N_per_m
    Cm = RIG.viscous_damping_N_s_per_m + RIG.leg_damping_N_s_per_m
    tau = RIG.tau_a_s
    expected = np.array([M * tau, Cm * tau + M, K * tau + Cm, K]) / (M * tau)
    np.testing.assert_allclose(np.poly(A), expected, rtol=1e-12)
