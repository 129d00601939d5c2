"""``rehab resist ...``: simulated active-resistive training on the cable robot (seed 001).

A contract other checks use. ``backend/cli.py`` wires it through
``DOMAIN_COMMANDS``; it also runs alone: ``python -m backend.resist.cli simulate --duration 20 --seed 1 --json``.

``simulate --duration S --seed N [--mode M] [--lag-compensation {none,predict}] [--set NAME=VALUE ...] [--trace FILE.csv] [--json]``
    Calibration, reference run and training (:func:`backend.resist.simulate.simulate`).
    Prints ``{"opposition_fraction", "opposition_fraction_per_joint": [hip, knee],
    "opposition_fraction_pooled", "max_force_N", "min_force_N", "max_force_step_N",
    "rms_tracking_error_rad": [hip, knee], ...}``; ``--trace`` writes one CSV row per
    control sample: ``t_s, tau_patient_hip_Nm, tau_patient_knee_Nm, tau_cable_hip_Nm,
    tau_cable_knee_Nm, f1_N, f2_N, f3_N, f4_N, theta_hip_rad, theta_knee_rad``.
    ``rms_tracking_error_rad`` is RMS(theta_d - theta) against the controller's desired
    state (theta(k - N_d) in active-resistive, eq. 23; eq. 43 in the other modes);
    ``rms_deviation_from_reference_rad`` is against eq. 43. ``opposition_fraction`` is
    the headline: the share of samples with ``tau_p . tau_cable < 0`` (the cables'
    torque vector against the patient's); ``opposition_fraction_per_joint`` the share
    with opposite signs at each joint (Fig. 6c-d), ``opposition_fraction_pooled`` both
    joints' pairs pooled; with the knee's breakdown (``patient_torque_sign_changes``,
    ``estimate_sign_agreement_per_joint``, ``commanded_opposition_fraction_per_joint``,
    and ``opposition_losses_per_joint``: why each sample that is not opposed is not,
    see :mod:`backend.resist.opposition`).
    ``--lag-compensation predict`` makes the law act on a one-step prediction of the
    patient's torque instead of eq. 14's estimate, which is one sample late (beyond the
    paper; see :mod:`backend.resist.controller`); the default ``none`` is the paper's law.
    NAME is a symbol of Tables 2-4, eq. 41 or eqs. 46-47 (``m1 m2 l1 l2 R1 R2 c1 c2 K1
    K2 C1 C2 T N_d F_max F_min dF_max M_d C_d K_d K_tau alpha P_x1..P_y4 d1..d4 w1..w4
    ...``), in SI units; gains set both joints.

Exit status: 0 on success, 2 on bad input (one line on stderr), nothing moves then.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys

from backend.cli_args import CliError, parse_overrides
from backend.resist.controller import LAG_COMPENSATIONS
from backend.resist.impedance import MODES
from backend.resist.simulate import OVERRIDE_NAMES, TRACE_COLUMNS, SimulationSetup, simulate

__all__ = ["add_arguments", "run", "main"]


def _overrides(items: list[str] | None) -> dict[str, float]:
    return parse_overrides(items, OVERRIDE_NAMES)


def _pair(values) -> str:
    return f"{values[0]}, {values[1]}"


def _cmd_simulate(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise CliError("--duration must be a positive number of seconds")
    setup = SimulationSetup.from_overrides(
        _overrides(args.set),
        mode=args.mode,
        duration_s=args.duration,
        seed=args.seed,
        patient_reference=args.patient_reference,
        calibration_duration_s=args.calibration_duration,
        lag_compensation=args.lag_compensation,
    )
    setup.validate()  # everything is checked before anything moves (or any file is written)
    result = simulate(setup)
    if args.trace:
        try:
            with open(args.trace, "w", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh)
                w.writerow(TRACE_COLUMNS)
                for row in result.trace_rows():
                    w.writerow([f"{v:.10g}" for v in row])
        except OSError as exc:
            raise CliError(f"cannot write --trace {args.trace}: {exc.strerror}") from None
    m = result.metrics
    payload = dict(m)
    payload["innate_torque_fit"] = result.fit.to_dict()
    if args.json:
        print(json.dumps(payload, allow_nan=False))
    else:
        hip, knee = m["opposition_fraction_per_joint"]
        losses = m["opposition_losses_per_joint"]
        print(
            f"{m['mode']}, {m['duration_s']:g} s, seed {m['seed']}, lag compensation {m['lag_compensation']}: "
            f"cables oppose the patient {100 * m['opposition_fraction']:.2f} % of the time (tau_p . tau_cable < 0)\n"
            f"  per joint: hip {100 * hip:.2f} %, knee {100 * knee:.2f} % (opposite signs); "
            f"both joints pooled {100 * m['opposition_fraction_pooled']:.2f} %\n"
            f"  forces {m['min_force_N']:.3g}..{m['max_force_N']:.4g} N, largest step {m['max_force_step_N']:.4g} N\n"
            f"  RMS tracking error hip {m['rms_tracking_error_rad'][0]:.4f} rad, knee {m['rms_tracking_error_rad'][1]:.4f} rad\n"
            f"  RMS patient-torque estimation error hip {m['rms_tau_patient_estimation_error_Nm'][0]:.3g} N m, "
            f"knee {m['rms_tau_patient_estimation_error_Nm'][1]:.3g} N m (against tau_p(k-1), eq. 14); what the law "
            f"acts on against tau_p(k): hip {m['rms_tau_patient_law_error_Nm'][0]:.3g} N m, "
            f"knee {m['rms_tau_patient_law_error_Nm'][1]:.3g} N m\n"
            # Why the knee's share is lower (see backend.resist.simulate): sign changes seen one sample late.
            f"  knee: patient torque changes sign {m['patient_torque_sign_changes'][1]} times, the torque the law acts "
            f"on has its sign {100 * m['estimate_sign_agreement_per_joint'][1]:.2f} %, the command opposes it "
            f"{100 * m['commanded_opposition_fraction_per_joint'][1]:.2f} %, the cables {100 * knee:.2f} %\n"
            f"  samples not opposed (hip, knee): late estimate {_pair(losses['late_estimate'])}, commanded sign "
            f"{_pair(losses['commanded_sign'])}, force limits {_pair(losses['force_limits'])}"
        )
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``resist`` sub-commands to ``parser`` (e.g. ``rehab resist``)."""
    sub = parser.add_subparsers(dest="resist_command", required=True, metavar="{simulate}")
    s = sub.add_parser("simulate", help="simulate calibration and a training session on the cable robot")
    s.add_argument("--duration", type=float, default=20.0, help="training length [s] (default 20)")
    s.add_argument("--seed", type=int, default=0, help="random seed of the patient and the sensors (default 0)")
    s.add_argument("--mode", choices=MODES, default="active-resistive")
    s.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help=f"override a paper parameter (SI units); NAME one of: {' '.join(OVERRIDE_NAMES)}")
    s.add_argument("--trace", metavar="FILE.csv", help="write every control sample to this CSV file")
    s.add_argument("--patient-reference", choices=("passive-run", "inverse-dynamics"), default="passive-run",
                   help="the patient's reference torque tau_r: the paper's passive run (default) or eq. 43's inverse dynamics")
    s.add_argument("--calibration-duration", type=float, default=20.0, help="calibration manoeuvre [s] (default 20)")
    s.add_argument("--lag-compensation", choices=LAG_COMPENSATIONS, default="none",
                   help="the law acts on eq. 14's one-sample-late patient-torque estimate (none, the paper's, default) "
                        "or on its one-step linear prediction (predict)")
    s.add_argument("--json", action="store_true", help="print JSON")
    s.set_defaults(handler=_cmd_simulate)


def run(args: argparse.Namespace) -> int:
    """Run the parsed ``resist`` command; 0 on success, 2 on bad input."""
    try:
        return args.handler(args)
    except ValueError as exc:
        print(f"rehab resist: error: {exc}", file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m backend.resist.cli``."""
    parser = argparse.ArgumentParser(prog="rehab resist", description="Active-resistive training on the cable robot (seed 001)")
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
