"""check_gains: the verdict, the therapist's reason and the nearest stable setting."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.stability.admittance_loop import closed_loop_poles
from backend.stability.enforcement import check_gains, gain_distance, planned_stroke_range_m
from backend.stability.regions import rig_parameters, robust_parameter_sets, robust_stable_mask
from hardware.profiles import load_rig_profile

PROFILE = load_rig_profile("seed-002")
LEG = {"mass_kg": 18.1, "damping_N_s_per_m": 211.0, "stiffness_N_per_m": 1987.0}
LEG_STD = {"mass_kg": 2.0, "damping_N_s_per_m": 30.0, "stiffness_N_per_m": 300.0}
STROKE = (-0.08, 0.08)


def test_inside_is_ok_with_its_own_gains_as_nearest():
    r = check_gains(rig=PROFILE, leg=LEG, leg_std=LEG_STD, stroke_range_m=STROKE, K_ad=5000.0, C_ad=15.0, M_ad=0.0)
    assert r.ok and r.spectral_radius < 0.98 and r.margin == pytest.approx(1 - r.spectral_radius)
    assert r.nearest_stable == {"K_ad_N_per_m": 5000.0, "C_ad_N_s_per_m": 15.0}
    assert r.n_cases == len(robust_parameter_sets(rig_parameters(PROFILE), leg=LEG, leg_std=LEG_STD, stroke_range_m=STROKE))
    assert "stable with margin" in r.reason


def test_worst_case_is_the_largest_radius_over_the_robust_set():
    r = check_gains(rig="seed-002", leg=LEG, leg_std=LEG_STD, stroke_range_m=STROKE, K_ad=3000.0, C_ad=15.0)
    sets = robust_parameter_sets(rig_parameters(PROFILE), leg=LEG, leg_std=LEG_STD, stroke_range_m=STROKE)
    worst = max(float(np.max(np.abs(closed_loop_poles(p, 3000.0, 15.0)))) for p in sets)
    assert r.spectral_radius == pytest.approx(worst, rel=1e-9)
    # Uncertainty makes it worse than the nominal point.
    assert r.spectral_radius > check_gains(rig="seed-002", K_ad=3000.0, C_ad=15.0).spectral_radius


def test_too_soft_is_rejected_with_a_reason_and_a_nearest_setting_that_passes():
    kw = dict(rig=PROFILE, leg=LEG, leg_std=LEG_STD, stroke_range_m=STROKE, C_ad=15.0, M_ad=0.0)
    r = check_gains(K_ad=500.0, **kw)
    assert not r.ok and r.spectral_radius > 1.0
    assert r.limiting_case["kind"] == "chatter"
    assert "too soft" in r.reason and "Nearest safe setting" in r.reason
    near = r.nearest_stable
    again = check_gains(K_ad=near["K_ad_N_per_m"], **{**kw, "C_ad": near["C_ad_N_s_per_m"]})
    assert again.ok


def test_passive_high_stiffness_is_checked_the_same_way():
    # Passive mode holds the trajectory with a stiff admittance: above boundary 2
    # the inner position loop oscillates (about 4 Hz).
    r = check_gains(rig="seed-002", stroke_range_m=(-0.05, 0.05), K_ad=200e3, C_ad=50.0)
    assert not r.ok and r.limiting_case["kind"] == "oscillation"
    assert 3.0 < r.limiting_case["oscillation_hz"] < 6.0 and "too stiff" in r.reason
    assert r.nearest_stable["K_ad_N_per_m"] < 25e3


def test_too_close_to_the_limit_is_rejected_even_if_stable():
    # Just above boundary 1 (969 N/m at C_ad = 15): stable, but not by 2 %.
    r = check_gains(rig="seed-002", K_ad=975.0, C_ad=15.0)
    assert not r.ok and 0.98 <= r.spectral_radius < 1.0
    assert "too close to the stability limit" in r.reason
    assert check_gains(rig="seed-002", K_ad=975.0, C_ad=15.0, max_spectral_radius=1.0).ok


def test_nearest_stable_is_the_nearest_passing_grid_point_in_the_log_metric():
    kw = dict(rig="seed-002", leg=LEG, leg_std=LEG_STD, stroke_range_m=STROKE)
    r = check_gains(K_ad=60e3, C_ad=15.0, **kw)
    near = r.nearest_stable
    d = gain_distance(60e3, 15.0, near["K_ad_N_per_m"], near["C_ad_N_s_per_m"])
    # No passing point on a fine grid around it is closer by more than one grid step.
    sets = robust_parameter_sets(rig_parameters(PROFILE), leg=LEG, leg_std=LEG_STD, stroke_range_m=STROKE)
    K, C = np.meshgrid(np.geomspace(1e3, 1e5, 300), np.linspace(0.0, 60.0, 121))
    ok = robust_stable_mask(sets, K, C, max_spectral_radius=0.98)
    dist = np.hypot(np.log1p(K) - math.log1p(60e3), np.log1p(C) - math.log1p(15.0))
    assert d <= dist[ok].min() + 0.06


def test_no_setting_meeting_the_margin_says_so():
    # The valve lag alone keeps a pole near 0.88 (1.7 Hz): no gain reaches a radius of 0.5.
    r = check_gains(rig="seed-002", K_ad=5000.0, C_ad=15.0, max_spectral_radius=0.5)
    assert not r.ok and r.nearest_stable is None and "No safe setting" in r.reason


@pytest.mark.parametrize(
    "kw",
    [
        {"K_ad": float("nan"), "C_ad": 15.0},
        {"K_ad": -1.0, "C_ad": 15.0},
        {"K_ad": 0.0, "C_ad": 0.0},
        {"K_ad": 1e3, "C_ad": 15.0, "leg": {"mass_kg": -1.0, "damping_N_s_per_m": 1.0, "stiffness_N_per_m": 1.0}},
        {"K_ad": 1e3, "C_ad": 15.0, "stroke_range_m": (0.0, 0.3)},
        {"K_ad": 1e3, "C_ad": 15.0, "max_spectral_radius": 1.5},
    ],
)
def test_bad_input_raises_value_error(kw):
    with pytest.raises(ValueError):
        check_gains(rig="seed-002", **kw)


def test_planned_stroke_range():
    assert planned_stroke_range_m("hold", 0.05) == (0.0, 0.0)
    assert planned_stroke_range_m("step", 0.03) == (0.0, 0.03)
    with pytest.raises(ValueError):
        planned_stroke_range_m("jump", 0.1)
