"""How often the cables oppose the patient (seed 001), seeds 0-9, with and without lag compensation.

    python -m bench.opposition_seeds

Runs the CLI contract once per seed and per lag compensation::

    python -m backend.resist.cli simulate --duration 20 --seed N --lag-compensation {none,predict} --json

(the paper's parameters, Tables 2-4, eqs. 41-49; the default 20 s calibration)
and reads from its JSON the headline ``opposition_fraction`` (share of samples
with ``tau_p . tau_cable < 0``), the per-joint shares (hip, knee), the pooled
share and the knee's losses by reason (late estimate, commanded sign, force
limits; see :mod:`backend.resist.opposition`). ``none`` is the paper's law,
which acts on eq. 14's estimate of the previous sample's patient torque;
``predict`` acts on its one-step linear prediction
(:mod:`backend.resist.controller`).

Prints a table and writes ``bench/results/opposition_seeds.json``. Exit status
1 if a run fails or the compensated knee share is not higher for every seed.
The numbers are simulation results, not timings: they do not depend on the
machine's load.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
ROOT = RESULTS.parent.parent
SEEDS = tuple(range(10))
COMPENSATIONS = ("none", "predict")
DURATION_S = 20.0


def _argv(seed: int, compensation: str) -> list[str]:
    return ["-m", "backend.resist.cli", "simulate", "--duration", f"{DURATION_S:g}", "--seed", str(seed),
            "--lag-compensation", compensation, "--json"]


def _run(seed: int, compensation: str) -> dict:
    """One CLI run; the fields of its JSON this benchmark reports."""
    done = subprocess.run([sys.executable, *_argv(seed, compensation)], cwd=ROOT, capture_output=True, text=True,
                          check=False, env={**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"})
    if done.returncode != 0:
        raise RuntimeError(f"seed {seed}, {compensation}: exit {done.returncode}: {done.stderr.strip()}")
    m = json.loads(done.stdout)
    hip, knee = m["opposition_fraction_per_joint"]
    losses = m["opposition_losses_per_joint"]
    return {
        "opposition_fraction": m["opposition_fraction"],
        "hip": hip,
        "knee": knee,
        "opposition_fraction_pooled": m["opposition_fraction_pooled"],
        "knee_losses": {reason: losses[reason][1] for reason in ("late_estimate", "commanded_sign", "force_limits")},
        "rms_tau_patient_law_error_Nm": m["rms_tau_patient_law_error_Nm"],
        "max_force_step_N": m["max_force_step_N"],
        "samples": m["samples"],
    }


def _span(values) -> dict:
    values = list(values)
    return {"min": min(values), "max": max(values), "mean": sum(values) / len(values)}


def main() -> int:
    jobs = [(seed, comp) for seed in SEEDS for comp in COMPENSATIONS]
    with ThreadPoolExecutor(max_workers=max(1, os.cpu_count() or 1)) as pool:
        results = dict(zip(jobs, pool.map(lambda job: _run(*job), jobs)))
    rows = [{"seed": seed, **{comp: results[(seed, comp)] for comp in COMPENSATIONS}} for seed in SEEDS]
    summary = {
        comp: {key: _span(r[comp][key] for r in rows) for key in ("opposition_fraction", "hip", "knee", "opposition_fraction_pooled")}
        for comp in COMPENSATIONS
    }
    knee_gain = [r["predict"]["knee"] - r["none"]["knee"] for r in rows]
    summary["knee_gain_predict_minus_none"] = _span(knee_gain)
    summary["seeds_with_higher_knee_share_when_predicting"] = sum(g > 0 for g in knee_gain)
    result = {
        "benchmark": "opposition_seeds",
        "what": "share of control samples in which the cables oppose the patient (seed 001), active-resistive, "
                "paper's parameters, 20 s after a 20 s calibration",
        "command": "python " + " ".join(_argv(0, "{none,predict}")).replace("--seed 0", "--seed N"),
        "definitions": {
            "opposition_fraction": "headline: share of samples with tau_p . tau_cable < 0",
            "hip, knee": "share of samples with sign(tau_p) * sign(tau_cable) < 0 at the joint",
            "opposition_fraction_pooled": "the per-joint reading, both joints' (sample, joint) pairs pooled",
            "knee_losses": "knee samples not opposed, by reason (backend.resist.opposition)",
            "none": "the paper's law: the torque term acts on eq. 14's tau_p_hat(k), the patient torque of sample k-1",
            "predict": "the torque term acts on tau_p_hat(k) + (tau_p_hat(k) - tau_p_hat(k-1))",
        },
        "seeds": rows,
        "summary": summary,
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "opposition_seeds.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")

    def pct(v: float) -> str:
        return f"{100 * v:6.2f}"

    print("seed | torque vector %   | hip %             | knee %            | knee losses late/cmd/limits")
    print("     | none    predict   | none    predict   | none    predict   | none        predict")
    for r in rows:
        a, b = r["none"], r["predict"]
        la, lb = ("/".join(str(v) for v in x["knee_losses"].values()) for x in (a, b))
        print(f"{r['seed']:4d} | {pct(a['opposition_fraction'])}  {pct(b['opposition_fraction'])}    | "
              f"{pct(a['hip'])}  {pct(b['hip'])}    | {pct(a['knee'])}  {pct(b['knee'])}    | {la:<11} {lb}")
    for comp in COMPENSATIONS:
        s = summary[comp]
        print(f"{comp:>7}: torque vector {pct(s['opposition_fraction']['min'])}..{pct(s['opposition_fraction']['max'])} %, "
              f"hip {pct(s['hip']['min'])}..{pct(s['hip']['max'])} %, knee {pct(s['knee']['min'])}..{pct(s['knee']['max'])} % "
              f"(mean {pct(s['knee']['mean'])} %), pooled {pct(s['opposition_fraction_pooled']['min'])}.."
              f"{pct(s['opposition_fraction_pooled']['max'])} %")
    n_higher = summary["seeds_with_higher_knee_share_when_predicting"]
    print(f"knee share higher with predict in {n_higher} of {len(SEEDS)} seeds "
          f"({100 * summary['knee_gain_predict_minus_none']['min']:+.2f} .. "
          f"{100 * summary['knee_gain_predict_minus_none']['max']:+.2f} points)")
    print("wrote", (RESULTS / "opposition_seeds.json").relative_to(ROOT).as_posix())
    return 0 if n_higher == len(SEEDS) else 1


if __name__ == "__main__":
    raise SystemExit(main())
