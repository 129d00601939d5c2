"""Design of OFAC and fuzzy OFAC (seed 000, eqs. 33-38; Fig. 9-11; digest 000.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.assist.admittance import TABLE2_PARAMS, OneDofParams, InvalidParameters, assistance_ratio
from backend.assist.controller import knee_design_params
from backend.assist.design import InfeasibleBand, band_optimum, design, frequency_bands

DELTA = 0.3
W_F = 10.0


def eq35_independent(p: OneDofParams, w, alpha, beta):
    """PA, relative phase change and the Routh-Hurwitz coefficients, written out again from eqs. 33 and 35."""
    s = 1j * np.asarray(w, dtype=float)
    m_a = p.M_h_kg_m2 - beta * p.B_s_N_m_s_per_rad
    b_a = p.B_h_N_m_s_per_rad - beta * p.K_s_N_m_per_rad - (alpha - 1) * p.B_s_N_m_s_per_rad
    k_a = p.K_h_N_m_per_rad - p.K_s_N_m_per_rad * (alpha - 1)
    y_u = 1.0 / (p.M_h_kg_m2 * s**2 + p.B_h_N_m_s_per_rad * s + p.K_h_N_m_per_rad)
    y_a = 1.0 / (m_a * s**2 + b_a * s + k_a)
    pa = (np.abs(y_a) - np.abs(y_u)) / np.abs(y_u)
    # Phases of stable second-order admittances lie in (-pi, 0]: no unwrapping needed.
    ang_u, ang_a = np.angle(y_u), np.angle(y_a)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.abs((ang_a - ang_u) / ang_u)
    return pa, ratio, (m_a, b_a, k_a)


def assert_schedule_meets_constraints(p: OneDofParams, r, delta=DELTA):
    w, a, b = r.schedule_w_rad_s, r.schedule_alpha, r.schedule_beta
    assert w.size >= 200 and w[0] == 0.0 and w[-1] == pytest.approx(r.w_f_rad_s)
    pa, ratio, (m_a, b_a, k_a) = eq35_independent(p, w, a, b)
    assert pa.min() >= -1e-9, f"PA < 0 at {w[np.argmin(pa)]} rad/s"
    assert np.nanmax(ratio[w > 0]) <= delta + 1e-9
    assert (m_a > 0).all() and (b_a > 0).all() and (k_a > 0).all()
    # Both stability bounds of eq. 36 as printed.
    assert (a < 1 + p.K_h_N_m_per_rad / p.K_s_N_m_per_rad).all()
    bmax = np.minimum((p.B_h_N_m_s_per_rad - p.B_s_N_m_s_per_rad * (a - 1)) / p.K_s_N_m_per_rad, p.M_h_kg_m2 / p.B_s_N_m_s_per_rad)
    assert (b < bmax).all()
    # And between the schedule's samples, on a dense grid.
    wd = np.linspace(0, r.w_f_rad_s, 5001)
    ad, bd = r.schedule.evaluate(wd)
    pad, rd, _ = eq35_independent(p, wd, ad, bd)
    assert pad.min() >= -1e-9 and np.nanmax(rd[wd > 0]) <= delta + 1e-6


@pytest.fixture(scope="module")
def table2():
    return design(TABLE2_PARAMS, W_F, DELTA)


def test_table2_schedule_meets_every_constraint(table2):
    assert_schedule_meets_constraints(TABLE2_PARAMS, table2)
    assert table2.worst_pointwise_assistance >= 0 and table2.worst_phase_ratio <= DELTA + 1e-9


def _patients():
    rng = np.random.default_rng(6)
    out = [knee_design_params()]  # the nonlinear model's own knee (Table 1 linearised)
    for _ in range(4):
        f = rng.uniform(0.5, 2.0, 5)
        out.append(OneDofParams(3.38 * f[0], 3.5 * f[1], 54.7 * f[2], 1905 * f[3], 9.47 * f[4]))
    return out


@pytest.mark.parametrize("patient", _patients(), ids=lambda p: f"M{p.M_h_kg_m2:.3g}-K{p.K_h_N_m_per_rad:.3g}")
def test_other_patients_schedule_meets_every_constraint(patient):
    r = design(patient, W_F, DELTA, exo=None)
    assert_schedule_meets_constraints(patient, r)
    assert r.assistance_ratio_fuzzy >= r.assistance_ratio_ofac - 1e-9


def test_band_edges_from_table2_match_the_paper():
    # Paper: slow [0, 3.73], normal [3.73, 3.98], fast [3.98, 10] rad/s.
    e = frequency_bands(TABLE2_PARAMS, W_F)
    assert e[1] == pytest.approx(3.73, abs=0.01) and e[2] == pytest.approx(3.98, abs=0.015)


def test_band_optima_near_the_papers_rules(table2):
    slow, normal, fast = table2.bands
    # Paper's rules: (1.0031, 0.0011), (1.0020, 0.0013), ("1.9995" read 0.9995, 0.0011).
    assert slow.alpha == pytest.approx(1.0031, abs=3e-4)
    assert normal.alpha == pytest.approx(1.0020, abs=6e-4)
    assert fast.alpha == pytest.approx(0.9995, abs=4e-4) and fast.alpha < 1.0
    for band, beta in ((slow, 0.0011), (normal, 0.0013), (fast, 0.0011)):
        assert band.beta == pytest.approx(beta, abs=5e-4)
    # The printed 1.9995 is outside the stiffness bound: the design can never give it.
    assert 1.9995 > 1 + TABLE2_PARAMS.K_h_N_m_per_rad / TABLE2_PARAMS.K_s_N_m_per_rad
    assert slow.alpha > normal.alpha > 1.0 > fast.alpha  # stiffness reduced below resonance, raised above


def test_fuzzy_assists_at_least_as_much_as_single_band_ofac(table2):
    # Fig. 11: fuzzy OFAC > OFAC > IAS.
    assert table2.assistance_ratio_fuzzy > table2.assistance_ratio_ofac > table2.ias.assistance_ratio > 0
    # And point by point on each band: the rule beats the OFAC gains there.
    for b in table2.bands:
        ofac_on_band = float(assistance_ratio(TABLE2_PARAMS, b.w_lo_rad_s, b.w_hi_rad_s, table2.ofac.alpha, table2.ofac.beta))
        assert b.assistance_ratio >= ofac_on_band


def _grid_best(p, lo, hi, delta, a, b):
    w = np.linspace(lo, hi, 401)
    best = (-np.inf, None, None)
    for j in range(0, a.shape[0], 50):  # chunks of alpha rows
        aa = a[j:j + 50]
        pa, ratio, (m, bb, k) = eq35_independent(p, w[None, None, :], aa[..., None], b[..., None])
        ratio = np.where(w[None, None, :] == 0, 0.0, ratio)
        ok = (pa.min(-1) >= 0) & (np.nanmax(ratio, -1) <= delta) & (m[..., 0] > 0) & (bb[..., 0] > 0) & (k[..., 0] > 0)
        obj = np.where(ok, np.trapezoid(pa, w, axis=-1) / (hi - lo), -np.inf)
        i = np.unravel_index(np.argmax(obj), obj.shape)
        if obj[i] > best[0]:
            best = (float(obj[i]), float(aa[i[0], 0]), float(b[0, i[1]]))
    return best


def _brute_force(p, lo, hi, delta, n=161):
    """Best gains by exhaustive search: a plain grid, then a finer plain grid around its best point;
    every constraint evaluated independently (eqs. 33, 35) on 401 frequencies."""
    a = np.linspace(0.998, 1 + p.K_h_N_m_per_rad / p.K_s_N_m_per_rad, n)
    b = np.linspace(0.0, 0.0025, n)
    _, a0, b0 = _grid_best(p, lo, hi, delta, a[:, None], b[None, :])
    da, db = 3 * (a[1] - a[0]), 3 * (b[1] - b[0])
    return _grid_best(p, lo, hi, delta, np.linspace(a0 - da, a0 + da, n)[:, None], np.linspace(b0 - db, b0 + db, n)[None, :])


@pytest.mark.parametrize("band", [(0.0, 3.73), (3.73, 3.98), (3.98, 10.0), (0.0, 10.0)])
def test_gains_are_optimal_not_merely_feasible(band):
    lo, hi = band
    g = band_optimum(TABLE2_PARAMS, lo, hi, DELTA)
    brute, a_b, b_b = _brute_force(TABLE2_PARAMS, lo, hi, DELTA)
    own = float(assistance_ratio(TABLE2_PARAMS, lo, hi, g.alpha, g.beta, n=401))
    # At least as good as the exhaustive search's best, and the same point.
    assert own >= brute - 1e-6 * max(1.0, abs(brute))
    assert own <= brute * 1.01 + 1e-6
    assert g.alpha == pytest.approx(a_b, abs=5e-5) and g.beta == pytest.approx(b_b, abs=2e-5)


def test_undamped_limb_has_no_feasible_gains():
    p = OneDofParams(3.38, 0.0, 54.7, 1905.0, 9.47)
    with pytest.raises(InfeasibleBand, match=r"band \[0, 3\.73\] rad/s: no gains satisfy .*no damping"):
        band_optimum(p, 0.0, 3.73, DELTA)


@pytest.mark.parametrize("kw, match", [
    ({"delta": -0.1}, "delta must be in"),
    ({"delta": 0.6}, "delta must be in"),
    ({"w_lo_rad_s": 4.0, "w_hi_rad_s": 3.0}, "band must satisfy"),
])
def test_bad_band_input_is_named(kw, match):
    args = {"w_lo_rad_s": 0.0, "w_hi_rad_s": 3.0, "delta": 0.3} | kw
    with pytest.raises(ValueError, match=match):
        band_optimum(TABLE2_PARAMS, args["w_lo_rad_s"], args["w_hi_rad_s"], args["delta"])


def test_bad_parameters_are_named():
    with pytest.raises(InvalidParameters, match="K_s_N_m_per_rad must be positive"):
        OneDofParams(3.38, 3.5, 54.7, 0.0, 9.47)
    with pytest.raises(InvalidParameters, match="M_h_kg_m2 must be a finite number"):
        OneDofParams(math.nan, 3.5, 54.7, 1905.0, 9.47)
    with pytest.raises(ValueError, match="strictly increasing"):
        design(TABLE2_PARAMS, 10.0, 0.3, edges_rad_s=(0.0, 5.0, 4.0, 10.0))


def test_design_is_fast_enough_per_patient(table2):
    # The bench measures it properly; here only a loose guard (shared CPU).
    assert table2.design_time_s < 5.0


def test_to_json_contract(table2):
    import json

    d = json.loads(table2.to_json())
    assert set(d) >= {"bands", "ofac", "schedule", "assistance_ratio", "worst_pointwise_assistance", "worst_phase_ratio"}
    assert set(d["bands"][0]) >= {"w_lo_rad_s", "w_hi_rad_s", "alpha", "beta"}
    assert set(d["assistance_ratio"]) >= {"ofac", "fuzzy_ofac"}
    assert len(d["schedule"]["w_rad_s"]) == len(d["schedule"]["alpha"]) == len(d["schedule"]["beta"]) >= 200
