"""``rehab calibration fit|simulate`` and the service's fit job on a real MCAP recording."""

from __future__ import annotations

import json

import pytest

from backend.calibration import cli
from backend.calibration.service import fit_job
from backend.calibration.simulate import simulate_manoeuvre
from backend.recording.writer import SessionRecorder
from hardware.protocol.frames import StateFlags, StateFrame, encode
from hardware.protocol.schemas import COMMAND_SCHEMAS, STATE_SCHEMAS


@pytest.fixture(scope="module")
def recording(tmp_path_factory, relaxed_frames):
    """The relaxed manoeuvre's state frames written as a session recording."""
    path = tmp_path_factory.mktemp("rec") / "calibration.mcap"
    f = relaxed_frames
    with SessionRecorder(path, session_id="s", device_id="cable-1", device_kind="cable", state_channels=STATE_SCHEMAS["cable"],
                         command_channels=COMMAND_SCHEMAS["cable"], metadata={"mode": "calibration"}, fsync=False) as rec:
        for k in range(len(f.seq)):
            t_ns = 1_000_000_000 + k * 10_000_000
            frame = StateFrame(int(f.seq[k]), t_ns, StateFlags(int(f.flags[k])), 0, tuple(float(v) for v in f.values[k]))
            rec.state(frame, encode(frame), t_ns)
    return path


def test_fit_reads_the_recording_as_the_backend_does(recording, capsys):
    assert cli.main(["fit", "--recording", str(recording), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    job = fit_job(str(recording), 0.01, 20.0)
    assert out["held_out_rms_Nm"] == job["result"]["held_out_rms_Nm"] and out["fit"] == job["fit"]
    assert out["n_training"] + out["n_held_out"] == 2000 and out["held_out_rms_Nm"]["knee"] < 0.05
    assert len(job["result"]["series"]["t_s"]) == 500 and job["result"]["tracking_rms_rad"]["hip"] < 0.1


def test_simulate_reports_the_error_against_the_truth(capsys):
    assert cli.main(["simulate", "--seed", "3", "--duration", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["patient"] == "relaxed" and out["held_out_true_rms_Nm"]["knee"] > 0.3
    assert out["held_out_rms_vs_truth_Nm"]["knee"] < 0.1 * out["held_out_true_rms_Nm"]["knee"]
    assert cli.main(["simulate", "--seed", "3"]) == 0
    assert "against the true tau_m" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["simulate", "--holdout", "1"], "--holdout"),
        (["simulate", "--duration", "nan"], "--duration"),
        (["simulate", "--duration", "0.3"], "too few"),
        (["fit", "--recording", "/no/such/file.mcap"], "cannot read"),
        (["fit", "--recording", "x.mcap", "--period-s", "0"], "--period-s"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, message, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("rehab calibration: error:")


def test_the_simulated_frames_look_like_a_nodes():
    f = simulate_manoeuvre(duration_s=0.1, idle_frames=2)
    assert f.flags.tolist() == [1, 1, 1] + [8] * 10 + [1]  # flags lag the command by one period
