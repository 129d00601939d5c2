"""``rehab assist design ...``: per-patient fuzzy OFAC design for the knee exoskeleton (seed 000).

A contract other checks use::

    rehab assist design --human I_h,B_h,K_h --sea K_s,B_s --wf 10 --delta D --json

prints ``{"bands": [{"w_lo_rad_s", "w_hi_rad_s", "alpha", "beta", ...}, ...],
"ofac": {"alpha", "beta"}, "schedule": {"w_rad_s": [...], "alpha": [...],
"beta": [...]}, "assistance_ratio": {"ofac", "fuzzy_ofac", "ias"},
"worst_pointwise_assistance", "worst_phase_ratio", ...}`` (SI units, alpha and
beta as in eq. 34; the schedule sampled on ``--n-schedule`` >= 200
frequencies over [0, w_f] plus the band edges). Options: ``--bands W1,W2,...``
sets the inner band edges (default: computed per patient,
:func:`backend.assist.design.frequency_bands`); ``--exo I_e,B_e,K_e`` the
exo's own dynamics for the IAS baseline (default Table 2); ``--no-ias``.

``rehab assist check --human ... --sea ... --alpha A --beta B [--mode ...]
[--band LO:HI --delta D] --json`` checks gains the way a session start does.

Also runs alone: ``python -m backend.assist.cli design ...``. Exit status: 0
on success, 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from backend.assist.admittance import OneDofParams
from backend.assist.controller import check_gains
from backend.assist.design import ExoDynamics, TABLE2_EXO, design

__all__ = ["add_arguments", "run", "main"]


class CliError(ValueError):
    """Bad input: reported on stderr with exit status 2."""


def _numbers(text: str, option: str, names: tuple[str, ...]) -> tuple[float, ...]:
    parts = text.split(",")
    if len(parts) != len(names):
        raise CliError(f"{option} expects {','.join(names)} ({len(names)} numbers), got {text!r}")
    try:
        values = tuple(float(v) for v in parts)
    except ValueError:
        raise CliError(f"{option} expects numbers {','.join(names)}, got {text!r}") from None
    for name, v in zip(names, values):
        if not math.isfinite(v):
            raise CliError(f"{option}: {name} must be finite")
    return values


def _params(args: argparse.Namespace) -> OneDofParams:
    i_h, b_h, k_h = _numbers(args.human, "--human", ("I_h", "B_h", "K_h"))
    k_s, b_s = _numbers(args.sea, "--sea", ("K_s", "B_s"))
    return OneDofParams(i_h, b_h, k_h, k_s, b_s)


def _cmd_design(args: argparse.Namespace) -> int:
    params = _params(args)
    if not (math.isfinite(args.wf) and args.wf > 0):
        raise CliError(f"--wf must be a positive frequency in rad/s, got {args.wf!r}")
    edges = None
    if args.bands:
        inner = [float(v) for v in args.bands.split(",")] if args.bands.strip() else []
        if any(not (0 < e < args.wf) for e in inner) or inner != sorted(set(inner)):
            raise CliError(f"--bands: inner edges must be increasing and inside (0, {args.wf:g}), got {args.bands!r}")
        edges = (0.0, *inner, args.wf)
    exo: ExoDynamics | None = None
    if not args.no_ias:
        exo = ExoDynamics(*_numbers(args.exo, "--exo", ("I_e", "B_e", "K_e"))) if args.exo else TABLE2_EXO
    result = design(params, args.wf, args.delta, edges_rad_s=edges, exo=exo, n_schedule=args.n_schedule)
    if args.json:
        print(result.to_json())
        return 0
    lines = [f"fuzzy OFAC for M_h={params.M_h_kg_m2:g} B_h={params.B_h_N_m_s_per_rad:g} K_h={params.K_h_N_m_per_rad:g}, "
             f"K_s={params.K_s_N_m_per_rad:g} B_s={params.B_s_N_m_s_per_rad:g}; w_f={args.wf:g} rad/s, delta={args.delta:g}"]
    for b in result.bands:
        lines.append(f"  {b.name:>6} [{b.w_lo_rad_s:7.3f}, {b.w_hi_rad_s:7.3f}] rad/s  alpha={b.alpha:.6f}  beta={b.beta:.6f}  A={b.assistance_ratio:.4f}")
    lines.append(f"  OFAC (one band)  alpha={result.ofac.alpha:.6f}  beta={result.ofac.beta:.6f}")
    ias = f", IAS {result.ias.assistance_ratio:.4f}" if result.ias else ""
    lines.append(f"  assistance ratio over [0, w_f]: fuzzy OFAC {result.assistance_ratio_fuzzy:.4f}, OFAC {result.assistance_ratio_ofac:.4f}{ias}")
    lines.append(f"  worst point-wise assistance {result.worst_pointwise_assistance:.4g}, worst phase ratio {result.worst_phase_ratio:.4g}")
    print("\n".join(lines))
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    params = _params(args)
    band = None
    if args.band:
        try:
            lo, hi = (float(v) for v in args.band.split(":"))
        except ValueError:
            raise CliError(f"--band expects LO:HI in rad/s, got {args.band!r}") from None
        if not 0 <= lo < hi:
            raise CliError("--band needs 0 <= LO < HI")
        band = (lo, hi)
    res = check_gains(params, args.alpha, args.beta, mode=args.mode, band_rad_s=band, delta=args.delta)
    if args.json:
        print(json.dumps(res.as_dict(), allow_nan=False))
    else:
        print(("OK: " if res.ok else "REJECTED: ") + res.reason)
    return 0 if res.ok else 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``assist`` sub-commands to ``parser`` (e.g. ``rehab assist``)."""
    sub = parser.add_subparsers(dest="assist_command", required=True, metavar="{design,check}")

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--human", required=True, metavar="I_h,B_h,K_h", help="limb inertia [kg m^2], damping [N m s/rad], stiffness [N m/rad]")
        p.add_argument("--sea", required=True, metavar="K_s,B_s", help="SEA stiffness [N m/rad] and damping [N m s/rad] at the knee")
        p.add_argument("--json", action="store_true", help="print JSON")

    d = sub.add_parser("design", help="design single-band OFAC and the fuzzy OFAC schedule")
    common(d)
    d.add_argument("--wf", type=float, default=10.0, help="top of the design range [rad/s] (default 10)")
    d.add_argument("--delta", type=float, default=0.3, help="comfort bound on the relative phase lag (default 0.3)")
    d.add_argument("--bands", metavar="W1,W2", help="inner band edges [rad/s] (default: per patient)")
    d.add_argument("--exo", metavar="I_e,B_e,K_e", help="exo dynamics for the IAS baseline (default Table 2)")
    d.add_argument("--no-ias", action="store_true", help="skip the IAS baseline")
    d.add_argument("--n-schedule", type=int, default=401, help="schedule samples over [0, w_f] (>= 200)")
    d.set_defaults(handler=_cmd_design)

    c = sub.add_parser("check", help="check gains against the stability bounds (and a band's constraints)")
    common(c)
    c.add_argument("--alpha", type=float, required=True)
    c.add_argument("--beta", type=float, required=True)
    c.add_argument("--mode", choices=("active-assisted", "active-resistive"), default="active-assisted")
    c.add_argument("--band", metavar="LO:HI", help="also check PA >= 0 (and --delta) on this band [rad/s]")
    c.add_argument("--delta", type=float, help="comfort bound for --band")
    c.set_defaults(handler=_cmd_check)


def run(args: argparse.Namespace) -> int:
    """Run the parsed ``assist`` command; 0 on success, 2 on bad input (1: gains rejected by ``check``)."""
    try:
        return args.handler(args)
    except ValueError as exc:
        print(f"rehab assist: error: {exc}", file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m backend.assist.cli``."""
    parser = argparse.ArgumentParser(prog="rehab assist", description="Fuzzy OFAC design for the knee exoskeleton")
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
