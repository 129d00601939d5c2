"""``rehab assist design`` / ``check``: the contract other checks use."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from backend.assist.cli import main
from tests.assist.test_design import eq35_independent
from backend.assist.admittance import TABLE2_PARAMS

TABLE2_ARGS = ["design", "--human", "3.38,3.5,54.7", "--sea", "1905,9.47", "--wf", "10", "--delta", "0.3"]


def test_design_json_contract(capsys):
    assert main(TABLE2_ARGS + ["--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [b["w_lo_rad_s"] for b in d["bands"]][0] == 0.0 and d["bands"][-1]["w_hi_rad_s"] == 10.0
    for b in d["bands"]:
        assert set(b) >= {"w_lo_rad_s", "w_hi_rad_s", "alpha", "beta"}
    assert set(d["ofac"]) == {"alpha", "beta"}
    sched = d["schedule"]
    assert len(sched["w_rad_s"]) >= 200 and sched["w_rad_s"][0] == 0.0 and sched["w_rad_s"][-1] == 10.0
    assert d["assistance_ratio"]["fuzzy_ofac"] >= d["assistance_ratio"]["ofac"] > 0
    pa, ratio, _ = eq35_independent(TABLE2_PARAMS, sched["w_rad_s"], *map(__import__("numpy").asarray, (sched["alpha"], sched["beta"])))
    assert d["worst_pointwise_assistance"] == pytest.approx(pa.min(), abs=1e-9) and pa.min() >= 0
    assert d["worst_phase_ratio"] <= 0.3 + 1e-9


def test_design_text_and_module_entry_point():
    out = subprocess.run([sys.executable, "-m", "backend.assist.cli", *TABLE2_ARGS], capture_output=True, text=True, check=True)
    assert "slow" in out.stdout and "normal" in out.stdout and "fast" in out.stdout and "OFAC (one band)" in out.stdout


@pytest.mark.parametrize("args, message", [
    (["design", "--human", "3.38,3.5", "--sea", "1905,9.47"], "--human expects I_h,B_h,K_h (3 numbers)"),
    (["design", "--human", "3.38,3.5,x", "--sea", "1905,9.47"], "--human expects numbers"),
    (["design", "--human", "3.38,3.5,54.7", "--sea", "0,9.47"], "K_s_N_m_per_rad must be positive"),
    (["design", "--human", "3.38,3.5,54.7", "--sea", "1905,9.47", "--delta", "0.7"], "delta must be in"),
    (["design", "--human", "3.38,3.5,54.7", "--sea", "1905,9.47", "--wf", "-1"], "--wf must be a positive"),
    (["design", "--human", "3.38,3.5,54.7", "--sea", "1905,9.47", "--bands", "5,4"], "--bands: inner edges"),
    (["design", "--human", "3.38,0,54.7", "--sea", "1905,9.47"], "no gains satisfy"),
])
def test_bad_input_exits_2_with_one_line(capsys, args, message):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("rehab assist: error:")


def test_check_rejects_gains_breaking_a_bound(capsys):
    assert main(["check", "--human", "3.38,3.5,54.7", "--sea", "1905,9.47", "--alpha", "1.9995", "--beta", "0.0011", "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["ok"] is False and "stiffness bound" in d["reason"]
    assert main(["check", "--human", "3.38,3.5,54.7", "--sea", "1905,9.47", "--alpha", "1.003", "--beta", "0.0006"]) == 0
    assert capsys.readouterr().out.startswith("OK:")


def test_registered_in_rehab_cli(capsys):
    from backend.cli import DOMAIN_COMMANDS, main as rehab

    assert any(name == "assist" for name, *_ in DOMAIN_COMMANDS)
    assert rehab(["assist", *TABLE2_ARGS, "--json", "--no-ias"]) == 0
    assert "ias" not in json.loads(capsys.readouterr().out)["assistance_ratio"]
