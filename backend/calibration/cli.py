"""``rehab calibration ...``: the cable robot's tau_m calibration (seed 001, eqs. 17-20) offline.

``backend/cli.py`` wires it through ``DOMAIN_COMMANDS``; it also runs alone:
``python -m backend.calibration.cli simulate --seed 1 --json``.

``fit --recording FILE.mcap [--period-s T] [--duration S] [--holdout F] [--json]``
    Fit tau_m from a recorded calibration session (what the backend does after a
    run): the first ``1 - F`` of the manoeuvre fitted, the rest held out. Prints
    ``{"held_out_rms_Nm": {"hip", "knee"}, "held_out_measured_rms_Nm", "training_rms_Nm",
    "held_out_from_s", "n_training", "n_held_out", ..., "fit": {...}}``.
``simulate [--seed N] [--effort] [--duration S] [--holdout F] [--json]``
    The same on the in-process simulator, plus the fit's held-out error against the
    simulator's true tau_m (``held_out_rms_vs_truth_Nm``, ``held_out_true_rms_Nm``);
    ``--effort`` lets the patient work instead of relax, to show what that costs.

Exit status: 0 on success, 2 on bad input or data that cannot be fitted (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from backend.calibration.analysis import HOLDOUT_FRACTION, analyse_calibration, samples_from_frames
from backend.cli_args import CliError

__all__ = ["add_arguments", "run", "main"]


def _check(args: argparse.Namespace) -> None:
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise CliError("--duration must be a positive number of seconds")
    if not (math.isfinite(args.holdout) and 0 < args.holdout < 1):
        raise CliError("--holdout must lie strictly between 0 and 1")


def _print(payload: dict, as_json: bool, head: str) -> None:
    if as_json:
        print(json.dumps(payload, allow_nan=False))
        return
    h, m, t = payload["held_out_rms_Nm"], payload["held_out_measured_rms_Nm"], payload["training_rms_Nm"]
    lines = [
        head,
        f"  fitted on {payload['n_training']} samples (0..{payload['held_out_from_s']:.2f} s), "
        f"held out {payload['n_held_out']}",
        f"  held-out RMS error  hip {h['hip']:.4f} N m, knee {h['knee']:.4f} N m "
        f"(measured tau_m there: hip {m['hip']:.4f}, knee {m['knee']:.4f} N m)",
        f"  training residual   hip {t['hip']:.4f} N m, knee {t['knee']:.4f} N m",
    ]
    if "held_out_rms_vs_truth_Nm" in payload:
        v, r = payload["held_out_rms_vs_truth_Nm"], payload["held_out_true_rms_Nm"]
        lines.append(f"  against the true tau_m: hip {v['hip']:.4f} N m, knee {v['knee']:.4f} N m "
                     f"(true tau_m there: hip {r['hip']:.4f}, knee {r['knee']:.4f} N m)")
    print("\n".join(lines))


def _cmd_fit(args: argparse.Namespace) -> int:
    from backend.recording.reader import RecordingError, open_recording

    _check(args)
    if not (math.isfinite(args.period_s) and args.period_s > 0):
        raise CliError("--period-s must be a positive number of seconds")
    try:
        recording = open_recording(args.recording)
        frames = [frame for frame, _raw in recording.frames("state")]
    except (OSError, RecordingError) as exc:
        raise CliError(f"cannot read --recording {args.recording}: {exc}") from None
    if recording.device_kind != "cable":
        raise CliError(f"--recording {args.recording} is a {recording.device_kind} session, not the cable robot's")
    values = np.array([f.values for f in frames], dtype=float).reshape(-1, 11)
    samples = samples_from_frames([f.seq for f in frames], [int(f.flags) for f in frames], values,
                                  period_s=args.period_s, duration_s=args.duration)
    analysis = analyse_calibration(samples, holdout_fraction=args.holdout)
    payload = {**analysis.summary(), "fit": analysis.fit.to_dict()}
    _print(payload, args.json, f"{args.recording}: {len(frames)} state frames")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from backend.calibration.simulate import simulate_manoeuvre, true_innate_torque

    _check(args)
    frames = simulate_manoeuvre(seed=args.seed, effort=args.effort, duration_s=args.duration)
    samples = samples_from_frames(frames.seq, frames.flags, frames.values, period_s=frames.period_s)
    analysis = analyse_calibration(samples, holdout_fraction=args.holdout)
    held = samples.t_s >= analysis.held_out_from_s
    true = true_innate_torque(samples.theta_rad[held], samples.omega_rad_per_s[held])
    err = np.sqrt(np.mean((analysis.tau_m_fit_Nm[held] - true) ** 2, axis=0))
    scale = np.sqrt(np.mean(true**2, axis=0))
    payload = {
        **analysis.summary(),
        "seed": args.seed,
        "patient": "effort" if args.effort else "relaxed",
        "held_out_rms_vs_truth_Nm": {"hip": float(err[0]), "knee": float(err[1])},
        "held_out_true_rms_Nm": {"hip": float(scale[0]), "knee": float(scale[1])},
        "fit": analysis.fit.to_dict(),
    }
    _print(payload, args.json, f"simulated manoeuvre, seed {args.seed}, patient {payload['patient']}")
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``calibration`` sub-commands to ``parser`` (e.g. ``rehab calibration``)."""
    sub = parser.add_subparsers(dest="calibration_command", required=True, metavar="{fit,simulate}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--duration", type=float, default=20.0, help="length of the manoeuvre [s] (default 20)")
    common.add_argument("--holdout", type=float, default=HOLDOUT_FRACTION,
                        help=f"share of the manoeuvre, at its end, held out of the fit (default {HOLDOUT_FRACTION})")
    common.add_argument("--json", action="store_true", help="print JSON")
    f = sub.add_parser("fit", parents=[common], help="fit tau_m from a recorded calibration session (MCAP)")
    f.add_argument("--recording", required=True, metavar="FILE.mcap")
    f.add_argument("--period-s", type=float, default=0.01, help="the robot's control period [s] (default 0.01, Table 4)")
    f.set_defaults(handler=_cmd_fit)
    s = sub.add_parser("simulate", parents=[common], help="run the manoeuvre on the simulator and fit tau_m")
    s.add_argument("--seed", type=int, default=0, help="random seed of the simulator (default 0)")
    s.add_argument("--effort", action="store_true", help="the patient works instead of relaxing")
    s.set_defaults(handler=_cmd_simulate)


def run(args: argparse.Namespace) -> int:
    """Run the parsed ``calibration`` command; 0 on success, 2 on bad input."""
    try:
        return args.handler(args)
    except ValueError as exc:  # CliError, CalibrationDataError, CalibrationError
        print(f"rehab calibration: error: {exc}", file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m backend.calibration.cli``."""
    parser = argparse.ArgumentParser(prog="rehab calibration",
                                     description="The cable robot's tau_m calibration (seed 001), offline")
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
