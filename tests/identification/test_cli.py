"""``rehab identify simulate`` then ``rehab identify fit``: the CLI contract, and bad input."""

import json
import subprocess
import sys

import pytest

from backend.cli import main as rehab_main
from backend.identification import cli


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("identify")
    assert cli.main(["simulate", "--out-dir", str(out), "--duration", "8", "--seed", "4", "--json"]) == 0
    return out


def test_simulate_then_fit_prints_the_contract(simulated, capsys):
    capsys.readouterr()
    args = ["fit", "--subject", str(simulated / "subject.json"), "--json"]
    for n in "1234":
        args += ["--data", f"{n}={simulated / f'config-{n}.csv'}"]
    assert cli.main(args + ["--foot-model"]) == 0
    payload = json.loads(capsys.readouterr().out)
    truth = json.loads((simulated / "truth.json").read_text())
    assert list(payload["parameters"]) == ["K1", "K2", "K3", "C1", "C2", "C3", "J1", "J2", "J3"]
    for name, p in payload["parameters"].items():
        assert {"value", "std", "identifiable"} <= set(p)
        if name[0] in "KC":
            assert p["identifiable"] and abs(p["value"] / truth[name] - 1) < 0.05
    assert {"mass_kg", "damping_N_s_per_m", "stiffness_N_per_m"} <= set(payload["equivalent"])
    assert {"rms_residual_m", "validation_rms_m"} <= set(payload["fit"])
    assert set(payload["foot_model"]) == {"1", "2", "3", "4"}
    assert set(payload["foot_model"]["2"]["parameters"]) == {"M", "C", "K"}


def test_single_straight_configuration_is_flagged_in_the_text_report(simulated, capsys):
    capsys.readouterr()
    assert cli.main(["fit", "--subject", str(simulated / "subject.json"), "--data", f"3={simulated / 'config-3.csv'}"]) == 0
    out = capsys.readouterr().out
    assert "K1 = " in out and out.count("UNIDENTIFIABLE") >= 4


def test_bad_csv_is_refused_with_exit_2_and_the_row(simulated, tmp_path, capsys):
    lines = (simulated / "config-2.csv").read_text().splitlines()
    lines[41] = "0.040000,1.0,0.5"  # row 41: a 50 cm displacement
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    capsys.readouterr()
    assert cli.main(["fit", "--subject", str(simulated / "subject.json"), "--data", f"2={bad}", "--json"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "row 41" in err and "safe limit" in err
    missing = tmp_path / "missing.csv"
    missing.write_text("t_s,force_N\n0,0\n")
    assert cli.main(["fit", "--subject", str(simulated / "subject.json"), "--data", f"2={missing}"]) == 2
    assert "missing column(s) displacement_m" in capsys.readouterr().err
    for data in (f"9={bad}", "2"):
        assert cli.main(["fit", "--subject", str(simulated / "subject.json"), "--data", data]) == 2
        assert capsys.readouterr().err.startswith("rehab identify: ")
    assert cli.main(["fit", "--subject", str(tmp_path / "none.json"), "--data", f"2={bad}"]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert cli.main(["simulate", "--out-dir", str(tmp_path), "--truth", "K9=1"]) == 2


def test_wired_into_rehab_and_runs_as_a_module(simulated, capsys):
    capsys.readouterr()
    assert rehab_main(["identify", "fit", "--subject", str(simulated / "subject.json"), "--data", f"2={simulated / 'config-2.csv'}", "--linear", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["nonlinear"] is False
    proc = subprocess.run([sys.executable, "-m", "backend.identification.cli", "fit", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "--subject" in proc.stdout
