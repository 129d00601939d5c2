"""Per-patient fuzzy OFAC design time, against a per-point scipy.optimize search, in one run.

    python -m bench.assist_design

Times :func:`backend.assist.design.design` (single-band OFAC, three band
rules, the IAS baseline, the schedule and its check on 4001 frequencies) for
Table 2 of seed 000 and a spread of other patients. The baseline is the way
the paper did it (MATLAB ``fmincon`` with "suitable initial guesses"):
``scipy.optimize.minimize(method="SLSQP")`` per band from several starting
points, with the objective (eq. 37) and the constraints (eq. 36, one per
frequency point) evaluated point by point in Python, on the same bands with
the same constraint ranges. Both results' assistance ratios are reported:
the baseline is only as good as its starting points.

Writes ``bench/results/assist_design.json``. Target: under 1 s per patient.
"""

from __future__ import annotations

import cmath
import json
import math
import statistics
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from backend.assist.admittance import TABLE2_PARAMS, OneDofParams, assistance_ratio, phase_lag_ratio, pointwise_assistance
from backend.assist.controller import knee_design_params
from backend.assist.design import design

RESULTS = Path(__file__).resolve().parent / "results"
W_F, DELTA = 10.0, 0.3
TARGET_S = 1.0
REPEATS = 3
N_POINTS = 41  # frequency points per band in the baseline (objective and constraints)
STARTS = ((1.0, 0.0), (1.002, 0.001), (0.999, 0.001), (1.004, 0.0005))


def patients() -> list[tuple[str, OneDofParams]]:
    rng = np.random.default_rng(6)
    out = [("table2", TABLE2_PARAMS), ("knee_table1", knee_design_params())]
    for i in range(6):
        f = rng.uniform(0.5, 2.0, 5)
        out.append((f"spread{i}", OneDofParams(3.38 * f[0], 3.5 * f[1], 54.7 * f[2], 1905 * f[3], 9.47 * f[4])))
    return out


def _baseline_band(p: OneDofParams, lo: float, hi: float, c_lo: float, c_hi: float):
    """SLSQP per band, point-by-point Python evaluation (the fmincon way)."""
    mu, bu, ku, ks, bs = p.M_h_kg_m2, p.B_h_N_m_s_per_rad, p.K_h_N_m_per_rad, p.K_s_N_m_per_rad, p.B_s_N_m_s_per_rad
    w_obj = [lo + (hi - lo) * i / (N_POINTS - 1) for i in range(N_POINTS)]
    w_con = [c_lo + (c_hi - c_lo) * i / (N_POINTS - 1) for i in range(N_POINTS)]

    def impedance(a, b, w):
        return complex(ku - ks * (a - 1) - (mu - b * bs) * w * w, (bu - b * ks - (a - 1) * bs) * w)

    def du(w):
        return complex(ku - mu * w * w, bu * w)

    def objective(g):
        a, b = g
        vals = [abs(du(w)) / max(abs(impedance(a, b, w)), 1e-12) - 1.0 for w in w_obj]
        return -sum((vals[i] + vals[i + 1]) / 2 for i in range(len(vals) - 1)) / (len(vals) - 1)

    def constraints(g):
        a, b = g
        out = []
        for w in w_con:
            za, zu = impedance(a, b, w), du(w)
            out.append(abs(zu) - abs(za))  # PA >= 0
            if w > 0:
                lag_u, lag_a = cmath.phase(zu), cmath.phase(za)
                out.append(DELTA * abs(lag_u) - abs(lag_a - lag_u))
        out += [mu - b * bs, bu - b * ks - (a - 1) * bs, ku - ks * (a - 1)]
        return np.array(out)

    best = None
    for a0, b0 in STARTS:
        r = minimize(objective, (a0, b0), method="SLSQP", constraints=[{"type": "ineq", "fun": constraints}],
                     options={"maxiter": 200, "ftol": 1e-12})
        if r.success and constraints(r.x).min() >= -1e-9 and (best is None or r.fun < best.fun):
            best = r
    return best


def baseline_design(p: OneDofParams, bands, supports):
    out = []
    for (lo, hi), (c_lo, c_hi) in zip(bands, supports):
        r = _baseline_band(p, lo, hi, c_lo, c_hi)
        out.append(None if r is None else (float(r.x[0]), float(r.x[1])))
    return out


def main() -> int:
    design(TABLE2_PARAMS, W_F, DELTA)  # warm-up: imports, caches
    rows = []
    for name, p in patients():
        times = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            r = design(p, W_F, DELTA)
            times.append(time.perf_counter() - t0)
        bands = [(b.w_lo_rad_s, b.w_hi_rad_s) for b in r.bands] + [(0.0, W_F)]
        supports = [b.constraint_range_rad_s for b in r.bands] + [(0.0, W_F)]
        t0 = time.perf_counter()
        base = baseline_design(p, bands, supports)
        base_s = time.perf_counter() - t0
        own_a = [b.assistance_ratio for b in r.bands] + [r.ofac.assistance_ratio]
        base_a = [float(assistance_ratio(p, lo, hi, *g, n=161)) if g else None for (lo, hi), g in zip(bands, base)]
        # The baseline only sees its 41 points: check its gains between them too.
        base_ok, base_excess = [], []
        for (c_lo, c_hi), g in zip(supports, base):
            if g is None:
                base_ok.append(False)
                base_excess.append(None)
                continue
            w = np.linspace(c_lo, c_hi, 4001)
            pa_min, ph_max = float(pointwise_assistance(p, w, *g).min()), float(phase_lag_ratio(p, w, *g).max())
            base_ok.append(bool(pa_min >= -1e-9 and ph_max <= DELTA + 1e-9))
            base_excess.append({"min_PA": pa_min, "max_phase_ratio_minus_delta": ph_max - DELTA})
        rows.append({
            "patient": name,
            "params": p.as_dict(),
            "n_bands": len(r.bands),
            "design_best_s": round(min(times), 4),
            "design_median_s": round(statistics.median(times), 4),
            "baseline_s": round(base_s, 3),
            "ratio_baseline_over_design": round(base_s / statistics.median(times), 1),
            "assistance_ratio_per_band": {"design": [round(a, 5) for a in own_a],
                                          "baseline": [None if a is None else round(a, 5) for a in base_a]},
            "baseline_failed_bands": sum(g is None for g in base),
            "baseline_feasible_on_4001_points": base_ok,
            "baseline_constraints_on_4001_points": base_excess,
            "fuzzy_ofac": round(r.assistance_ratio_fuzzy, 5),
            "ofac": round(r.assistance_ratio_ofac, 5),
        })
    worst = max(r["design_median_s"] for r in rows)
    med = statistics.median(r["design_median_s"] for r in rows)
    base_med = statistics.median(r["baseline_s"] for r in rows)
    better = sum(
        1 for r in rows
        for a, b, ok in zip(r["assistance_ratio_per_band"]["design"], r["assistance_ratio_per_band"]["baseline"], r["baseline_feasible_on_4001_points"])
        if b is None or not ok or a >= b - 1e-6
    )
    infeasible = sum(not ok for r in rows for ok in r["baseline_feasible_on_4001_points"])
    total = sum(len(r["assistance_ratio_per_band"]["design"]) for r in rows)
    result = {
        "benchmark": "assist_design",
        "w_f_rad_s": W_F,
        "delta": DELTA,
        "design": {"method": "backend.assist.design.design: convex feasible set, grid + zoom per band, IAS baseline, schedule check"},
        "baseline": {"method": f"scipy.optimize.minimize SLSQP per band from {len(STARTS)} starts, {N_POINTS} points per band, "
                               "point-by-point Python evaluation"},
        "patients": rows,
        "median_design_s": med,
        "worst_design_s": worst,
        "median_baseline_s": base_med,
        "ratio_baseline_over_design_median": round(base_med / med, 1),
        "bands_where_design_at_least_as_good_or_baseline_infeasible": f"{better}/{total}",
        "baseline_bands_infeasible_between_its_points": infeasible,
        "target_s": TARGET_S,
        "meets_target": bool(worst < TARGET_S),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "assist_design.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    for r in rows:
        print(f"{r['patient']:>12}: design {r['design_median_s'] * 1e3:6.0f} ms ({r['n_bands']} bands), "
              f"SLSQP baseline {r['baseline_s'] * 1e3:7.0f} ms, fuzzy A {r['fuzzy_ofac']:.4f} vs OFAC {r['ofac']:.4f}")
    print(f"median design {med * 1e3:.0f} ms, worst {worst * 1e3:.0f} ms (target < {TARGET_S * 1e3:.0f} ms); "
          f"baseline median {base_med * 1e3:.0f} ms ({base_med / med:.1f}x)")
    print(f"design at least as good as the baseline on {better}/{total} bands "
          f"(counting the {infeasible} where the baseline's gains break a constraint between its points)")
    print("meets target:", result["meets_target"])
    print("wrote", (RESULTS / "assist_design.json").relative_to(RESULTS.parent.parent).as_posix())
    return 0 if result["meets_target"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
