"""The cable robot's controller step per sample (seed 001), against a 10 ms control period.

    python -m bench.cable_step

Records the measurements of a simulated 20 s active-resistive session
(paper's parameters, seed 0, after calibration), then replays them through a
fresh :class:`backend.resist.controller.CableController` and times every
``step`` (estimation, eqs. 13-18; impedance law, eqs. 21-25; exact cable-force
distribution) with ``time.perf_counter_ns``: p50, p99 and max. Target: p99
under 0.5 ms, i.e. 5 % of the 10 ms period.

Baselines measured in the same run on the same samples, the controller
unchanged but its distribution replaced by

* ``scipy.optimize.minimize(method="SLSQP")`` on min 1/2||f||^2 s.t. B f = tau_d
  and the bounds of eq. 28, warm-started from the previous forces, falling back
  to ``scipy.optimize.lsq_linear`` (bounded least squares) when SLSQP fails
  (the equality cannot be met);
* the paper's 8-step enumeration (:func:`backend.resist.force_distribution.distribute_paper`).

It also runs the issue's 10 000 random distribution cases: the exact solver
against the paper's 8 steps (never worse in cost or residual, exact where
feasible), and the time of each method per case.

Writes ``bench/results/cable_step.json``.
"""

from __future__ import annotations

import gc
import json
import math
import time
from pathlib import Path

import numpy as np
from scipy.optimize import lsq_linear, minimize

from backend.resist.calibration import calibrate
from backend.resist.controller import CableController, ControllerConfig
from backend.resist.force_distribution import (
    ForceDistributor,
    distribute_exact,
    distribute_paper,
    force_bounds,
    is_feasible,
)
from hardware.sim.cable_robot import CableRobotConfig, CableRobotSimulator

RESULTS = Path(__file__).resolve().parent / "results"
PERIOD_S = 0.01
TARGET_P99_S = 0.5e-3
N_SAMPLES = 2000
N_RANDOM_CASES = 10_000


class SlsqpDistributor:
    """The distribution by scipy, with the controller's ``solve`` signature."""

    def __init__(self):
        self.fallbacks = 0
        self._x = None

    def solve(self, B, t0, t1, lo, hi):
        Bm = np.array(B).reshape(2, 4)
        tau = np.array([t0, t1])
        bounds = list(zip(lo, hi))
        x0 = np.clip(self._x if self._x is not None else np.array(lo), lo, hi)
        r = minimize(lambda f: 0.5 * f @ f, x0, jac=lambda f: f, bounds=bounds,
                     constraints=[{"type": "eq", "fun": lambda f: Bm @ f - tau, "jac": lambda f: Bm}],
                     method="SLSQP", options={"ftol": 1e-12, "maxiter": 200})
        f = np.clip(r.x, lo, hi)
        exact = bool(r.success and np.linalg.norm(Bm @ f - tau) < 1e-6)
        if not exact:
            self.fallbacks += 1
            f = np.clip(lsq_linear(Bm, tau, bounds=(np.array(lo), np.array(hi)), method="bvls").x, lo, hi)
        self._x = f
        return [float(v) for v in f], exact, float(np.linalg.norm(Bm @ f - tau))


class PaperDistributor:
    """The paper's 8 steps, with the controller's ``solve`` signature."""

    fallbacks = 0

    def solve(self, B, t0, t1, lo, hi):
        r = distribute_paper(np.array(B).reshape(2, 4), [t0, t1], lo, hi)
        return [float(v) for v in r.forces_N], r.exact, r.residual_Nm


def _record_session(seed: int = 0):
    robot = CableRobotConfig(seed=seed)
    config = ControllerConfig()
    cal = calibrate(CableRobotSimulator(robot), config)
    ref = calibrate(CableRobotSimulator(robot), config, 20.0, motion=None)
    sim = CableRobotSimulator(robot)
    sim.start_patient_effort(ref.tau_d_Nm)
    ctrl = CableController(ControllerConfig(innate_fit=cal.fit))
    measurements = []
    for _ in range(N_SAMPLES):
        m = sim.measure()
        measurements.append(tuple(m))
        sim.apply(ctrl.step(m).forces_N)
        sim.advance(PERIOD_S)
    return cal.fit, measurements


def _time_steps(fit, measurements, distributor=None, limit=None):
    ctrl = CableController(ControllerConfig(innate_fit=fit))
    if distributor is not None:
        ctrl.distributor = distributor
    samples = measurements if limit is None else measurements[:limit]
    times = np.empty(len(samples))
    outputs = []
    gc.collect()
    for k, m in enumerate(samples):
        t0 = time.perf_counter_ns()
        out = ctrl.step(m)
        times[k] = (time.perf_counter_ns() - t0) * 1e-9
        outputs.append(out)
    return times, outputs, ctrl


def _stats(times):
    return {
        "p50_ms": round(float(np.percentile(times, 50)) * 1e3, 4),
        "p99_ms": round(float(np.percentile(times, 99)) * 1e3, 4),
        "max_ms": round(float(times.max()) * 1e3, 4),
        "mean_ms": round(float(times.mean()) * 1e3, 4),
        "samples": int(times.size),
        "p99_share_of_period": round(float(np.percentile(times, 99)) / PERIOD_S, 5),
    }


def _random_cases():
    rng = np.random.default_rng(0)
    out = []
    for _ in range(N_RANDOM_CASES):
        B = rng.normal(size=(2, 4)) * 0.3
        f_prev = rng.uniform(0.1, 100.0, 4)
        lo, hi = force_bounds(f_prev, 0.1, 100.0, 2.0)
        tau = B @ f_prev + rng.normal(size=2) * rng.choice([0.1, 1.0, 3.0])
        out.append((B, tau, lo, hi))
    return out


def _compare_distributions():
    cases = _random_cases()
    distributor = ForceDistributor()
    worse = feasible = exact_where_feasible = better = 0
    worst_feasible_residual = 0.0
    t_exact = t_paper = 0.0
    for B, tau, lo, hi in cases:
        t0 = time.perf_counter()
        e = distribute_exact(B, tau, lo, hi, distributor)
        t1 = time.perf_counter()
        p = distribute_paper(B, tau, lo, hi)
        t2 = time.perf_counter()
        t_exact += t1 - t0
        t_paper += t2 - t1
        if e.residual_Nm > p.residual_Nm + 1e-9 or (p.exact and e.cost > p.cost * (1 + 1e-12) + 1e-9):
            worse += 1
        if p.exact and e.cost < p.cost - 1e-6:
            better += 1
        if is_feasible(B, tau, lo, hi):
            feasible += 1
            exact_where_feasible += e.exact
            worst_feasible_residual = max(worst_feasible_residual, e.residual_Nm)
    n = len(cases)
    return {
        "cases": n,
        "feasible_cases": feasible,
        "exact_where_feasible": exact_where_feasible,
        "max_residual_where_feasible_Nm": worst_feasible_residual,
        "exact_worse_than_paper": worse,
        "exact_cheaper_than_paper_by_1e-6": better,
        "exact_us_per_case": round(t_exact / n * 1e6, 1),
        "paper_8_steps_us_per_case": round(t_paper / n * 1e6, 1),
    }


def main() -> int:
    fit, measurements = _record_session()
    _time_steps(fit, measurements, limit=200)  # warm-up: imports, caches, allocator
    fast, fast_out, fast_ctrl = _time_steps(fit, measurements)
    slsqp, slsqp_out, slsqp_ctrl = _time_steps(fit, measurements, SlsqpDistributor())
    paper, paper_out, _ = _time_steps(fit, measurements, PaperDistributor())
    # Same samples, same law: compare the forces the distributions chose.
    f_fast = np.array([o.forces_N for o in fast_out])
    f_slsqp = np.array([o.forces_N for o in slsqp_out])
    cost_fast = 0.5 * np.sum(f_fast**2, axis=1)
    cost_slsqp = 0.5 * np.sum(f_slsqp**2, axis=1)
    res_fast = np.array([o.residual_Nm for o in fast_out])
    res_slsqp = np.array([o.residual_Nm for o in slsqp_out])
    quality = _compare_distributions()

    fast_stats, slsqp_stats, paper_stats = _stats(fast), _stats(slsqp), _stats(paper)
    result = {
        "benchmark": "cable_step",
        "what": "CableController.step: estimation (eqs. 13-18) + impedance law (eqs. 21-25) + cable-force distribution",
        "session": {"seed": 0, "duration_s": N_SAMPLES * PERIOD_S, "mode": "active-resistive", "period_s": PERIOD_S},
        "controller_step": {"distribution": "exact (ForceDistributor: KKT faces + zonotope projection)", **fast_stats,
                            "exact_samples": int(sum(o.exact for o in fast_out)),
                            "fallbacks_to_enumeration": fast_ctrl.distributor.fallbacks},
        "baseline_slsqp": {"distribution": "scipy.optimize.minimize(method='SLSQP'), lsq_linear(bvls) when infeasible",
                           **slsqp_stats, "lsq_fallbacks": slsqp_ctrl.distributor.fallbacks,
                           "mean_cost_ratio_slsqp_over_exact": round(float(np.mean(cost_slsqp / cost_fast)), 6),
                           "samples_where_slsqp_cost_lower_by_1e-6": int(np.sum(cost_slsqp < cost_fast - 1e-6)),
                           "max_residual_Nm": float(res_slsqp.max()), "max_residual_exact_Nm": float(res_fast.max())},
        "baseline_paper_8_steps": {"distribution": "distribute_paper (the paper's enumeration)", **paper_stats},
        "ratio_p50_slsqp_over_exact": round(slsqp_stats["p50_ms"] / fast_stats["p50_ms"], 1),
        "ratio_p99_slsqp_over_exact": round(slsqp_stats["p99_ms"] / fast_stats["p99_ms"], 1),
        "distribution_10000_random_cases": quality,
        "target_p99_ms": TARGET_P99_S * 1e3,
        "meets_target": bool(np.percentile(fast, 99) < TARGET_P99_S),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "cable_step.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(f"controller step (exact distribution): p50 {fast_stats['p50_ms']:.3f} ms, p99 {fast_stats['p99_ms']:.3f} ms, "
          f"max {fast_stats['max_ms']:.3f} ms of a {PERIOD_S * 1e3:.0f} ms period (target p99 < {TARGET_P99_S * 1e3:.1f} ms)")
    print(f"baseline SLSQP:        p50 {slsqp_stats['p50_ms']:.3f} ms, p99 {slsqp_stats['p99_ms']:.3f} ms "
          f"({result['ratio_p50_slsqp_over_exact']}x / {result['ratio_p99_slsqp_over_exact']}x slower)")
    print(f"baseline paper 8 steps: p50 {paper_stats['p50_ms']:.3f} ms, p99 {paper_stats['p99_ms']:.3f} ms")
    q = quality
    print(f"10 000 random cases: exact worse than the paper in {q['exact_worse_than_paper']}, cheaper in "
          f"{q['exact_cheaper_than_paper_by_1e-6']}; exact in {q['exact_where_feasible']} of {q['feasible_cases']} feasible "
          f"(max residual {q['max_residual_where_feasible_Nm']:.1e} N m); {q['exact_us_per_case']} us vs "
          f"{q['paper_8_steps_us_per_case']} us per case")
    print("meets target:", result["meets_target"])
    print("wrote", (RESULTS / "cable_step.json").relative_to(RESULTS.parent.parent).as_posix())
    return 0 if result["meets_target"] and q["exact_worse_than_paper"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
