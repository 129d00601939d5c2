"""``rehab resist simulate``: the CLI contract (JSON keys, trace columns, exit status 2 on bad input)."""

import csv
import json

import pytest

from backend.resist.cli import main

CONTRACT_COLUMNS = ["t_s", "tau_patient_hip_Nm", "tau_patient_knee_Nm", "tau_cable_hip_Nm", "tau_cable_knee_Nm",
                    "f1_N", "f2_N", "f3_N", "f4_N", "theta_hip_rad", "theta_knee_rad"]


def test_json_and_trace(tmp_path, capsys):
    trace = tmp_path / "run.csv"
    code = main(["simulate", "--duration", "2", "--seed", "3", "--calibration-duration", "4", "--set", "F_max=90",
                 "--trace", str(trace), "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("opposition_fraction", "opposition_fraction_pooled", "max_force_N", "min_force_N", "max_force_step_N"):
        assert isinstance(out[key], float)
    assert out["lag_compensation"] == "none" and len(out["opposition_fraction_per_joint"]) == 2
    # The pooled share is the mean of the per-joint shares; the headline is the torque-vector reading.
    assert out["opposition_fraction_pooled"] == pytest.approx(sum(out["opposition_fraction_per_joint"]) / 2)
    assert len(out["rms_tracking_error_rad"]) == 2
    # Every (sample, joint) pair that is not opposed has one reason.
    losses = out["opposition_losses_per_joint"]
    assert sorted(losses) == ["commanded_sign", "force_limits", "late_estimate"]
    assert sum(sum(v) for v in losses.values()) == round(2 * out["samples"] * (1 - out["opposition_fraction_pooled"]))
    assert out["max_force_N"] <= 90.0 and out["min_force_N"] >= 0.1 and out["max_force_step_N"] <= 2.0
    with trace.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == CONTRACT_COLUMNS
    assert len(rows) == 1 + 200  # one row per control sample
    assert float(rows[1][0]) == 0.0 and float(rows[-1][0]) == pytest.approx(1.99)
    assert max(float(v) for r in rows[1:] for v in r[5:9]) == pytest.approx(out["max_force_N"])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--set", "F_min=5", "--set", "F_max=1"], "F_min = 5 N is above F_max = 1 N"),
        (["--set", "d3=0", "--set", "d4=0", "--set", "w3=0", "--set", "w4=0"], "singular cable geometry"),
        (["--set", "alpha=2"], "alpha"),
        (["--set", "nonsense=1"], "unknown parameter"),
        (["--set", "F_max"], "NAME=VALUE"),
        (["--set", "F_max=abc"], "not a number"),
        (["--duration", "-1"], "duration"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, argv, message):
    trace = tmp_path / "never.csv"
    code = main(["simulate", "--trace", str(trace), *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1
    assert not trace.exists()


def test_registered_in_the_rehab_command(capsys):
    from backend.cli import main as rehab

    assert rehab(["resist", "simulate", "--set", "F_min=-1"]) == 2
    assert "a cable can only pull" in capsys.readouterr().err
