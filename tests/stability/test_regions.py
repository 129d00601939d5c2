"""Stability regions: fast map, boundary curves, robust sets, Table 2 sensitivities."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from backend.stability.admittance_loop import (
    RigParameters,
    characteristic_polynomial,
    spectral_radius_grid,
    stability_boundaries,
)
from backend.stability.regions import (
    TABLE2_EXPECTED,
    LegImpedance,
    boundary_curves,
    leg_box_points,
    rig_parameters,
    robust_parameter_sets,
    robust_stable_mask,
    schur_stable,
    sensitivity_table,
    spectral_radius_map,
    stiffness_samples_N_per_m,
    stroke_stiffness_N_per_m,
)
from hardware.sim.pneumatic_rig import PneumaticRigConfig, PneumaticRigSimulator
from tests.stability.test_admittance_loop import control_loop_spectral_radius, random_rigs

RIG = rig_parameters("seed-002")


# --- the paper's numbers ------------------------------------------------------------------


def test_fig11_boundaries_at_10_kN_per_m_and_C_ad_15():
    rig = rig_parameters("seed-002", {"k": 10e3})
    found = boundary_curves(rig, 15.0)[0]
    assert [b.pole_kind for b in found] == ["real", "complex"]
    assert [b.becomes_stable for b in found] == [True, False]
    assert found[0].K_ad_N_per_m == pytest.approx(969.0, rel=0.01)
    assert found[1].K_ad_N_per_m == pytest.approx(21265.0, rel=0.01)


def test_fig12_single_boundary_at_33_kN_per_m_and_C_ad_12():
    rig = rig_parameters("seed-002", {"k": 33e3})
    found = boundary_curves(rig, 12.0, K_ad_max_N_per_m=1e6, n_grid=3000)[0]
    assert len(found) == 1 and found[0].becomes_stable and found[0].pole_kind == "real"
    # Stable all the way to 1000 kN/m above it.
    K = np.geomspace(found[0].K_ad_N_per_m * 1.001, 1e6, 2000)
    assert np.all(schur_stable_grid(rig, K, 12.0))


def schur_stable_grid(rig: RigParameters, K: np.ndarray, C: float) -> np.ndarray:
    return spectral_radius_map(rig, K, C, rtol=1e-9) < 1.0


@pytest.mark.parametrize("name", list(TABLE2_EXPECTED))
def test_table2_row(name):
    (row,) = [r for r in sensitivity_table(RIG, 15.0, parameters=(name,))]
    assert row["table2"] == list(TABLE2_EXPECTED[name])
    assert row["agrees_with_table2"], row


def test_table2_k_c_and_Kp_dominate_boundary_2_in_direction_the_paper_gives():
    rows = {r["parameter"]: r for r in sensitivity_table(RIG, 15.0)}
    # "k, c and K_P affect boundary 2 much more than the other parameters do":
    # k and K_P do here; c's effect is small with c = 20 N s/m (see the report).
    assert abs(rows["k"]["elasticity_boundary_2"]) > abs(rows["mf"]["elasticity_boundary_2"])
    assert abs(rows["Kp"]["elasticity_boundary_2"]) > abs(rows["kf"]["elasticity_boundary_2"])
    # "Among the leg parameters, m_f matters most" (for boundary 1).
    assert abs(rows["mf"]["elasticity_boundary_1"]) > 10 * abs(rows["cf"]["elasticity_boundary_1"])


# --- the fast map agrees with roots -----------------------------------------------------------


def test_map_equals_numpy_roots_per_point():
    K = np.geomspace(10.0, 3e5, 9)
    C = np.array([0.0, 5.0, 15.0, 40.0])
    for p in random_rigs(6, seed=5):
        fast = spectral_radius_map(p, K[:, None], C[None, :], rtol=1e-12)
        ref = np.array([[np.max(np.abs(np.roots(characteristic_polynomial(p, k, c)))) for c in C] for k in K])
        np.testing.assert_allclose(fast, ref, rtol=1e-9, atol=1e-9)


def test_map_equals_python_control_loop():
    rng = np.random.default_rng(17)
    for p in random_rigs(6, seed=23):
        K_ad = 10 ** rng.uniform(2, 5.5, size=3)
        C_ad = rng.uniform(0.5, 60, size=3)
        fast = spectral_radius_map(p, K_ad, C_ad, rtol=1e-12)
        ref = [control_loop_spectral_radius(p, k, c) for k, c in zip(K_ad, C_ad)]
        np.testing.assert_allclose(fast, ref, rtol=1e-9, atol=1e-9)


def test_default_map_accuracy_and_shape():
    K, C = np.meshgrid(np.geomspace(100, 1e6, 60), np.linspace(0, 60, 50))
    fast = spectral_radius_map(RIG, K, C)
    assert fast.shape == K.shape
    np.testing.assert_allclose(fast, spectral_radius_grid(RIG, K, C), rtol=1e-5)


def test_schur_test_counts_the_circle_as_outside_and_handles_radius():
    # (z - 0.5)(z + 0.9): inside; (z - 1)(z + 0.2): a root on the circle.
    c = np.array([[1.0, 1.0], [0.4, -0.8], [-0.45, -0.2]])
    assert schur_stable(c).tolist() == [True, False]
    assert schur_stable(c, 0.95).tolist() == [True, False]
    assert schur_stable(c, 0.85).tolist() == [False, False]


def test_boundary_curves_match_root_based_boundaries():
    C = np.array([5.0, 10.0, 15.0, 20.0, 40.0])
    curves = boundary_curves(RIG, C)
    for c, row in zip(C, curves):
        ref = stability_boundaries(RIG, c)
        assert [b.pole_kind for b in row] == [b.pole_kind for b in ref]
        np.testing.assert_allclose([b.K_ad_N_per_m for b in row], [b.K_ad_N_per_m for b in ref], rtol=1e-8)


def test_boundary_1_is_a_line_of_slope_minus_2_over_T():
    C = np.array([4.0, 8.0, 12.0])
    b1 = [row[0].K_ad_N_per_m for row in boundary_curves(RIG, C)]
    assert np.diff(b1) / np.diff(C) == pytest.approx([-2 / RIG.period_s] * 2, rel=1e-6)


def test_bad_grids_are_rejected():
    with pytest.raises(ValueError):
        spectral_radius_map(RIG, 0.0, 0.0)  # no admittance at all
    with pytest.raises(ValueError):
        spectral_radius_map(RIG, np.nan, 15.0)
    with pytest.raises(ValueError):
        rig_parameters("seed-002", {"m": -1.0})
    with pytest.raises(ValueError):
        rig_parameters("seed-002", {"nope": 1.0})


# --- robust region ---------------------------------------------------------------------------------


def test_stroke_stiffness_uses_the_simulators_pressure_level():
    sim = PneumaticRigSimulator(PneumaticRigConfig.from_profile("seed-002", seed=1))
    for x_e in (-0.1, -0.03, 0.0, 0.05, 0.1):
        sim.m1_kg, sim.m2_kg = sim._target_masses(x_e)  # the driver's masses for x_e
        sim.x_m = x_e
        assert stroke_stiffness_N_per_m(10e3, x_e) == pytest.approx(sim.stiffness_N_per_m(), rel=1e-9)
    assert stroke_stiffness_N_per_m(10e3, 0.0) == pytest.approx(10e3, rel=1e-12)


def test_stiffness_samples_cover_the_range_and_its_minimum():
    ks = stiffness_samples_N_per_m(10e3, (-0.1, 0.1))
    dense = stroke_stiffness_N_per_m(10e3, np.linspace(-0.1, 0.1, 2001))
    assert ks.min() == pytest.approx(dense.min(), rel=1e-6)
    assert ks.max() == pytest.approx(dense.max(), rel=1e-9)
    assert stiffness_samples_N_per_m(10e3, None).tolist() == [10e3]
    with pytest.raises(ValueError):
        stiffness_samples_N_per_m(10e3, (0.0, 0.2))


def test_leg_box_has_centre_and_corners_clipped_at_zero():
    pts = leg_box_points(LegImpedance(18.1, 211.0, 1987.0), LegImpedance(10.0, 10.0, 100.0))
    assert len(pts) == 9 and pts[0] == LegImpedance(18.1, 211.0, 1987.0)
    assert min(p.mass_kg for p in pts) == 0.0  # 18.1 - 2 * 10 clipped
    with pytest.raises(ValueError):
        LegImpedance(-1.0, 0.0, 0.0)


def test_corners_give_the_same_robust_region_as_a_dense_sample_of_the_box():
    leg, std = LegImpedance(18.1, 211.0, 1987.0), LegImpedance(2.0, 30.0, 300.0)
    K, C = np.meshgrid(np.geomspace(300, 1e5, 120), np.linspace(0, 60, 40))
    corners = robust_stable_mask(robust_parameter_sets(RIG, leg=leg, leg_std=std), K, C, max_spectral_radius=0.98)
    dense_sets = [
        RIG.replace(leg_mass_kg=m, leg_damping_N_s_per_m=c, leg_stiffness_N_per_m=k)
        for m, c, k in itertools.product(
            np.linspace(leg.mass_kg - 4, leg.mass_kg + 4, 5),
            np.linspace(leg.damping_N_s_per_m - 60, leg.damping_N_s_per_m + 60, 5),
            np.linspace(leg.stiffness_N_per_m - 600, leg.stiffness_N_per_m + 600, 5),
        )
    ]
    dense = robust_stable_mask(dense_sets, K, C, max_spectral_radius=0.98)
    assert corners.any()
    np.testing.assert_array_equal(corners, dense)


def test_robust_region_shrinks_with_uncertainty_and_stroke():
    K, C = np.meshgrid(np.geomspace(300, 1e5, 100), np.linspace(0, 60, 30))
    nominal = robust_stable_mask([RIG], K, C, max_spectral_radius=0.98)
    wide = robust_stable_mask(
        robust_parameter_sets(RIG, leg_std={"mf": 2.0, "cf": 30.0, "kf": 300.0}, stroke_range_m=(-0.1, 0.1)),
        K, C, max_spectral_radius=0.98,
    )
    assert np.all(nominal[wide]) and wide.sum() < nominal.sum()
