"""A 200 x 200 stability map of seed 002, against a per-point python-control loop, in one run.

    python -m bench.stability_map

Times :func:`backend.stability.regions.spectral_radius_map` (Schur-Cohn
bisection, vectorised over the grid) on a 200 x 200 (K_ad, C_ad) grid of the
seed-002 profile, and the textbook way on the same grid: per point, ZOH-sample
the plant with ``control.sample_system``, close eqs. 31-32 with
``control.feedback`` and take ``control.poles``. The python-control loop is
timed on an evenly spread subsample and extrapolated to the grid when the full
grid would take longer than about a minute (the output says so). The batched
eigenvalue map (``spectral_radius_grid``) is timed too, for reference. Both
fast maps are checked against the python-control radii on the subsample.

Writes ``bench/results/stability_map.json``. Targets: map under 50 ms and at
least 1000 times faster than the per-point loop.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import numpy as np

from backend.stability.admittance_loop import spectral_radius_grid
from backend.stability.reference import control_loop_spectral_radius
from backend.stability.regions import rig_parameters, spectral_radius_map

RESULTS = Path(__file__).resolve().parent / "results"
N_K, N_C = 200, 200
K_RANGE_N_PER_M = (100.0, 1e6)
C_RANGE_N_S_PER_M = (0.0, 60.0)
REPEATS = 15
# Above this estimated duration the python-control loop runs on a subsample.
FULL_LOOP_BUDGET_S = 60.0
TARGET_MAP_S = 0.050
TARGET_RATIO = 1000.0


def _times(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def main() -> int:
    rig = rig_parameters("seed-002")
    kad = np.geomspace(*K_RANGE_N_PER_M, N_K)
    # C_ad = 0 and K_ad > 0 is a valid (pure stiffness) admittance.
    cad = np.linspace(*C_RANGE_N_S_PER_M, N_C)
    KK, CC = kad[None, :], cad[:, None]

    spectral_radius_map(rig, KK, CC)  # warm-up: imports, caches, allocator
    fast = _times(lambda: spectral_radius_map(rig, KK, CC), REPEATS)
    rho = spectral_radius_map(rig, KK, CC)
    eig = _times(lambda: spectral_radius_grid(rig, KK, CC), 3)
    rho_eig = spectral_radius_grid(rig, KK, CC)

    # Per-point loop: time a few points to decide between the full grid and a subsample.
    probe = _times(lambda: control_loop_spectral_radius(rig, 5000.0, 15.0), 5)
    per_point_probe = statistics.median(probe)
    n_points = N_K * N_C
    full = per_point_probe * n_points <= FULL_LOOP_BUDGET_S
    if full:
        idx = np.arange(n_points)
    else:
        # Evenly spread over the grid (both axes), about 10 s of work.
        n_sub = int(min(n_points, max(200, 10.0 / per_point_probe)))
        idx = np.unique(np.linspace(0, n_points - 1, n_sub).round().astype(int))
    ki, ci = np.unravel_index(idx, (N_C, N_K))[1], np.unravel_index(idx, (N_C, N_K))[0]
    t0 = time.perf_counter()
    rho_ct = np.array([control_loop_spectral_radius(rig, float(kad[j]), float(cad[i])) for i, j in zip(ci, ki)])
    loop_s = time.perf_counter() - t0
    per_point_s = loop_s / idx.size
    loop_total_s = per_point_s * n_points

    best, median = min(fast), statistics.median(fast)
    result = {
        "benchmark": "stability_map",
        "grid": {"n_K_ad": N_K, "n_C_ad": N_C, "K_ad_N_per_m": list(K_RANGE_N_PER_M), "K_ad_spacing": "log",
                 "C_ad_N_s_per_m": list(C_RANGE_N_S_PER_M), "rig": "seed-002", "M_ad_kg": rig.M_ad_kg},
        "map": {
            "method": "Schur-Cohn bisection (backend.stability.regions.spectral_radius_map, rtol 1e-5)",
            "best_s": round(best, 5),
            "median_s": round(median, 5),
            "repeats": REPEATS,
        },
        "batched_eigenvalues": {
            "method": "numpy.linalg.eigvals on stacked companion matrices (spectral_radius_grid)",
            "best_s": round(min(eig), 4),
        },
        "python_control_loop": {
            "method": "per point: control.sample_system + control.feedback + control.poles",
            "points_timed": int(idx.size),
            "extrapolated": not full,
            "per_point_s": round(per_point_s, 6),
            "full_grid_s": round(loop_total_s, 2),
        },
        "ratio_loop_over_map_best": round(loop_total_s / best, 1),
        "ratio_loop_over_map_median": round(loop_total_s / median, 1),
        "max_abs_error_vs_python_control": {
            "map": float(np.max(np.abs(rho[ci, ki] - rho_ct))),
            "batched_eigenvalues": float(np.max(np.abs(rho_eig[ci, ki] - rho_ct))),
        },
        "max_rel_error_vs_python_control": {
            "map": float(np.max(np.abs(rho[ci, ki] / rho_ct - 1.0))),
            "batched_eigenvalues": float(np.max(np.abs(rho_eig[ci, ki] / rho_ct - 1.0))),
        },
        "targets": {"map_s": TARGET_MAP_S, "ratio": TARGET_RATIO},
        "meets_targets": bool(median < TARGET_MAP_S and loop_total_s / median >= TARGET_RATIO),
        "stable_fraction": float(np.mean(rho < 1.0)),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "stability_map.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    how = "extrapolated from %d timed points" % idx.size if not full else "all points timed"
    print(f"200 x 200 map: best {best * 1e3:.1f} ms, median {median * 1e3:.1f} ms (target < {TARGET_MAP_S * 1e3:.0f} ms)")
    print(f"batched eigenvalues: {min(eig) * 1e3:.0f} ms")
    print(f"python-control per point: {per_point_s * 1e3:.2f} ms -> {loop_total_s:.0f} s for the grid ({how})")
    print(f"ratio: {loop_total_s / median:.0f}x (median), {loop_total_s / best:.0f}x (best); target >= {TARGET_RATIO:.0f}x")
    print(
        f"max |rho_map - rho_control| on the timed points: {result['max_abs_error_vs_python_control']['map']:.1e} "
        f"(relative {result['max_rel_error_vs_python_control']['map']:.1e})"
    )
    print("meets targets:", result["meets_targets"])
    print("wrote", (RESULTS / "stability_map.json").relative_to(RESULTS.parent.parent).as_posix())
    return 0 if result["meets_targets"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
