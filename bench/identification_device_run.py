"""Seed 003's identification run on the simulated pneumatic rig over Zenoh, timed end to end.

Starts a backend (``rehab serve``: embedded router, SQLite) and a rig process
(``rehab device --kind pneumatic --leg ...``), then for each leg and seed posts
``POST /api/patients/{id}/identifications/device-run`` with four configurations
of ``--duration-s`` each and waits for the pooled fit. It prints, per run:

* the wall time from the request to the stored result, and its ratio to the
  baseline measured in the same run: the excitations' own length (the time the
  rig must move, ``4 x duration``); the issue's target is 100 s for 4 x 20 s;
* K and C's largest error against the simulated truth (target < 5 %) and how
  many of the nine +-2 sigma intervals cover it (target >= 8): value +- 2 std,
  and the fit's own log-scale interval exp(log p +- 2 sigma_log);
* the machine's CPU steal over the run (``/proc/stat``).

    python -m bench.identification_device_run [--duration-s 20] [--seeds 0] [--hogs 0]

The results go to ``bench/results/identification_device_run.json`` (``--out`` to choose).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path

import httpx

from bench.clinic_soak import _free_port, _steal
from bench.session_loop import BENCH_PASSWORD, create_therapist
from hardware.plants.leg3dof import PARAMETER_NAMES, TABLE2_GEOMETRY, TABLE3_NOMINAL

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
#: The perturbed leg: every parameter off Table 3's nominal by 10-20 %.
PERTURBED = {"K1": 240.0, "K2": 85.0, "K3": 30.0, "C1": 34.0, "C2": 24.0, "C3": 8.5, "J1": 0.17, "J2": 0.045, "J3": 0.0055}
LEGS = {"nominal": TABLE3_NOMINAL.as_dict(), "perturbed": PERTURBED}
#: The patient's segments: Table 2's, as the simulated leg's (the rig is told them as a hint anyway).
SUBJECT = asdict(TABLE2_GEOMETRY)


def _wait(client: httpx.Client, path: str, ok, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            r = client.get(path)
            if r.status_code == 200 and ok(r.json()):
                return r.json()
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    raise SystemExit(f"{what} not within {timeout_s:.0f} s")


def run_one(*, leg_name: str, seed: int, duration_s: float, hogs: int, log=print) -> dict:
    """One backend, one rig with ``leg_name``'s leg, one run of four configurations; its figures."""
    truth = LEGS[leg_name]
    site = f"ident{os.getpid()}{seed}{leg_name[0]}"
    http_port, zenoh_port = _free_port(), _free_port()
    endpoint = f"tcp/127.0.0.1:{zenoh_port}"
    data_dir = Path(tempfile.mkdtemp(prefix="rehab-ident-"))
    env = dict(os.environ, REHAB_SITE=site, REHAB_ZENOH_LISTEN=endpoint, REHAB_DATA_DIR=str(data_dir),
               REHAB_VISER_PORT=str(_free_port()))
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": ROOT, "env": env}
    leg = ",".join(f"{k}={v:g}" for k, v in truth.items())
    procs = [subprocess.Popen([sys.executable, "-m", "backend.cli", "serve", "--port", str(http_port)], **quiet),
             subprocess.Popen([sys.executable, "-m", "backend.cli", "device", "--kind", "pneumatic", "--id", "rig-1",
                               "--site", site, "--connect", endpoint, "--seed", str(seed), "--leg", leg], **quiet)]
    hog_procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(hogs)]
    client = httpx.Client(base_url=f"http://127.0.0.1:{http_port}", timeout=120)
    try:
        _wait(client, "/api/health", lambda _: True, 60, "the backend")
        create_therapist(f"sqlite:///{data_dir / 'rehab.db'}")
        client.post("/api/auth/login", json={"username": "bench", "password": BENCH_PASSWORD}).raise_for_status()
        patient = client.post("/api/patients", json={"name": "Ident", "birth_date": "1970-01-01", "sex": "other",
                                                      "height_m": 1.7, "mass_kg": 70})
        patient.raise_for_status()
        pid = patient.json()["id"]
        _wait(client, "/api/devices", lambda ds: any(d["id"] == "rig-1" and d["online"] for d in ds), 60, "the rig")
        steal0 = _steal()
        t0 = time.monotonic()
        r = client.post(f"/api/patients/{pid}/identifications/device-run",
                        json={"device_id": "rig-1", "configurations": [1, 2, 3, 4], "duration_s": duration_s,
                              "seed": seed, "subject": SUBJECT})
        if r.status_code != 202:
            raise SystemExit(f"device run refused: {r.status_code} {r.text}")
        done = _wait(client, f"/api/identifications/{r.json()['id']}", lambda row: row["status"] != "running",
                     4 * duration_s + 600, "the run")
        wall_s = time.monotonic() - t0
        steal1 = _steal()
    finally:
        client.close()
        for p in hog_procs + procs:
            p.terminate()
        for p in hog_procs + procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    if done["status"] != "done":
        raise SystemExit(f"run failed: {done['error']}")
    params = done["parameters"]
    errors = {n: params[n]["value"] / truth[n] - 1.0 for n in PARAMETER_NAMES}
    covered = [n for n in PARAMETER_NAMES if abs(params[n]["value"] - truth[n]) <= 2.0 * params[n]["std"]]
    # The fit's parameters and covariance are log(K, C, J): its own +-2 sigma interval is
    # exp(log p +- 2 sigma_log). value +- 2 std (std = value * sigma_log) is that to first order,
    # short on the far side of a low estimate (for J, sigma_log 0.06-0.12, it differs by ~1 %).
    covered_log = [n for n in PARAMETER_NAMES if abs(math.log(params[n]["value"] / truth[n])) <= 2.0 * params[n]["rel_std"]]
    excitation_s = 4 * duration_s
    out = {
        "leg": leg_name, "seed": seed, "duration_s": duration_s, "hogs": hogs,
        "wall_s": round(wall_s, 2), "excitation_s": excitation_s, "wall_over_excitation": round(wall_s / excitation_s, 3),
        "target_wall_s": 100.0 if duration_s == 20.0 else None,
        "max_kc_error_pct": round(100 * max(abs(errors[n]) for n in PARAMETER_NAMES[:6]), 3),
        "errors_pct": {n: round(100 * e, 3) for n, e in errors.items()},
        "rel_std_pct": {n: round(100 * params[n]["rel_std"], 3) for n in PARAMETER_NAMES},
        "covered_2sigma": len(covered),
        "not_covered": [n for n in PARAMETER_NAMES if n not in covered],
        "covered_2sigma_log": len(covered_log),
        "z_log": {n: round(math.log(params[n]["value"] / truth[n]) / params[n]["rel_std"], 3) for n in PARAMETER_NAMES},
        "quality": done["result"]["device"]["quality"],
        "steal_pct": round(100.0 * (steal1[0] - steal0[0]) / max(1, steal1[1] - steal0[1]), 2),
    }
    log(f"{leg_name:9s} seed {seed}: {wall_s:6.1f} s wall = {out['wall_over_excitation']:.2f} x the {excitation_s:.0f} s "
        f"of excitation; K, C within {out['max_kc_error_pct']:.2f} %; 2 sigma covers {len(covered)}/9 "
        f"({len(covered_log)}/9 in log scale); "
        f"steal {out['steal_pct']:.1f} %")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.identification_device_run", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration-s", type=float, default=20.0, help="each configuration's excitation [20]")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="seeds of the noise and the excitations [0]")
    parser.add_argument("--legs", nargs="+", default=list(LEGS), choices=list(LEGS), help="simulated legs [both]")
    parser.add_argument("--hogs", type=int, default=0, help="CPU-bound processes beside the run [0]")
    parser.add_argument("--out", type=Path, default=RESULTS / "identification_device_run.json")
    args = parser.parse_args(argv)
    runs = [run_one(leg_name=leg, seed=seed, duration_s=args.duration_s, hogs=args.hogs)
            for leg in args.legs for seed in args.seeds]
    result = {"bench": "identification_device_run", "when": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "machine": {"cpus": os.cpu_count(), "python": platform.python_version()}, "runs": runs}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"results: {args.out.relative_to(ROOT) if args.out.is_relative_to(ROOT) else args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
