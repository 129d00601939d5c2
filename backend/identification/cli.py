"""``rehab identify ...``: identify a patient's leg impedance (seed 003), or simulate records to do it on.

A contract other checks use.  ``backend/cli.py`` wires it through
``DOMAIN_COMMANDS``; it also runs alone: ``python -m backend.identification.cli fit ...``.

``fit --subject subject.json --data N=file.csv [--data N=file.csv ...] [--json]``
    N is the configuration: 1-4 (Table 1) or ``custom:th1,th2,th3`` (degrees).
    Each CSV has the columns ``t_s,force_N,displacement_m``.  Prints
    ``{"parameters": {"K1": {"value", "std", "identifiable", ...}, ..., "J3": {...}},
    "equivalent": {"mass_kg", "damping_N_s_per_m", "stiffness_N_per_m", ...},
    "fit": {"rms_residual_m", "validation_rms_m", "records": [...]}, ...}``
    with K in N m/rad, C in N m s/rad, J in kg m^2.  ``--foot-model`` adds the
    3-parameter model of eq. 1 fitted per configuration (``"foot_model": {N: ...}``).
``simulate --out-dir DIR [--config N ...] [--truth K1=V,...] [--subject subject.json] [--json]``
    Writes ``DIR/config-N.csv`` from the nonlinear leg with the given truth
    (default Table 3's nominal), plus ``DIR/subject.json`` and ``DIR/truth.json``.

Exit status: 0 on success, 2 on bad input (a one-line message on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from backend.identification.pem import (
    DEFAULT_FORCE_NOISE_STD_N,
    UNIDENTIFIABLE_REL_STD,
    IdentificationError,
    fit_foot_models_by_configuration,
    fit_pooled,
)
from backend.identification.records import SAFE_DISPLACEMENT_LIMIT_M, RecordError, parse_configuration, read_record_csv, record_to_csv
from backend.identification.simulation import DEFAULT_BAND_HZ, NoiseSpec, simulate_record
from backend.identification.subject import TABLE2_SUBJECT, SubjectError, load_subject
from hardware.plants.leg3dof import PARAMETER_NAMES, TABLE3_NOMINAL, LegParameters

__all__ = ["add_arguments", "run", "main"]


class CliError(ValueError):
    """Bad input: reported on stderr with exit status 2."""


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (0.0 <= value < 0.9):
        raise argparse.ArgumentTypeError(f"{text!r} must be within [0, 0.9)")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``fit`` and ``simulate`` sub-commands to ``parser``."""
    sub = parser.add_subparsers(dest="identify_command", required=True)
    fit = sub.add_parser("fit", help="identify K, C, J from records (pooled over their configurations)")
    fit.add_argument("--subject", required=True, help="subject.json: segment lengths and masses")
    fit.add_argument("--data", action="append", required=True, metavar="N=FILE.csv", help="configuration (1-4 or custom:th1,th2,th3) and its CSV")
    fit.add_argument("--no-prior", action="store_true", help="no inertia prior: the data alone")
    fit.add_argument("--linear", action="store_true", help="fit the linearised model only (no nonlinear correction)")
    fit.add_argument("--foot-model", action="store_true", help="also fit eq. 1's 3-parameter foot model for comparison")
    fit.add_argument("--validation-fraction", type=_fraction, default=0.2, help="share of each record held out (default 0.2)")
    fit.add_argument("--force-noise-std", type=_positive, default=DEFAULT_FORCE_NOISE_STD_N, help="load-cell noise, N (default 0.5)")
    fit.add_argument("--safe-limit", type=_positive, default=SAFE_DISPLACEMENT_LIMIT_M, help="largest accepted |displacement|, m (default 0.02)")
    fit.add_argument("--threshold", type=_positive, default=UNIDENTIFIABLE_REL_STD, help="relative std above which a parameter is unidentifiable (default 0.3)")
    fit.add_argument("--traces", action="store_true", help="include measured and predicted displacement (decimated) in the JSON")
    fit.add_argument("--json", action="store_true", help="JSON on stdout")
    sim = sub.add_parser("simulate", help="write identification CSVs from the simulated nonlinear leg")
    sim.add_argument("--out-dir", required=True, help="directory for config-N.csv, subject.json, truth.json")
    sim.add_argument("--config", action="append", help="configuration(s) to record (default 1 2 3 4)")
    sim.add_argument("--truth", default=None, help="K1=V,K2=V,...: the simulated patient (default Table 3 nominal)")
    sim.add_argument("--subject", default=None, help="subject.json (default the paper's Table 2 subject)")
    sim.add_argument("--duration", type=_positive, default=20.0, help="seconds per record (default 20)")
    sim.add_argument("--rate", type=_positive, default=1000.0, help="sample rate, Hz (default 1000)")
    sim.add_argument("--amplitude", type=_positive, default=0.01, help="peak foot displacement, m (default 0.01)")
    sim.add_argument("--band", default=f"{DEFAULT_BAND_HZ[0]}:{DEFAULT_BAND_HZ[1]}", help="force band LO:HI in Hz")
    sim.add_argument("--noise-ratio", type=float, default=1.0 / 20.0, help="displacement noise variance / signal variance (default 1/20)")
    sim.add_argument("--force-noise-std", type=float, default=0.5, help="load-cell noise, N (default 0.5)")
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--linear", action="store_true", help="simulate the linearised model instead")
    sim.add_argument("--json", action="store_true", help="JSON on stdout")


def _data_items(items: list[str]):
    out = []
    for item in items:
        label, sep, path = item.partition("=")
        if not sep or not path:
            raise CliError(f"--data expects N=FILE.csv, got {item!r}")
        out.append((parse_configuration(label), path))
    return out


def _truth(text: str | None) -> LegParameters:
    if text is None:
        return TABLE3_NOMINAL
    values = TABLE3_NOMINAL.as_dict()
    for part in text.split(","):
        name, sep, value = part.partition("=")
        name = name.strip()
        if not sep or name not in values:
            raise CliError(f"--truth expects NAME=VALUE pairs with NAME in {' '.join(PARAMETER_NAMES)}, got {part!r}")
        try:
            values[name] = float(value)
        except ValueError:
            raise CliError(f"--truth {name}: {value!r} is not a number") from None
    try:
        return LegParameters(**values)
    except ValueError as exc:
        raise CliError(f"--truth: {exc}") from None


def _band(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.split(":"))
    except ValueError:
        raise CliError(f"--band expects LO:HI in Hz, got {text!r}") from None
    return lo, hi


def _text_report(result, foot) -> str:
    lines = [f"{result.model}: {'converged' if result.converged else 'NOT converged'}, nonlinear correction {'on' if result.nonlinear else 'off'}"]
    for name, p in result.parameters.items():
        flag = "" if p.identifiable else "  UNIDENTIFIABLE"
        lines.append(f"  {name} = {p.value:.4g} +/- {p.std:.2g} {p.unit} ({100 * p.rel_std:.1f} %, data alone {100 * p.data_rel_std:.1f} %){flag}")
    for e in result.equivalent:
        lines.append(
            f"  equivalent at the foot, configuration {e.configuration.label}: m_f = {e.mass_kg:.3g} kg, "
            f"c_f = {e.damping_N_s_per_m:.4g} N s/m, k_f = {e.stiffness_N_per_m:.4g} N/m"
        )
    val = result.validation_rms_m
    lines.append(f"  rms one-step residual {1e3 * result.rms_residual_m:.3f} mm; held-out simulation rms {'-' if val is None else f'{1e3 * val:.3f} mm'}")
    for label, f in (foot or {}).items():
        m, c, k = (f.parameters[n] for n in ("M", "C", "K"))
        held = f.validation_rms_m
        lines.append(
            f"  eq. 1 foot model, configuration {label}: M = {m.value:.3g} kg, C = {c.value:.4g} N s/m, K = {k.value:.4g} N/m; "
            f"held-out rms {'-' if held is None else f'{1e3 * held:.3f} mm'}"
        )
    return "\n".join(lines)


def _cmd_fit(args: argparse.Namespace) -> int:
    subject = load_subject(args.subject)
    records = [read_record_csv(path, config, safe_limit_m=args.safe_limit) for config, path in _data_items(args.data)]
    result = fit_pooled(
        records,
        subject,
        prior=None if args.no_prior else "subject",
        nonlinear=not args.linear,
        validation_fraction=args.validation_fraction,
        force_noise_std_N=args.force_noise_std,
        threshold=args.threshold,
    )
    foot = None
    if args.foot_model:
        # Eq. 1 per configuration, as the paper fits it (one 1-DOF model cannot span poses).
        foot = fit_foot_models_by_configuration(records, validation_fraction=args.validation_fraction, force_noise_std_N=args.force_noise_std)
    if args.json:
        payload = result.to_dict(traces=args.traces)
        if foot is not None:
            payload["foot_model"] = {label: f.to_dict() for label, f in foot.items()}
        print(json.dumps(payload, allow_nan=False))
    else:
        print(_text_report(result, foot))
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    subject = load_subject(args.subject) if args.subject else TABLE2_SUBJECT
    truth = _truth(args.truth)
    if not (0 <= args.noise_ratio < 1) or args.force_noise_std < 0:
        raise CliError("--noise-ratio must be within [0, 1) and --force-noise-std >= 0")
    if args.amplitude > 0.8 * SAFE_DISPLACEMENT_LIMIT_M:
        raise CliError(f"--amplitude must be at most {0.8 * SAFE_DISPLACEMENT_LIMIT_M:g} m (80 % of the safe limit)")
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    noise = NoiseSpec(displacement_variance_ratio=args.noise_ratio, force_std_N=args.force_noise_std)
    files = []
    for i, label in enumerate(args.config or ["1", "2", "3", "4"]):
        config = parse_configuration(label)
        record = simulate_record(
            truth, config, subject=subject, duration_s=args.duration, sample_rate_hz=args.rate, amplitude_m=args.amplitude,
            band_hz=_band(args.band), noise=noise, seed=args.seed + i, nonlinear=not args.linear,
        )
        name = "config-" + config.label.replace(":", "-").replace(",", "_") + ".csv"
        (out / name).write_text(record_to_csv(record), encoding="utf-8")
        files.append({"configuration": config.label, "path": str(out / name), "n_samples": record.n_samples})
    (out / "subject.json").write_text(json.dumps(subject.to_dict(), indent=2) + "\n", encoding="utf-8")
    (out / "truth.json").write_text(json.dumps(truth.as_dict(), indent=2) + "\n", encoding="utf-8")
    payload = {"files": files, "truth": truth.as_dict(), "subject": str(out / "subject.json")}
    if args.json:
        print(json.dumps(payload))
    else:
        print("\n".join(f"wrote {f['path']} (configuration {f['configuration']}, {f['n_samples']} samples)" for f in files))
        print(f"wrote {out / 'subject.json'} and {out / 'truth.json'}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Run the parsed command; 2 and a one-line stderr message on bad input."""
    try:
        if args.identify_command == "fit":
            return _cmd_fit(args)
        return _cmd_simulate(args)
    except (CliError, RecordError, SubjectError, IdentificationError) as exc:
        print(f"rehab identify: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:  # e.g. the nonlinear model refusing an excitation far outside its range
        print(f"rehab identify: {exc}", file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rehab identify", description="Identify a patient's leg impedance (seed 003)")
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
