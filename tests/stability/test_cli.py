"""``rehab stability`` (backend.stability.cli): the JSON contract and bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from backend.stability.admittance_loop import spectral_radius_grid
from backend.stability.cli import main
from backend.stability.regions import OVERRIDE_FIELDS, rig_parameters

ROOT = Path(__file__).resolve().parents[2]


def run_json(capsys, *argv: str) -> dict:
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_boundaries_fig11(capsys):
    out = run_json(capsys, "boundaries", "--rig", "seed-002", "--set", "k=10000", "--cad", "15", "--json")
    assert out["cad"] == 15.0
    assert out["kad_boundaries"] == sorted(out["kad_boundaries"])
    b1, b2 = out["kad_boundaries"]
    assert b1 == pytest.approx(969.0, rel=0.01) and b2 == pytest.approx(21265.0, rel=0.01)
    assert out["stable_above_last"] is False
    assert set(out["params"]) == set(OVERRIDE_FIELDS) and out["params"]["k"] == 10000.0


def test_boundaries_fig12_single(capsys):
    out = run_json(capsys, "boundaries", "--rig", "seed-002", "--set", "k=33000", "--cad", "12", "--json")
    assert len(out["kad_boundaries"]) == 1 and out["stable_above_last"] is True
    assert out["kad_range"][1] >= 1e6


def test_boundaries_stiffness_from_pressures_unless_overridden(capsys):
    mid = run_json(capsys, "boundaries", "--cad", "15", "--json")
    off = run_json(capsys, "boundaries", "--cad", "15", "--x", "0.1", "--json")
    assert mid["params"]["k"] == pytest.approx(10000.0, rel=1e-9)
    assert off["params"]["k"] > 1.2 * mid["params"]["k"]
    # k raises boundary 2 (Table 2).
    assert off["kad_boundaries"][-1] > mid["kad_boundaries"][-1]


def test_set_every_parameter_is_used(capsys):
    out = run_json(
        capsys, "boundaries", "--cad", "15", "--json",
        *sum((["--set", f"{n}={v}"] for n, v in
              {"m": 4, "c": 30, "k": 12000, "tau": 0.18, "Kp": 80000, "Kd": 30, "mf": 15, "cf": 200, "kf": 1500,
               "T": 0.016, "Mad": 0.5}.items()), []),
    )
    assert out["params"] == {"m": 4.0, "c": 30.0, "k": 12000.0, "tau": 0.18, "Kp": 80000.0, "Kd": 30.0,
                             "mf": 15.0, "cf": 200.0, "kf": 1500.0, "T": 0.016, "Mad": 0.5}


def test_map_shape_and_values(capsys):
    out = run_json(capsys, "map", "--rig", "seed-002", "--kad", "100:100000:7", "--cad", "0:30:4", "--json")
    assert len(out["kad"]) == 7 and len(out["cad"]) == 4
    rho = np.array(out["spectral_radius"])
    assert rho.shape == (4, 7)  # one row per C_ad
    ref = spectral_radius_grid(rig_parameters("seed-002"), np.array(out["kad"])[None, :], np.array(out["cad"])[:, None])
    np.testing.assert_allclose(rho, ref, rtol=1e-5)
    assert out["kad"][0] == pytest.approx(100.0) and out["kad"][-1] == pytest.approx(1e5)


@pytest.mark.parametrize(
    "argv",
    [
        ["boundaries", "--cad", "15", "--set", "m=-1"],
        ["boundaries", "--cad", "15", "--set", "mf=nan"],
        ["boundaries", "--cad", "15", "--set", "zeta=1"],
        ["boundaries", "--cad", "15", "--set", "k"],
        ["boundaries", "--cad", "nan"],
        ["boundaries", "--cad", "15", "--rig", "../etc"],
        ["map", "--kad", "100:1e5:2000", "--cad", "0:30:1000"],
        ["map", "--kad", "0:1e5:20", "--cad", "0:30:10"],
        ["map", "--kad", "1e5:100:20", "--cad", "0:30:10"],
        ["check", "--kad", "-5", "--cad", "15"],
    ],
)
def test_bad_input_exits_2_with_a_message(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("rehab stability: error:") and len(err) > 30


def test_check_json(capsys):
    out = run_json(capsys, "check", "--kad", "500", "--cad", "15", "--leg", "18.1,211,1987",
                   "--leg-std", "2,30,300", "--stroke=-0.05:0.05", "--json")
    assert out["ok"] is False and out["nearest_stable"]["K_ad_N_per_m"] > 0 and "too soft" in out["reason"]


def test_module_entry_point():
    proc = subprocess.run(
        [sys.executable, "-m", "backend.stability.cli", "boundaries", "--set", "k=10000", "--cad", "15", "--json"],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert len(json.loads(proc.stdout)["kad_boundaries"]) == 2
