"""Tests of the seed-002 cylinder statics (hardware/plants/pneumatic_cylinder.py)."""

from __future__ import annotations

import numpy as np
import pytest

from hardware.plants.pneumatic_cylinder import (
    TABLE1_GEOMETRY,
    CylinderGeometry,
    air_masses_kg,
    chamber_pressures_for,
    chamber_pressures_from_air_masses,
    chamber_volumes_m3,
    piston_force_N,
    stiffness_equilibrium_from_air_masses,
    stiffness_equilibrium_m,
    stiffness_from_pressures,
)

G = TABLE1_GEOMETRY
HALF = 0.5 * G.stroke_m


def test_table1_values():
    assert G == CylinderGeometry(
        area_1_m2=1.96e-3,
        area_2_m2=1.76e-3,
        rod_area_m2=2.01e-4,
        ambient_pressure_Pa=0.96e5,
        gas_constant_J_per_kg_K=287.0,
        temperature_K=295.0,
        stroke_m=0.25,
        dead_volume_1_m3=6.5e-6,
        dead_volume_2_m3=5.9e-6,
    )


def test_volumes_reduce_to_dead_volumes_at_the_ends():
    v1, _ = chamber_volumes_m3(-HALF)
    _, v2 = chamber_volumes_m3(HALF)
    assert v1 == pytest.approx(G.dead_volume_1_m3, rel=1e-12)
    assert v2 == pytest.approx(G.dead_volume_2_m3, rel=1e-12)
    v1m, v2m = chamber_volumes_m3(0.0)
    assert v1m == pytest.approx(G.dead_volume_1_m3 + G.area_1_m2 * HALF)
    assert v2m == pytest.approx(G.dead_volume_2_m3 + G.area_2_m2 * HALF)
    with pytest.raises(ValueError):
        chamber_volumes_m3(HALF + 1e-3)


@pytest.mark.parametrize(
    "p1_pa, p2_pa, x_m",
    [(3.3e5, 3.6e5, 0.0), (5.0e5, 2.0e5, 0.08), (1.5e5, 6.5e5, -0.1), (6.9e5, 6.9e5, 0.115)],
)
def test_stiffness_eq7_matches_finite_difference_at_fixed_air_masses(p1_pa, p2_pa, x_m):
    m1, m2 = air_masses_kg(p1_pa, p2_pa, x_m)
    h = 1e-6

    def force(x):
        return float(piston_force_N(*chamber_pressures_from_air_masses(m1, m2, x)))

    k_fd = -(force(x_m + h) - force(x_m - h)) / (2 * h)
    assert float(stiffness_from_pressures(p1_pa, p2_pa, x_m)) == pytest.approx(k_fd, rel=1e-6)


def test_stiffness_rises_towards_the_ends():
    # Same air masses, piston pushed towards each end: one chamber shrinks and
    # eq. 7 grows (the paper's reason for a single boundary near the ends).
    m1, m2 = air_masses_kg(3.3e5, 3.6e5, 0.0)
    ks = []
    for x in (-0.11, 0.0, 0.11):
        p1, p2 = chamber_pressures_from_air_masses(m1, m2, x)
        ks.append(float(stiffness_from_pressures(p1, p2, x)))
    assert ks[0] > ks[1] and ks[2] > ks[1]


def test_stiffness_equilibrium_root_is_inside_the_stroke_and_balances_force():
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = rng.uniform(-0.1, 0.1)
        k = rng.uniform(5e3, 40e3)
        x_target = float(np.clip(x + rng.uniform(-0.03, 0.03), -0.11, 0.11))
        # Air masses of a state whose equilibrium is x_target, seen at x.
        p1e, p2e = chamber_pressures_for(k, x_target)
        m1, m2 = air_masses_kg(p1e, p2e, x_target)
        p1, p2 = chamber_pressures_from_air_masses(m1, m2, x)
        x_e = stiffness_equilibrium_m(float(p1), float(p2), x)
        assert -HALF <= x_e <= HALF
        assert x_e == pytest.approx(x_target, abs=1e-9)
        f_at_xe = float(piston_force_N(*chamber_pressures_from_air_masses(m1, m2, x_e)))
        assert abs(f_at_xe) < 1e-6
        # Force restores towards x_e (k > 0 around it).
        assert float(piston_force_N(*chamber_pressures_from_air_masses(m1, m2, x_e - 1e-3))) > 0
        assert float(piston_force_N(*chamber_pressures_from_air_masses(m1, m2, x_e + 1e-3))) < 0


def test_printed_eq8_holds_when_the_equilibrium_is_mid_stroke():
    # Eq. 8 as printed is the x = 0 case of the full form.
    p1, p2 = chamber_pressures_for(10e3, 0.0)
    v1, v2 = (float(v) for v in chamber_volumes_m3(0.0))
    par = G.ambient_pressure_Pa * G.rod_area_m2
    L = G.stroke_m
    s1, s2 = G.dead_volume_1_m3, G.dead_volume_2_m3
    a1, a2 = G.area_1_m2, G.area_2_m2
    printed = (
        p1 * v1 / par * (L / 2 + s2 / a2)
        - s1 * L / (2 * a1)
        - p2 * v2 / par * (L / 2 + s1 / a1)
        - s2 * L / (2 * a2)
        - (L**2 / 4 + (s1 / a1) * (s2 / a2))
    )
    assert abs(printed) < 1e-12
    m1, m2 = air_masses_kg(p1, p2, 0.0)
    assert stiffness_equilibrium_from_air_masses(float(m1), float(m2)) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("k_N_per_m, x_e_m", [(10e3, 0.0), (33e3, -0.09), (20e3, 0.05), (60e3, 0.11)])
def test_chamber_pressures_for_gives_zero_force_and_requested_stiffness(k_N_per_m, x_e_m):
    p1, p2 = chamber_pressures_for(k_N_per_m, x_e_m)
    assert abs(float(piston_force_N(p1, p2))) < 1e-9
    assert float(stiffness_from_pressures(p1, p2, x_e_m)) == pytest.approx(k_N_per_m, rel=1e-12)
    assert stiffness_equilibrium_m(p1, p2, x_e_m) == pytest.approx(x_e_m, abs=1e-12)


def test_medium_stiffness_needs_plausible_pressures():
    # 10 kN/m at mid-stroke should be reachable with a 6 bar gauge supply.
    p1, p2 = chamber_pressures_for(10e3, 0.0)
    for p in (p1, p2):
        assert G.ambient_pressure_Pa < p < 6.96e5


def test_infeasible_requests_raise():
    with pytest.raises(ValueError):
        chamber_pressures_for(50.0, 0.0)  # below what F_p = 0 allows at P2 > 0
    # Chamber 1 almost empty: the balance would lie beyond the cap-side end.
    with pytest.raises(ValueError):
        stiffness_equilibrium_from_air_masses(1e-7, 1e-3)
    with pytest.raises(ValueError):
        stiffness_equilibrium_from_air_masses(0.0, 1e-3)
