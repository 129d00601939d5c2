"""One pooled identification of 4 x 20 s at 1 kHz, against a plain Python-loop Kalman predictor, in one run.

    python -m bench.identification_fit

Simulates one 20 s record at 1 kHz in each of the four Table 1 configurations
(nonlinear leg, Table 3 nominal parameters, 1 cm, the paper's noise), then
times :func:`backend.identification.pem.fit_pooled` on them: the whole fit,
nonlinear correction, uncertainty and validation included.

Baseline: the same Kalman predictor (eq. 15, steady-state gain) written as
the textbook per-sample Python loop over numpy vectors.  One fit needs the
predictor on every record for every parameter set of every batched
finite-difference Jacobian; the loop is timed on one Jacobian batch (10
parameter sets x 4 records) and the fast predictor on the same batch, and the
loop-based fit time is extrapolated as (fit time) x (loop batch / fast batch)
for the predictor share (the output says so).  Both predictors are checked
against each other on the batch.

Writes ``bench/results/identification_fit.json``.  Target: the fit in under
10 s on this machine.
"""

from __future__ import annotations

import os

# One BLAS thread: the machine's two cores are shared, and 6 x 6 algebra gains nothing from threads.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import json  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from backend.identification import pem  # noqa: E402
from backend.identification.simulation import simulate_record  # noqa: E402
from backend.identification.subject import TABLE2_SUBJECT  # noqa: E402
from hardware.plants.leg3dof import PARAMETER_NAMES, TABLE3_NOMINAL, discretize_zoh  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
DURATION_S = 20.0
RATE_HZ = 1000.0
REPEATS = 3
TARGET_FIT_S = 10.0


def _python_loop_predictor(Ad, Bd, K, C, u, y):
    """The textbook predictor: one numpy update per sample."""
    x = np.zeros(Ad.shape[0])
    out = np.empty(u.size)
    for k in range(u.size):
        yhat = C @ x
        out[k] = yhat
        x = Ad @ x + Bd * u[k] + K * (y[k] - yhat)
    return out


def _batch(records):
    """One Jacobian batch: 10 parameter sets (base + 9 steps) x the records' estimation parts."""
    family = pem.Leg3DofFamily(TABLE2_SUBJECT, [r.configuration.angles_rad for r in records])
    prepared = pem._prepare(records, 0.2, pem.DEFAULT_FORCE_NOISE_STD_N)
    theta = np.log(TABLE3_NOMINAL.as_vector())
    thetas = np.repeat(theta[None], 10, axis=0)
    thetas[1:] += np.eye(9) * 1e-6
    return family, prepared, thetas


def _fast_batch(family, prepared, thetas):
    return [pem._predict_batch(family, thetas, r, rec, rec.n_est, shared_gain=True) for r, rec in enumerate(prepared)]


def _loop_batch(family, prepared, thetas):
    out = []
    for r, rec in enumerate(prepared):
        A, B = family.continuous(thetas, r)
        Ad, Bd = discretize_zoh(A, B, rec.period_s)
        C = family.output_row(r)
        K = pem._kalman_gain(Ad[0], Bd[0], C, rec.force_var, rec.noise_var)
        u, y = rec.u[: rec.n_est], rec.y[: rec.n_est]
        out.append(np.stack([_python_loop_predictor(Ad[p], Bd[p, :, 0], K, C, u, y) for p in range(thetas.shape[0])]))
    return out


def main() -> int:
    records = [simulate_record(TABLE3_NOMINAL, c, duration_s=DURATION_S, sample_rate_hz=RATE_HZ, seed=int(c)) for c in "1234"]
    pem.fit_pooled(records[:1], TABLE2_SUBJECT, nonlinear=False)  # warm-up: imports, caches
    fit_times, result = [], None
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        result = pem.fit_pooled(records, TABLE2_SUBJECT)
        fit_times.append(time.perf_counter() - t0)
    family, prepared, thetas = _batch(records)
    fast = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fast_out = _fast_batch(family, prepared, thetas)
        fast.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    loop_out = _loop_batch(family, prepared, thetas)
    loop_s = time.perf_counter() - t0
    max_diff = max(float(np.max(np.abs(a - b))) for a, b in zip(fast_out, loop_out))
    fast_s = statistics.median(fast)
    fit_s = statistics.median(fit_times)
    # Predictor batches in one fit: the residual function is the batch's base row, the Jacobian the batch.
    n_batches = result.iterations
    predictor_share_s = min(fit_s, n_batches * fast_s)
    loop_fit_s = fit_s - predictor_share_s + n_batches * loop_s
    truth = TABLE3_NOMINAL.as_dict()
    payload = {
        "benchmark": "identification_fit",
        "records": {"n": len(records), "duration_s": DURATION_S, "rate_hz": RATE_HZ, "configurations": [r.configuration.label for r in records]},
        "fit": {
            "method": "backend.identification.pem.fit_pooled (Kalman-predictor PEM, nonlinear defect correction, uncertainty, validation)",
            "median_s": round(fit_s, 3),
            "best_s": round(min(fit_times), 3),
            "repeats": REPEATS,
            "function_evaluations": n_batches,
        },
        "predictor_batch": {
            "what": "10 parameter sets x 4 records x 16000 samples (one finite-difference Jacobian)",
            "fast_s": round(fast_s, 4),
            "python_loop_s": round(loop_s, 3),
            "ratio": round(loop_s / fast_s, 1),
            "max_abs_difference_m": max_diff,
        },
        "python_loop_fit_s_extrapolated": round(loop_fit_s, 1),
        "ratio_fit": round(loop_fit_s / fit_s, 1),
        "errors_percent": {n: round(100 * (p.value / truth[n] - 1), 2) for n, p in result.parameters.items()},
        "rel_std_percent": {n: round(100 * p.rel_std, 2) for n, p in result.parameters.items()},
        "covered_2sigma": {n: result.parameters[n].covers(truth[n]) for n in PARAMETER_NAMES},
        "target_fit_s": TARGET_FIT_S,
        "meets_target": bool(fit_s < TARGET_FIT_S and max_diff < 1e-9),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "identification_fit.json").write_text(json.dumps(payload, indent=2) + "\n", encoding="utf-8")
    print(f"pooled fit of 4 x {DURATION_S:g} s at {RATE_HZ:g} Hz: median {fit_s:.2f} s, best {min(fit_times):.2f} s (target < {TARGET_FIT_S:g} s), {n_batches} evaluations")
    print(f"predictor batch (10 x 4 x 16000): fast {fast_s * 1e3:.1f} ms, Python loop {loop_s:.2f} s -> {loop_s / fast_s:.0f}x; max |difference| {max_diff:.1e} m")
    print(f"fit with the Python-loop predictor (extrapolated): {loop_fit_s:.0f} s -> {loop_fit_s / fit_s:.0f}x")
    print("K, C errors %:", {n: v for n, v in payload["errors_percent"].items() if n[0] in "KC"})
    print("meets target:", payload["meets_target"])
    print("wrote", (RESULTS / "identification_fit.json").relative_to(RESULTS.parent.parent).as_posix())
    return 0 if payload["meets_target"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
